"""Demo step "forces": internal forces recovered from a simulated figure-C recording."""

from __future__ import annotations

from typing import Any

from ..forces.inversion import invert
from ..forces.metrics import nrmse
from ..forces.verification import verify
from ..presets import figure_c_recording
from ..signals import NODAL_FORCES

__all__ = ["forces_section"]


def forces_section(ctx: Any) -> Any:
    """Recover the forces of a noisy figure-C recording by each model; plot against truth.

    Parameters
    ----------
    ctx : DemoContext
        Demo context (model, seeded generator, shared results).

    Returns
    -------
    DemoSection
    """
    from ..presets import figure_c
    from .context import DemoSection

    result = ctx.results.get("figure_c")
    if result is None:
        result = figure_c(params=ctx.params)
    rec, truth = figure_c_recording(result, ctx.rng(6))
    rows = []
    texts = []
    joint = None
    try:
        from ..kinematics import estimate_kinematics

        kin = estimate_kinematics(rec.t, rec.markers)
    except ImportError:
        kin = None
    for model in ("joint", "balanced", "unbalanced"):
        if model != "joint" and kin is None:
            texts.append(f"{model}: not run (no kinematics estimator)")
            continue
        res = invert(ctx.muscle, rec, model, kinematics=kin, kernel_residual=False)
        row: dict[str, Any] = {"model": model}
        for n in NODAL_FORCES:
            row[f"NRMSE {n} [%]"] = round(100 * nrmse(truth[n], res[n]), 2)
        rows.append(row)
        if model == "joint":
            joint = res
            texts.append(res.summary())
        elif model == "balanced":
            texts.append(str(res.balance).splitlines()[0])
    figures = []
    if joint is not None:
        fig = joint.plot(
            truth=truth, title="Figure C, 1 kHz, 0.02 mm noise: joint estimate vs truth (dashed)"
        )
        figures.append(ctx.savefig(fig, "forces_joint.png"))
        ver = verify(ctx.muscle, rec, joint, kinematics=kin)
        texts.append(
            "Verification: "
            + ", ".join(
                f"{f.name} NRMSE {100 * f.nrmse:.2f} %"
                for f in ver.fits
                if f.name in ("x2", "x3", "P_ten_or") and f.nrmse is not None
            )
        )
    text = "NRMSE = RMSE / (max - min) of the true force, on the 1 kHz grid.\n" + "\n".join(texts)
    return DemoSection("Internal forces from a noisy figure-C recording", text, figures, rows)

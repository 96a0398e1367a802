"""Demo step "forces": internal forces recovered from a simulated figure-C recording."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..io import Recording
from ..signals import NODAL_FORCES
from .invert import invert
from .metrics import nrmse
from .verification import verify

__all__ = ["forces_section", "figure_c_recording"]

#: Marker noise of the demo recording, m (0.02 mm).
NOISE_SD = 2e-5
#: Decimation of the 1e-5 s figure-C simulation to 1 kHz.
DECIMATE = 100


def figure_c_recording(
    result: Any, rng: np.random.Generator, noise_sd: float = NOISE_SD, step: int = DECIMATE
) -> tuple[Recording, dict[str, np.ndarray]]:
    """A noisy 1 kHz recording of a figure-C simulation and the true forces on its grid.

    Parameters
    ----------
    result : SimulationResult
        Figure-C simulation (e.g. at dt = 1e-5 s).
    rng : numpy.random.Generator
        Source of the marker noise.
    noise_sd : float
        Marker noise sd in m.
    step : int
        Keep every ``step``-th sample.

    Returns
    -------
    Recording
        ``t, x0..x4, P_ext``.
    dict
        True ``f1..f4`` and element forces ``P11..P32``, ``P1..P3`` (N) at the samples.
    """
    t = result.t[::step]
    cols = {
        f"x{k}": result[f"x{k}"][::step] + noise_sd * rng.standard_normal(t.size) for k in range(5)
    }
    cols["P_ext"] = result["P_ext"][::step]
    U = result.u[:, ::step]
    f = result.muscle.nodal_force_matrix @ U
    truth = {n: f[i] for i, n in enumerate(NODAL_FORCES)}
    for i, n in enumerate(("P11", "P12", "P21", "P22", "P31", "P32")):
        truth[n] = U[1 + i]
    truth["P2"] = truth["P21"]
    truth["P1"], truth["P3"] = truth["P11"], truth["P31"]
    rec = Recording(t, cols, metadata={"source": "figure C, 1 kHz, noise 0.02 mm"})
    return rec, truth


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
    from ..demo import DemoSection
    from ..presets import figure_c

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

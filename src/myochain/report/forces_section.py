"""Report step "forces": internal forces with their bands, what the recording determines,
and the balance verdict."""

from __future__ import annotations

import os
from typing import Any

from ..signals import NODAL_FORCES
from .context import ReportContext
from .document import Section

__all__ = ["forces_section", "params_file"]


def params_file(ctx: ReportContext) -> str:
    """Name of the parameter JSON in the output folder that the commands read.

    Parameters
    ----------
    ctx : ReportContext
        With ``params``; the file is written from them when no step wrote one.

    Returns
    -------
    str
        File name, relative to the output folder.
    """
    if ctx.params_file is None:
        ctx.params.save(os.path.join(ctx.out_dir, "params.json"))
        ctx.params_file = "params.json"
    return ctx.params_file


def _observability(joint: Any) -> tuple[list[str], Any]:
    """The observability view of the joint estimate, if it has one.

    Returns its text lines (none when the estimate's summary already has its table) and
    the object (for its diagnostics); what the rank of eq. 7 says is in the forces'
    summary either way.
    """
    view = getattr(getattr(joint, "joint", None), "observability", None)
    if view is None:
        return ["Observability view by frequency: not available in this version of myochain."], None
    return [], view


def forces_section(ctx: ReportContext) -> Section:
    """Recover the internal forces by the joint model; with a simulated truth, every model.

    Parameters
    ----------
    ctx : ReportContext
        With the recording, parameters and (from the kinematics step) the smoothed
        kinematics; stores the joint estimate as ``results["forces"]``.

    Returns
    -------
    Section
    """
    from ..forces.balance import MIN_STRETCH
    from ..forces.inversion import invert
    from ..forces.metrics import nrmse

    rec = ctx.recording
    kin = ctx.results.get("kinematics")
    truth = ctx.truth
    models = ("joint", "balanced", "unbalanced") if truth is not None else ("joint",)
    rows = []
    texts = []
    joint = None
    for model in models:
        res = invert(ctx.muscle, rec, model, kinematics=kin, kernel_residual=False)
        if model == "joint":
            joint = res
            texts.append(res.summary())
        if truth is not None:
            row: dict[str, Any] = {"model": model}
            for n in NODAL_FORCES:
                row[f"NRMSE {n} [%]"] = round(100 * nrmse(truth[n], res[n]), 2)
            rows.append(row)
    ctx.results["forces"] = joint
    obs_lines, obs = _observability(joint)
    texts.extend(obs_lines)
    # invert tests the longest stretch without missing markers; none when it is short
    balance = joint.balance
    if balance is None:
        texts.append(f"Balance test: no stretch of {MIN_STRETCH:g} s without missing markers.")
    if balance is not None:
        verdict = (
            "the recording is consistent with balanced forces (eq. 5)"
            if balance.balanced
            else "the balance test rejects balanced forces (eq. 5); wrong K or L give the "
            "same symptom"
        )
    else:
        verdict = "no balance test"
    if truth is not None:
        texts.insert(
            0,
            "NRMSE = RMSE / (max - min) of the true force, on the recording's grid. The "
            "balanced (eq. 5) and unbalanced (eq. 7) rows are algebraic in the smoothed "
            "accelerations of the noisy markers and amplify their errors; they give the "
            "same nodal forces f1..f4 (they differ only in how those split into element "
            "forces). The joint model estimates the forces together with the motion and is "
            "the one reported; the two rows show why.",
        )
    fig = joint.plot(truth=truth, title="Internal forces, joint model, +/- 2 sd")
    caption = (
        "Nodal forces f1..f4 (top) and element forces (bottom) in N against time in s, "
        "estimated by the joint Kalman smoother, with +/- 2 sd bands."
    )
    if truth is not None:
        caption += " Black dashed: the simulated truth."
    name = ctx.savefig(fig, "forces_joint.png", caption)
    pfile = params_file(ctx)
    return Section(
        "Internal forces",
        "\n".join(texts),
        [name],
        rows or None,
        verdict=f"joint model; {verdict}",
        commands=[
            ctx.command(
                "invert", ctx.recording_file, "--params", pfile, "--model", model, "--out", out
            )
            for model, out in (("joint", "forces.csv"), ("balanced", "forces_balanced.csv"))
        ],
        results=[joint, *([obs] if obs is not None else [])],
    )

"""Report step "identification": K and L by the paper's method and by the grey-box fit."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from ..errors import IdentificationError
from ..parameters import PART_NAMES
from .context import ReportContext
from .document import Section

__all__ = ["identification_section"]


def _masses_option(masses: Any) -> str:
    return ",".join(repr(float(v)) for v in masses)


def identification_section(ctx: ReportContext) -> Section:
    """Identify K and L: the paper's eqs. 3-4 beside the grey-box output-error fit.

    Parameters
    ----------
    ctx : ReportContext
        With ``masses``. The recording is ``results["identification_recording"]`` when an
        earlier step put one there (the demo's simulated protocol), else the report's
        recording; the paper's method runs on ``results["paper_recording"]`` when given,
        else on the same recording with the smoothed kinematics of the kinematics step.
        When ``ctx.params`` is None the grey-box estimate becomes the report's
        parameters (written as ``params.json``). ``ctx.truth_params`` adds the truth.

    Returns
    -------
    Section
        K (N/m) and L (N s/m) per part with standard errors, and the fit residuals.
    """
    from ..identification.greybox import greybox_identify
    from ..identification.paper import paper_identify
    from ..io.atomic import atomic_write_text

    rec = ctx.results.get("identification_recording", ctx.recording)
    paper_rec = ctx.results.get("paper_recording")
    kin = None if paper_rec is not None else ctx.results.get("kinematics")
    masses = np.asarray(ctx.masses, dtype=float)
    lines = []
    try:
        paper = paper_identify(paper_rec if paper_rec is not None else rec, masses, kinematics=kin)
    except IdentificationError as exc:
        paper = None
        lines.append(f"The paper's method cannot run on this recording: {exc}")
    # the command line's defaults, so that the listed ``identify`` command reproduces it
    grey = greybox_identify(rec, masses, start="auto", per=[])
    ctx.results["identification"] = {"paper": paper, "greybox": grey, "recording": rec}
    rec_file = ctx.results.get("identification_file", ctx.recording_file)
    commands = [
        ctx.command(
            "identify",
            rec_file,
            "--masses",
            _masses_option(masses),
            "--per",
            "none",
            "--out",
            "params.json",
        ),
        ctx.command(
            "identify",
            rec_file,
            "--method",
            "paper",
            "--masses",
            _masses_option(masses),
            "--out",
            "params_paper.json",
        ),
    ]
    if ctx.params is None:
        ctx.params = grey.params
        ctx.params_file = "params.json"
        text = json.dumps(grey.to_dict(), indent=2, allow_nan=False) + "\n"
        atomic_write_text(os.path.join(ctx.out_dir, "params.json"), text)
    truth = ctx.truth_params
    rows = []
    for k in range(5):
        row: dict[str, Any] = {"part": PART_NAMES[k]}
        for c, unit in (("K", "N/m"), ("L", "N s/m")):
            if truth is not None:
                row[f"{c} true [{unit}]"] = float(getattr(truth, c)[k])
            if paper is not None:
                row[f"{c} paper [{unit}]"] = float(getattr(paper.params, c)[k])
            row[f"{c} grey-box [{unit}]"] = float(getattr(grey.params, c)[k])
            row[f"{c} se [{unit}]"] = float(getattr(grey, f"{c}_se")[k])
        rows.append(row)
    steps = len(grey.segmentation.steps)
    lines.insert(
        0, f"{steps} load steps found in {rec.t.size} samples ({rec.t[-1] - rec.t[0]:.4g} s)."
    )
    if paper is not None:
        dK = np.abs(paper.params.K / grey.params.K - 1)
        dL = np.abs(paper.params.L / grey.params.L - 1)
        src = "given settled steps" if paper_rec is not None else "the same recording"
        lines.append(
            f"Paper's method (eq. 3 secant at the steady states, eq. 4 in the transients) on "
            f"{src}, kinematics from {paper.kinematics_source}: K differs from the grey-box "
            f"fit by up to {100 * dK.max():.3g} %, L by up to {100 * dL.max():.3g} %."
        )
        if truth is not None:
            lines.append(
                "Paper's method against the truth: largest error K "
                f"{np.abs(paper.params.K / truth.K - 1).max():.2e}, L "
                f"{np.abs(paper.params.L / truth.L - 1).max():.2e}."
            )
    rel_se = np.concatenate([grey.K_se / grey.params.K, grey.L_se / grey.params.L])
    lines.append(
        "Grey-box output-error fit on the raw markers: relative standard errors "
        f"{100 * rel_se.min():.2g} % to {100 * rel_se.max():.2g} %; marker noise sd "
        + ", ".join(f"{1e3 * s:.4f}" for s in grey.noise_sd)
        + " mm."
    )
    if truth is not None:
        errK = np.abs(grey.params.K / truth.K - 1)
        errL = np.abs(grey.params.L / truth.L - 1)
        z = np.abs(
            np.concatenate(
                [(grey.params.K - truth.K) / grey.K_se, (grey.params.L - truth.L) / grey.L_se]
            )
        )
        lines.append(
            f"Grey-box against the truth: largest error K {100 * errK.max():.3f} %, L "
            f"{100 * errL.max():.3f} %; truth within 3 SE for {int((z <= 3).sum())} of 10 "
            "coefficients."
        )
    fig = grey.plot()
    name = ctx.savefig(
        fig,
        "identification_residuals.png",
        "Residuals of the grey-box fit (simulated minus measured marker, mm) per marker "
        "against time in s: a good fit leaves white noise of the marker noise level; "
        "structure at the load steps means the model or the load timing does not fit.",
    )
    verdict = f"grey-box K, L with relative SE up to {100 * rel_se.max():.2g} %" + (
        "" if paper is not None else "; paper's method could not run"
    )
    return Section(
        "Identification of stiffness and damping",
        "\n".join(lines),
        [name],
        rows,
        verdict=verdict,
        commands=commands,
        results=[grey, *([paper] if paper is not None else [])],
    )

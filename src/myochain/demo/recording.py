"""The demo's recording: figure C simulated, sampled at 1 kHz with seeded marker noise and
a gap in one marker, with the simulated truth on its samples."""

from __future__ import annotations

import numpy as np

from ..report.context import ReportContext

__all__ = ["figure_c_trial", "NOISE_SD", "RATE", "GAP", "INPUT_STEPS"]

#: Marker noise standard deviation of the demo, m.
NOISE_SD = 2e-5
#: Marker sampling rate of the demo, Hz.
RATE = 1000.0
#: Missing samples put into marker x2 (indices at 1 kHz).
GAP = (180, 230)
#: Times of the steps of figure C's inputs (load and active forces), s: the comparison with
#: the truth leaves out a few ms around them (sub-millisecond transients there).
INPUT_STEPS = (0.0, 0.1, 0.25, 0.4)


def figure_c_trial(ctx: ReportContext) -> None:
    """Put the demo's figure-C recording and its truth into the context (once).

    Parameters
    ----------
    ctx : ReportContext
        Gets ``results["figure_c"]`` (the simulation), ``recording`` (``t, x0..x4,
        P_ext``; x2 missing at :data:`GAP`), ``truth`` (``x, v, a`` of each marker in SI
        and the forces in N, on the recording's samples), ``truth_params`` and
        ``results["input_step_times"]``.
    """
    from ..presets import figure_c, figure_c_recording

    if ctx.recording is not None:
        return
    sim = ctx.results.get("figure_c")
    if sim is None:
        sim = ctx.results["figure_c"] = figure_c(params=ctx.params)
    step = int(round(1.0 / (RATE * (sim.t[1] - sim.t[0]))))
    rec, forces = figure_c_recording(sim, ctx.rng(6), noise_sd=NOISE_SD, step=step)
    rec.columns["x2"][GAP[0] : GAP[1]] = np.nan
    truth = dict(forces)
    for k in "xva":
        truth.update({f"{k}{i}": sim[f"{k}{i}"][::step] for i in range(5)})
    ctx.recording, ctx.truth, ctx.truth_params = rec, truth, ctx.params
    ctx.results["input_step_times"] = INPUT_STEPS
    ctx.masses = ctx.params.m

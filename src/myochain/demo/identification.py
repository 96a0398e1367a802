"""Demo step "identification": the report's identification on a simulated stepwise
protocol of the paper's muscle (the figure-C recording has no settled load steps)."""

from __future__ import annotations

import os

from ..report.context import ReportContext
from ..report.document import Section

__all__ = ["identification_section", "PROTOCOL_SEED"]

#: Seed of the protocol's marker noise (``myochain simulate --seed``).
PROTOCOL_SEED = 5


def identification_section(ctx: ReportContext) -> Section:
    """Grey-box fit on noisy protocol markers; the paper's method on settled, noise-free
    steps with exact derivatives (the conditions the paper assumes).

    Parameters
    ----------
    ctx : ReportContext
        The demo's model (the truth), seed and output folder.

    Returns
    -------
    Section
        True against estimated K (N/m) and L (N s/m) per part, with the fit residuals.
    """
    from ..identification.protocol import simulate_protocol, stepwise_protocol
    from ..report.identification_section import identification_section as report_section

    protocol = stepwise_protocol(step_duration=1.0, rate=1000.0)
    noisy = simulate_protocol(ctx.muscle, protocol, noise_sd=2e-5, rng=ctx.rng(PROTOCOL_SEED))
    settled = simulate_protocol(
        ctx.muscle, stepwise_protocol(step_duration=2.0), noise_sd=0.0, derivatives=True
    )
    noisy.write_csv(os.path.join(ctx.out_dir, "protocol.csv"))
    ctx.results.update(identification_recording=noisy, paper_recording=settled)
    ctx.results["identification_file"] = "protocol.csv"
    ctx.masses, ctx.truth_params = ctx.params.m, ctx.params
    section = report_section(ctx)
    section.text = (
        f"Protocol (protocol.csv): {protocol.n_steps // 2} load levels up and back down, "
        f"{protocol.n_steps} steps of {protocol.step_duration:g} s at {protocol.rate:g} Hz, "
        "markers with 0.02 mm noise. The paper's method runs on noise-free settled steps "
        "(2 s) with exact derivatives, the conditions it assumes; the grey-box fit on the "
        "noisy markers.\n" + section.text
    )
    return section

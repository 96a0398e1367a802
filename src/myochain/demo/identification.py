"""Demo step "identification": identify the paper's muscle from a simulated protocol."""

from __future__ import annotations

import time

import numpy as np

from ..identification.greybox import greybox_identify
from ..identification.paper import paper_identify
from ..identification.protocol import simulate_protocol, stepwise_protocol
from ..parameters import PART_NAMES
from .context import DemoContext, DemoSection

__all__ = ["identification_section"]


def identification_section(ctx: DemoContext) -> DemoSection:
    """Paper's method on settled noise-free data, grey-box fit on noisy markers.

    Parameters
    ----------
    ctx : DemoContext
        The demo's model, seed and output directory.

    Returns
    -------
    DemoSection
        True against estimated K (N/m) and L (N s/m) per part, with the fit residuals.
    """
    truth = ctx.params
    muscle = ctx.muscle
    protocol = stepwise_protocol(step_duration=1.0, rate=1000.0)
    noisy = simulate_protocol(muscle, protocol, noise_sd=2e-5, rng=ctx.rng(5))
    settled = simulate_protocol(
        muscle, stepwise_protocol(step_duration=2.0), noise_sd=0.0, derivatives=True
    )
    paper = paper_identify(settled, truth.m)
    t0 = time.perf_counter()
    grey = greybox_identify(noisy, truth.m, start="quick")
    elapsed = time.perf_counter() - t0
    ctx.results["identification"] = {"paper": paper, "greybox": grey, "recording": noisy}
    name = ctx.savefig(grey.plot(), "identification_residuals.png")
    rows = []
    for k in range(5):
        rows.append(
            {
                "part": PART_NAMES[k],
                "K true [N/m]": float(truth.K[k]),
                "K paper [N/m]": float(paper.params.K[k]),
                "K grey-box [N/m]": float(grey.params.K[k]),
                "K se [N/m]": float(grey.K_se[k]),
                "L true [N s/m]": float(truth.L[k]),
                "L paper [N s/m]": float(paper.params.L[k]),
                "L grey-box [N s/m]": float(grey.params.L[k]),
                "L se [N s/m]": float(grey.L_se[k]),
            }
        )
    errK = np.abs(grey.params.K / truth.K - 1)
    errL = np.abs(grey.params.L / truth.L - 1)
    perK = np.abs(paper.params.K / truth.K - 1)
    perL = np.abs(paper.params.L / truth.L - 1)
    z = np.abs(
        np.concatenate(
            [(grey.params.K - truth.K) / grey.K_se, (grey.params.L - truth.L) / grey.L_se]
        )
    )
    text = (
        f"Protocol: {protocol.n_steps // 2} load levels up and back down, "
        f"{protocol.n_steps} steps of {protocol.step_duration:g} s at {protocol.rate:g} Hz.\n"
        "Paper's method (eq. 3 secant, eq. 4 at the default t_m) on noise-free settled steps "
        f"(2 s) with exact derivatives: largest error K {perK.max():.2e}, L {perL.max():.2e}.\n"
        f"Grey-box output-error fit on markers with 0.02 mm noise ({elapsed:.1f} s): "
        f"largest error K {100 * errK.max():.3f} %, L {100 * errL.max():.3f} %; "
        f"truth within 3 SE for {int((z <= 3).sum())} of 10 coefficients; marker sigma "
        + ", ".join(f"{1e3 * s:.4f}" for s in grey.noise_sd)
        + " mm."
    )
    return DemoSection("Identification of stiffness and damping", text, [name], rows)

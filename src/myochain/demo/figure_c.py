"""Demo step "figure-c": the paper's figure C simulated, with its admissible-state check."""

from __future__ import annotations

import numpy as np

from ..parameters import PART_NAMES
from .context import DemoContext, DemoSection

__all__ = ["figure_c_section"]


def figure_c_section(ctx: DemoContext) -> DemoSection:
    """Simulate the paper's figure C and check the admissible state.

    Parameters
    ----------
    ctx : DemoContext
        The demo context; the simulation is stored as ``results["figure_c"]``.

    Returns
    -------
    DemoSection
        Parameters and displacements at 0.099 s per part, the poles' span, the
        admissible-state report and the figure.
    """
    from ..admissible import check_admissible
    from ..presets import figure_c

    result = figure_c(params=ctx.params)
    ctx.results["figure_c"] = result
    fig = result.plot()
    name = ctx.savefig(
        fig,
        "figure_c.png",
        "The paper's figure C: displacements of the five masses and the forces of the "
        "simulation with the paper's inputs, against time in s.",
    )
    i = int(np.argmin(np.abs(result.t - 0.099)))
    x = [result[f"x{k}"][i] for k in range(5)]
    poles = ctx.muscle.poles
    rows = [
        {
            "part": PART_NAMES[k],
            "K [N/m]": ctx.params.K[k],
            "L [N s/m]": ctx.params.L[k],
            "m [kg]": ctx.params.m[k],
            "x at 0.099 s [mm]": round(1e3 * x[k], 3),
        }
        for k in range(5)
    ]
    report = check_admissible(result)
    text = (
        f"Simulated {result.t.size} samples (dt = {result.t[1] - result.t[0]:g} s, exact "
        f"{result.hold}).\n"
        "Displacements at t = 0.099 s [mm]: "
        + ", ".join(f"x{k} = {round(1e3 * v, 3) + 0.0:+.3f}" for k, v in enumerate(x))
        + f"\nPoles span {poles.real.min():.3g} to {poles.real.max():.3g} 1/s (stiff).\n"
        + str(report)
    )
    if not report.admissible:
        text += (
            "\nWhat this means: in the intervals listed the paper's inputs switch the active "
            "parts on while the external load is zero (0-0.1 s and 0.25-0.4 s), so nothing "
            "outside the muscle resists the contraction and the linear model lets the "
            "tendons carry small compressive forces. A real tendon goes slack instead of "
            "pushing: there the model describes a state a real muscle does not reach. It is "
            "a property of the paper's inputs, reproduced as published, not a fault of the "
            "simulation; inputs with a load that keeps the tendons taut are admissible."
        )
    verdict = (
        "admissible"
        if report.admissible
        else "not admissible: tendons in compression while the load is zero (the paper's inputs)"
    )
    return DemoSection("Figure C: forward simulation", text, [name], rows, verdict=verdict)

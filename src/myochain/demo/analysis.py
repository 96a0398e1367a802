"""The ``analysis`` step of ``myochain demo``: modes, Bode plot, step responses, kernels."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..analysis.components import active_component, passive_component
from ..analysis.frequency import dc_gain, frequency_response
from ..analysis.kernels import ConvolutionKernels
from ..analysis.modal import modes
from ..analysis.protocols import smooth_protocol
from ..analysis.step import step_analysis
from ..simulation import simulate

if TYPE_CHECKING:  # pragma: no cover
    from .context import DemoContext, DemoSection

__all__ = ["analysis_section"]

_PAIRS = "x0:P_ext,x2:P_ext,x4:P_ext,x0:P2,P_ten_or:P_ext"


def analysis_section(ctx: DemoContext) -> DemoSection:
    """Modes and Bode plot of the muscle; kernels of eqs. 8-9 and a check of eq. 7, line 1.

    Parameters
    ----------
    ctx : DemoContext
        The demo's shared context (output directory, model, results).

    Returns
    -------
    DemoSection
        Text, figures and table of the step.
    """
    from .context import DemoSection

    muscle = ctx.muscle
    ma = modes(muscle)
    figs = [
        ctx.savefig(
            ma.plot(title="Poles of the muscle"),
            "analysis_poles.png",
            "Poles of the muscle's state matrix (eq. 6) in the complex plane, 1/s: all real "
            "and negative, spread over seven decades (a stiff system).",
        )
    ]
    fr = frequency_response(muscle, _PAIRS)
    figs.append(
        ctx.savefig(
            fr.plot(title="Bode plot of the muscle"),
            "analysis_bode.png",
            "Magnitude and phase against frequency of the displacements x0, x2, x4 and the "
            "tendon force at the origin in response to the external load P_ext, and of x0 "
            "to the active force P2.",
        )
    )
    st = step_analysis(muscle, "x0:P_ext,x4:P_ext,F_ins:P_ext,P_ten_or:P_ext")
    figs.append(
        ctx.savefig(
            st.plot(),
            "analysis_steps.png",
            "Responses of x0, x4 (m) and the tendon forces F_ins, P_ten_or (N) to a unit "
            "step of the external load P_ext, against time in s.",
        )
    )
    kern = ConvolutionKernels.from_muscle(muscle)
    gains = dc_gain(muscle, _PAIRS)
    lines = [
        "Modes (poles of eq. 6):",
        str(ma),
        f"Static compliance x0/P_ext = {gains['x0/P_ext']:.6g} m/N "
        f"(-sum 1/K_i = {-muscle.params.compliance:.6g} m/N)",
        "",
        kern.table(),
    ]
    # eq. 7, line 1: P_a = P_p - P_ext on a smooth protocol (steps rise within 1e-8 s,
    # beyond any sampled motion), simulated with a first-order hold at 1 MHz.
    t = np.arange(100_001) * 1e-6
    inputs = smooth_protocol(t)
    rec = simulate(muscle, t, inputs, hold="foh")
    Pp = passive_component(kern, t, rec["x0"], rec["v0"], rec["a0"])
    Pa = active_component(kern, t, {k: v for k, v in inputs.items() if k != "P_ext"}, hold="foh")
    resid = np.max(np.abs(Pa - (Pp - rec["P_ext"]))) / np.max(np.abs(Pa))
    lines.append(
        f"\nSmooth protocol (0.1 s at dt = 1e-6 s): max |P_a| = {np.max(np.abs(Pa)):.4g} N; "
        f"eq. 7 line 1, max |P_a - (P_p - P_ext)| / max |P_a| = {resid:.2g}"
    )
    rows = [
        {
            "pole [1/s]": f"{s.real:.6g}{s.imag:+.3g}j" if s.imag else f"{s.real:.6g}",
            "wn [rad/s]": float(w),
            "zeta": float(z),
            "tau [s]": float(-1 / s.real),
        }
        for s, w, z in zip(ma.poles, ma.wn, ma.zeta, strict=True)
    ]
    verdict = (
        f"{len(ma.poles)} poles from {ma.poles.real.min():.3g} to {ma.poles.real.max():.3g} 1/s; "
        f"eq. 7 line 1 holds to {resid:.2g}"
    )
    return DemoSection(
        "Analysis: modes, Bode plot and kernels", "\n".join(lines), figs, rows, verdict=verdict
    )

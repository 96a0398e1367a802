"""Control-theory views of the muscle: modes, frequency and step responses, kernels.

* :func:`modes`: poles, natural frequencies and damping ratios;
* :func:`frequency_response`, :func:`dc_gain`: ``C (jw I - A)^-1 B + D`` per named pair,
  by linear solves in state space;
* :func:`step_analysis`: exact step responses and their metrics per pair;
* :func:`clamped_system`: the 8-state subsystem with x0 prescribed;
* :class:`ConvolutionKernels`: ``A0, A1, A2, s_i, B_i, D_ij`` of eqs. 8-9;
* :func:`passive_component`, :func:`active_component`: ``P_p`` and ``P_a`` of eqs. 8-9
  from sampled signals, in O(N).
"""

from __future__ import annotations

from .._lazy import lazy_exports

#: Exported name -> module that defines it (imported on first use; one name a line).
_EXPORTS = {
    "active_component": ".components",
    "as_kernels": ".components",
    "bode_plot": ".plots",
    "CLAMPED_INPUTS": ".clamped",
    "CLAMPED_STATES": ".clamped",
    "clamped_system": ".clamped",
    "ClampedMatrices": ".clamped",
    "ConvolutionKernels": ".kernels",
    "dc_gain": ".frequency",
    "default_omega": ".frequency",
    "DEFAULT_PAIRS": ".pairs",
    "frequency_response": ".frequency",
    "FrequencyResponse": ".frequency",
    "GainTable": ".frequency",
    "Kernel": ".kernels",
    "KERNEL_FORCES": ".kernels",
    "KernelAccuracyWarning": ".kernels",
    "ModalAnalysis": ".modal",
    "modes": ".modal",
    "Pair": ".pairs",
    "PAIR_INPUTS": ".pairs",
    "parse_pairs": ".pairs",
    "passive_component": ".components",
    "PASSIVE_KERNEL": ".kernels",
    "pole_map": ".plots",
    "step_analysis": ".step",
    "step_grid": ".plots",
    "StepAnalysis": ".step",
    "UNBALANCED_FORCES": ".kernels",
}

__all__ = [
    "CLAMPED_INPUTS",
    "CLAMPED_STATES",
    "DEFAULT_PAIRS",
    "KERNEL_FORCES",
    "PAIR_INPUTS",
    "PASSIVE_KERNEL",
    "UNBALANCED_FORCES",
    "ClampedMatrices",
    "ConvolutionKernels",
    "FrequencyResponse",
    "GainTable",
    "Kernel",
    "KernelAccuracyWarning",
    "ModalAnalysis",
    "Pair",
    "StepAnalysis",
    "active_component",
    "as_kernels",
    "bode_plot",
    "clamped_system",
    "dc_gain",
    "default_omega",
    "frequency_response",
    "modes",
    "parse_pairs",
    "passive_component",
    "pole_map",
    "step_analysis",
    "step_grid",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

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

from .clamped import CLAMPED_INPUTS, CLAMPED_STATES, ClampedMatrices, clamped_system
from .components import active_component, as_kernels, passive_component
from .frequency import FrequencyResponse, GainTable, dc_gain, default_omega, frequency_response
from .kernels import (
    KERNEL_FORCES,
    PASSIVE_KERNEL,
    UNBALANCED_FORCES,
    ConvolutionKernels,
    Kernel,
    KernelAccuracyWarning,
)
from .modal import ModalAnalysis, modes
from .pairs import DEFAULT_PAIRS, PAIR_INPUTS, Pair, parse_pairs
from .plots import bode_plot, pole_map, step_grid
from .step import StepAnalysis, step_analysis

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

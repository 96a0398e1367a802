"""Identification of stiffness K and damping L from a stepwise protocol (paper, section 3).

* :func:`stepwise_protocol`, :func:`simulate_protocol`: the experiment (stepwise
  lengthening from the minimum to the maximum load and back) and synthetic recordings.
* :func:`segment_recording`: the load steps and their steady-state windows.
* :func:`paper_identify`: the paper's method, eq. 3 (K at the steady states) and eq. 4
  (L at an instant of each transient), per step, kind of work and length range.
* :func:`greybox_identify`: the robust method, a maximum-likelihood output-error fit of
  K and L to the raw markers, with standard errors.
* :class:`PiecewiseMuscle`: the work- and length-dependent switched muscle built from a
  table of such estimates.
"""

from __future__ import annotations

from .._lazy import lazy_exports

#: Exported name -> module that defines it (imported on first use; one name a line).
_EXPORTS = {
    "eq3_stiffness": ".paper",
    "eq4_damping": ".paper",
    "Estimate": ".tables",
    "estimates_frame": ".tables",
    "estimates_from_json": ".tables",
    "estimates_to_json": ".tables",
    "greybox_identify": ".greybox",
    "GreyboxResult": ".greybox",
    "IdentificationWarning": ".diagnostics",
    "Kinematics": ".paper",
    "marker_model": ".greybox",
    "paper_identify": ".paper",
    "PaperResult": ".paper",
    "PiecewiseMuscle": ".piecewise",
    "PiecewiseResult": ".piecewise",
    "segment_recording": ".segmentation",
    "Segmentation": ".segmentation",
    "simulate_protocol": ".protocol",
    "Step": ".segmentation",
    "StepProtocol": ".protocol",
    "stepwise_protocol": ".protocol",
    "WORKS": ".piecewise",
}

__all__ = [
    "WORKS",
    "Estimate",
    "GreyboxResult",
    "IdentificationWarning",
    "Kinematics",
    "PaperResult",
    "PiecewiseMuscle",
    "PiecewiseResult",
    "Segmentation",
    "Step",
    "StepProtocol",
    "eq3_stiffness",
    "eq4_damping",
    "estimates_frame",
    "estimates_from_json",
    "estimates_to_json",
    "greybox_identify",
    "marker_model",
    "paper_identify",
    "segment_recording",
    "simulate_protocol",
    "stepwise_protocol",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

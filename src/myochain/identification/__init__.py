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

from .greybox import GreyboxResult, greybox_identify, marker_model
from .paper import (
    IdentificationWarning,
    Kinematics,
    PaperResult,
    eq3_stiffness,
    eq4_damping,
    paper_identify,
)
from .piecewise import WORKS, PiecewiseMuscle, PiecewiseResult
from .protocol import StepProtocol, simulate_protocol, stepwise_protocol
from .segmentation import Segmentation, Step, segment_recording
from .tables import Estimate, estimates_frame, estimates_from_json, estimates_to_json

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

"""Model-free kinematics from noisy markers: Kalman filter and RTS smoother.

:func:`estimate_kinematics` returns, per marker, the smoothed position, velocity and
acceleration with their standard deviations (:class:`KinematicsResult`). The process
models are in :mod:`~myochain.kinematics.models`, filterpy's reference filter in
:mod:`~myochain.kinematics.filter`, the fast steady-state path in
:mod:`~myochain.kinematics.steady_state` and the maximum-likelihood noise levels in
:mod:`~myochain.kinematics.likelihood`.
"""

from .estimate import MIN_OBSERVED, estimate_kinematics, model_weights
from .filter import filterpy_smoother
from .likelihood import NoiseFit, fit_noise, log_likelihood
from .models import (
    MODELS,
    ProcessModel,
    SmootherOutput,
    diffuse_prior,
    process_model,
    reversed_model,
)
from .result import KinematicsResult, derivative_names
from .steady_state import SteadyStateSmoother

__all__ = [
    "MIN_OBSERVED",
    "MODELS",
    "KinematicsResult",
    "NoiseFit",
    "ProcessModel",
    "SmootherOutput",
    "SteadyStateSmoother",
    "derivative_names",
    "diffuse_prior",
    "estimate_kinematics",
    "filterpy_smoother",
    "fit_noise",
    "log_likelihood",
    "model_weights",
    "process_model",
    "reversed_model",
]

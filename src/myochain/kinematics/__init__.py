"""Model-free kinematics from noisy markers: Kalman filter and RTS smoother.

:func:`estimate_kinematics` returns, per marker, the smoothed position, velocity and
acceleration with their standard deviations (:class:`KinematicsResult`). The process
models are in :mod:`~myochain.kinematics.models` (each one a model for the estimation
core, :mod:`myochain.estimation`, which filters and smooths), filterpy's reference filter
in :mod:`~myochain.kinematics.filter` and the maximum-likelihood noise levels in
:mod:`~myochain.kinematics.likelihood`.
"""

from .estimate import MIN_OBSERVED, estimate_kinematics, model_weights
from .filter import filterpy_smoother
from .likelihood import NoiseFit, fit_noise, log_likelihood
from .models import (
    MODELS,
    ProcessModel,
    diffuse_prior,
    process_model,
    reversed_model,
)
from .result import KinematicsResult, derivative_names

__all__ = [
    "MIN_OBSERVED",
    "MODELS",
    "KinematicsResult",
    "NoiseFit",
    "ProcessModel",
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

"""Model-free kinematics from noisy markers: Kalman filter and RTS smoother.

:func:`estimate_kinematics` returns, per marker, the smoothed position, velocity and
acceleration with their standard deviations (:class:`KinematicsResult`). The process
models are in :mod:`~myochain.kinematics.models` (each one a model for the estimation
core, :mod:`myochain.estimation`, which filters and smooths), filterpy's reference filter
in :mod:`~myochain.kinematics.filter` and the maximum-likelihood noise levels in
:mod:`~myochain.kinematics.likelihood`.
"""

from __future__ import annotations

from .._lazy import lazy_exports

#: Exported name -> module that defines it (imported on first use; one name a line).
_EXPORTS = {
    "derivative_names": ".result",
    "diffuse_prior": ".models",
    "estimate_kinematics": ".estimate",
    "filterpy_smoother": ".filter",
    "fit_noise": ".likelihood",
    "KinematicsResult": ".result",
    "log_likelihood": ".likelihood",
    "MIN_OBSERVED": ".estimate",
    "model_weights": ".estimate",
    "MODELS": ".models",
    "NoiseFit": ".likelihood",
    "process_model": ".models",
    "ProcessModel": ".models",
    "reversed_model": ".models",
}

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

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""Linear-Gaussian state estimation: one Kalman filter and RTS smoother for the package.

A model (:class:`LinearGaussianModel`: ``F, G, H, Q, R``) goes in, a
:class:`StateEstimate` (means ``(n, N)``, innovations, log-likelihood, covariances on
request) comes out. The filter and the smoother run with their steady-state gains as
linear time-invariant filters on the block recursion wherever the covariance is the
steady one, and the exact time-varying recursion only where it is not: at a non-steady
start, in and after gaps (some or all measurement rows missing) and, for the smoother's
covariance, before gaps and at the end (:mod:`~myochain.estimation.kalman`).
The kinematics of one marker and the force-augmented muscle are two such models.
"""

from .kalman import (
    Measurements,
    exact_smoother,
    kalman_filter,
    perturbation_response,
    rts_smoother,
    smooth,
)
from .model import LinearGaussianModel, van_loan
from .result import DecayWindow, StateEstimate, Window
from .steady import SteadyState, smoother_gain, solve_riccati, solve_stein, steady_state

__all__ = [
    "DecayWindow",
    "LinearGaussianModel",
    "Measurements",
    "StateEstimate",
    "SteadyState",
    "Window",
    "exact_smoother",
    "kalman_filter",
    "perturbation_response",
    "rts_smoother",
    "smooth",
    "smoother_gain",
    "solve_riccati",
    "solve_stein",
    "steady_state",
    "van_loan",
]

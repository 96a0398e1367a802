"""Model-free process models of one marker coordinate and their exact discretisation.

Each model is a chain of integrators driven by white noise, observed in position with
white measurement noise of variance ``r`` (m^2):

* ``"white-jerk"`` (continuous Wiener-process acceleration): states position, velocity,
  acceleration; the jerk is continuous-time white noise of intensity ``q`` (power
  spectral density, m^2/s^5). The position is locally a quintic spline.
* ``"constant-acceleration"`` (discrete Wiener-process acceleration, the "nearly constant
  acceleration" model of Bar-Shalom): the acceleration is constant over each sampling
  interval and changes by a random increment of variance ``q dt`` between samples
  (``q`` in m^2/s^5, the jerk intensity of the same random walk).
* ``"white-snap"`` (one more integrator): states position to jerk; the snap is white
  noise of intensity ``q`` (m^2/s^7).
* ``"adaptive"``: the white-snap chain with an intensity ``q_k`` of its own for every
  sampling interval, all fitted by type-II maximum likelihood
  (:mod:`myochain.estimation.adaptive`): it follows impacts and bursts and stays smooth
  elsewhere.

``F`` and ``Q`` are exact for the sampling interval: ``F = expm(A dt)`` and
``Q = q * integral_0^dt expm(A s) b b' expm(A' s) ds`` (Van Loan's integral,
:func:`myochain.estimation.van_loan`, here in closed form entry by entry so that the tiny
position entries keep their relative precision) for the continuous models.

:meth:`ProcessModel.state_space` hands a model with its noise levels to the estimation
core (:mod:`myochain.estimation`), in the balanced units ``x_i dt^i`` (all in m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .._validation import check_choice
from ..errors import ParameterError
from ..estimation import LinearGaussianModel
from ..estimation.adaptive import integrator_chain

__all__ = [
    "Model",
    "ModelChoice",
    "MODELS",
    "ProcessModel",
    "process_model",
    "diffuse_prior",
    "reversed_model",
    "DIFFUSE_SCALE",
    "ADAPTIVE_ORDER",
    "ADAPTIVE_UNIT",
]

Model = Literal["white-jerk", "constant-acceleration", "white-snap"]
ModelChoice = Literal[
    "white-jerk", "constant-acceleration", "white-snap", "adaptive", "auto", "select"
]
#: The stationary process models, in the order ``model="auto"`` tries them.
MODELS: tuple[str, ...] = ("white-jerk", "constant-acceleration", "white-snap")
#: States of the ``"adaptive"`` chain (white snap: position to jerk).
ADAPTIVE_ORDER = 4
#: Unit of the adaptive model's interval intensities (snap power spectral density).
ADAPTIVE_UNIT = "m^2/s^7"

#: Prior variance of the initial state, in units of the measurement variance scaled by
#: ``dt^(-2 i)`` for derivative ``i``: a practically diffuse start (prior standard
#: deviations 100 times the noise over the sampling interval's power) that keeps the RTS
#: covariances at the first samples accurate (a larger scale cancels their digits).
DIFFUSE_SCALE = 1e4


@dataclass(frozen=True)
class ProcessModel:
    """Discrete-time matrices of one process model for one sampling interval.

    Attributes
    ----------
    name : str
        One of :data:`MODELS`.
    dt : float
        Sampling interval in s.
    F : numpy.ndarray, shape (n, n)
        State transition over ``dt``; states are position (m) and its derivatives
        (m/s, m/s^2, ...).
    Q1 : numpy.ndarray, shape (n, n)
        Process-noise covariance over ``dt`` for unit intensity; ``Q = q * Q1``.
    intensity_unit : str
        Unit of the intensity ``q``.
    """

    name: str
    dt: float
    F: np.ndarray
    Q1: np.ndarray
    intensity_unit: str

    @property
    def n_states(self) -> int:
        """Number of states (3, or 4 for ``"white-snap"``)."""
        return int(self.F.shape[0])

    @property
    def H(self) -> np.ndarray:
        """Measurement matrix (1 x n): the position is observed."""
        H = np.zeros((1, self.n_states))
        H[0, 0] = 1.0
        return H

    def Q(self, intensity: float) -> np.ndarray:
        """Process-noise covariance over ``dt`` for intensity ``q`` (see ``intensity_unit``)."""
        return float(intensity) * self.Q1

    def state_space(self, r: float, q: float) -> LinearGaussianModel:
        """The model with measurement variance ``r`` (m^2) and intensity ``q``.

        Parameters
        ----------
        r : float
            Measurement variance in m^2.
        q : float
            Process intensity (unit :attr:`intensity_unit`).

        Returns
        -------
        LinearGaussianModel
            With ``scale = dt^-i`` for derivative ``i`` (balanced units: every state in m).

        Raises
        ------
        ParameterError
            If ``r`` or ``q`` is not finite and positive.
        """
        for name, value in (("r", r), ("q", q)):
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be finite and positive, got {value!r}")
        scale = self.dt ** -np.arange(self.n_states, dtype=float)
        return LinearGaussianModel(self.F, self.H, self.Q(q), [[float(r)]], scale=scale)

    def dimensionless(self, ratio: float) -> float:
        """``ratio * dt^(2 n - 1)`` for an intensity-to-measurement-variance ``ratio``."""
        return float(ratio) * self.dt ** (2 * self.n_states - 1)


def _integrator_chain(n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``F`` and unit-intensity ``Q`` of an ``n``-state integrator chain over ``dt``.

    The closed forms of :func:`myochain.estimation.adaptive.integrator_chain` (entry by
    entry, so that the tiny position entries keep their relative precision) with the
    reference interval 1 s.
    """
    F, Q = integrator_chain(n, np.array([float(dt)]))
    return F[0], Q[0]


def process_model(name: str, dt: float) -> ProcessModel:
    """The discrete-time process model ``name`` for the sampling interval ``dt`` (s).

    Parameters
    ----------
    name : {"white-jerk", "constant-acceleration", "white-snap"}
        The process model (see the module documentation).
    dt : float
        Sampling interval in s, positive.

    Returns
    -------
    ProcessModel
    """
    check_choice(name, "model", MODELS)
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt must be finite and positive (s), got {dt!r}")
    dt = float(dt)
    if name == "white-jerk":
        F, Q1 = _integrator_chain(3, dt)
        unit = "m^2/s^5"
    elif name == "white-snap":
        F, Q1 = _integrator_chain(4, dt)
        unit = "m^2/s^7"
    else:
        F, _ = _integrator_chain(3, dt)
        g = np.array([0.5 * dt * dt, dt, 1.0])
        Q1 = dt * np.outer(g, g)
        unit = "m^2/s^5"
    return ProcessModel(name, dt, F, Q1, unit)


def diffuse_prior(model: ProcessModel, z: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """A practically diffuse prior for the state at the first sample.

    The position starts at the first observed value, the derivatives at zero, with
    variances ``DIFFUSE_SCALE * r / dt^(2 i)``. The prior is proportional to ``r``, so that
    the measurement variance can be profiled out of the likelihood.

    Parameters
    ----------
    model : ProcessModel
    z : numpy.ndarray, shape (N,)
        Marker samples in m (NaN = missing); at least one is observed.
    r : float
        Measurement variance in m^2.

    Returns
    -------
    x0 : numpy.ndarray, shape (n,)
    P0 : numpy.ndarray, shape (n, n)
    """
    n = model.n_states
    x0 = np.zeros(n)
    x0[0] = z[np.flatnonzero(~np.isnan(z))[0]]
    P0 = np.diag([DIFFUSE_SCALE * r * model.dt ** (-2 * i) for i in range(n)])
    return x0, P0


def reversed_model(model: ProcessModel) -> ProcessModel:
    """The same process run backwards in time: ``x[k] = F^-1 x[k+1] + v[k]``.

    With ``v ~ N(0, F^-1 Q F^-T)`` and a flat prior on the last state, the backward model
    gives the paths exactly the density of the forward model with a flat prior on the
    first state (``det F = 1`` for an integrator chain), so a smoother run on the
    reversed samples with it estimates the same posterior.

    Parameters
    ----------
    model : ProcessModel
        The forward model.

    Returns
    -------
    ProcessModel
        ``F`` and ``Q1`` of the backward recursion (same name, ``dt`` and unit).
    """
    Finv, _ = _integrator_chain(model.n_states, -model.dt)
    Q1 = Finv @ model.Q1 @ Finv.T
    return ProcessModel(model.name, model.dt, Finv, 0.5 * (Q1 + Q1.T), model.intensity_unit)

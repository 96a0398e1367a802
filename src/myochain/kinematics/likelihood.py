"""Noise levels of one marker by maximum likelihood of the Kalman innovations.

For a process model with measurement variance ``r`` (m^2) and process intensity ``q``,
the Kalman filter's innovations ``e_k`` are independent Gaussians of variance ``S_k``,
so the log-likelihood of the observed samples is
``-1/2 sum_k (log(2 pi S_k) + e_k^2 / S_k)``. With the prior proportional to ``r``
(:func:`myochain.kinematics.models.diffuse_prior`) the gains depend only on the ratio
``lambda = q / r``, and ``S_k = r s_k(lambda)``. Hence

* both unknown: ``r`` is profiled out in closed form, ``r = mean(e_k^2 / s_k)`` (not
  below the rounding variance of the samples, :func:`rounding_variance`), and the
  concentrated likelihood is maximised over ``log lambda``;
* ``r`` given (or ``q`` given): the likelihood is maximised over ``lambda`` with the other
  one fixed.

The maximisation is over the dimensionless ``theta = log10(lambda dt^(2 n - 1))`` on a
grid of two decades over :data:`THETA_RANGE`, refined by a bounded Brent search between
the neighbours of the best grid point.
The first :data:`DIFFUSE_SAMPLES` observed samples only initialise the practically
diffuse prior and are left out of the likelihood; the same samples are left out for
every model, so that likelihoods of different models are comparable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..estimation import StateEstimate, kalman_filter
from .models import ProcessModel, diffuse_prior

__all__ = [
    "NoiseFit",
    "fit_noise",
    "log_likelihood",
    "rounding_variance",
    "DIFFUSE_SAMPLES",
    "THETA_RANGE",
]

#: Observed samples at the start left out of the likelihood (the states of the largest
#: model, white-snap).
DIFFUSE_SAMPLES = 4
#: Search range of ``log10(q / r * dt^(2 n - 1))``.
THETA_RANGE = (-16.0, 4.0)


@dataclass(frozen=True)
class NoiseFit:
    """Maximum-likelihood noise levels of one marker.

    Attributes
    ----------
    r : float
        Measurement variance in m^2.
    q : float
        Process intensity (unit ``ProcessModel.intensity_unit``).
    log_likelihood : float
        Maximised log-likelihood of the innovations.
    theta : float
        ``log10(q / r * dt^(2 n - 1))`` (dimensionless smoothing level).
    at_bound : bool
        True if the maximum lies on an end of :data:`THETA_RANGE` (then ``q`` is only a
        bound: the data are either nearly noise-free or carry no detectable motion).
    """

    r: float
    q: float
    log_likelihood: float
    theta: float
    at_bound: bool


def _unit_run(z: np.ndarray, model: ProcessModel, ratio: float) -> StateEstimate:
    """Filter with ``r = 1``, ``q = ratio`` (likelihood only), counting the innovations
    after the first :data:`DIFFUSE_SAMPLES` observed samples."""
    x0, P0 = diffuse_prior(model, z, 1.0)
    observed = np.flatnonzero(~np.isnan(z))
    return kalman_filter(
        model.state_space(1.0, ratio),
        z[None, :],
        x0=x0,
        P0=P0,
        keep=(),
        count_from=int(observed[DIFFUSE_SAMPLES]),
        likelihood_only=True,
    )


def rounding_variance(z: np.ndarray) -> float:
    """Variance (m^2) of the rounding of the samples: ``(eps max |z|)^2``.

    No measurement is known better than to its last digit, so this is the smallest
    measurement variance the likelihood may profile. It keeps the estimate finite for a
    marker whose samples are exactly constant (or exactly polynomial), where the
    innovations vanish and the maximum-likelihood variance would be zero.

    Parameters
    ----------
    z : numpy.ndarray, shape (N,)
        Marker samples in m; NaN marks a missing sample.

    Returns
    -------
    float
        ``(eps max |z|)^2`` in m^2 (``eps^2`` m^2 for samples that are all zero).
    """
    obs = z[~np.isnan(z)]
    top = float(np.max(np.abs(obs))) if obs.size else 0.0
    return (np.finfo(float).eps * (top if top > 0 else 1.0)) ** 2


def _nll(run: StateEstimate, r: float | None, r_min: float = 0.0) -> tuple[float, float]:
    """Negative log-likelihood and the ``r`` used (profiled, not below ``r_min``, when
    ``r`` is None) of a run with unit measurement variance."""
    if r is None:
        ll, r = run.profile_loglik(r_min)
        return -ll, r
    return -run.loglik_at_scale(r), r


def log_likelihood(z: np.ndarray, model: ProcessModel, r: float, q: float) -> float:
    """Log-likelihood of the innovations of one marker for given noise levels.

    Parameters
    ----------
    z : numpy.ndarray, shape (N,)
        Marker samples in m; NaN marks a missing sample.
    model : ProcessModel
        Process model.
    r : float
        Measurement variance in m^2.
    q : float
        Process intensity (unit ``model.intensity_unit``).

    Returns
    -------
    float
        Log-likelihood of the innovations after the first :data:`DIFFUSE_SAMPLES`
        observed samples.
    """
    return -_nll(_unit_run(np.asarray(z, dtype=float), model, q / r), r)[0]


def fit_noise(
    z: np.ndarray,
    model: ProcessModel,
    *,
    r: float | None = None,
    q: float | None = None,
) -> NoiseFit:
    """Maximum-likelihood measurement variance and/or process intensity of one marker.

    Parameters
    ----------
    z, model : numpy.ndarray, ProcessModel
        Marker samples (N,) in m (NaN = missing) and the process model.
    r, q : float, optional
        Known measurement variance in m^2 and process intensity (unit
        ``model.intensity_unit``); each estimated when None.

    Returns
    -------
    NoiseFit
    """
    z = np.asarray(z, dtype=float)
    scale = model.dt ** (2 * model.n_states - 1)
    if r is not None and q is not None:
        return NoiseFit(
            float(r), float(q), log_likelihood(z, model, r, q), np.log10(q / r * scale), False
        )

    r_min = rounding_variance(z)

    def objective(theta: float) -> tuple[float, float, float]:
        ratio = 10.0**theta / scale
        run = _unit_run(z, model, ratio)
        if q is None:
            nll, rr = _nll(run, r, r_min)
            return nll, rr, ratio * rr
        rr = q / ratio
        return _nll(run, rr)[0], rr, float(q)

    lo, hi = THETA_RANGE
    grid = np.arange(lo, hi + 0.5, 2.0)
    values = [objective(th)[0] for th in grid]
    i = int(np.argmin(values))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    opt = scipy.optimize.minimize_scalar(
        lambda th: objective(th)[0], bounds=(a, b), method="bounded", options={"xatol": 1e-3}
    )
    theta = float(opt.x) if opt.fun <= values[i] else float(grid[i])
    nll, rr, qq = objective(theta)
    at_bound = theta <= lo + 1e-3 or theta >= hi - 1e-3
    return NoiseFit(float(rr), float(qq), -nll, theta, bool(at_bound))

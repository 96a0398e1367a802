"""The one result type of the estimation core: means, innovations, likelihood, covariances.

Means are ``(n, N)`` (states by samples), innovations ``(p, N)``. Per-sample covariances
are not stored on the stretches where the filter runs with its steady-state gains (there
they equal :attr:`StateEstimate.steady`): only inside the time-varying windows, so that a
14-state estimate over 1e6 samples does not hold 1.5 GB of covariances.
:meth:`StateEstimate.variances` gives the marginal variances ``(n, N)``,
:meth:`StateEstimate.covariances` one sample's or the full ``(n, n, N)`` array on request.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from .steady import SteadyState

__all__ = ["StateEstimate", "Window"]

_KINDS = ("predicted", "filtered", "smoothed")


@dataclass(frozen=True)
class Window:
    """Samples from ``start`` to ``stop - 1`` where a covariance differs from its steady value.

    Attributes
    ----------
    start, stop : int
        Sample range (stop exclusive).
    cov : numpy.ndarray, shape (stop - start, n, n)
        The covariances there, in the balanced coordinates of the estimate.
    """

    start: int
    stop: int
    cov: np.ndarray


@dataclass
class StateEstimate:
    """Kalman filter (and RTS smoother) estimates of one record.

    Attributes
    ----------
    predicted, filtered, smoothed : numpy.ndarray or None, shape (n, N)
        State means before the update at each sample, after it, and smoothed; None where
        the run did not keep them.
    innovations : numpy.ndarray, shape (p, N)
        ``y - H x_predicted`` (measurement units); NaN where a measurement is missing.
    whitened : numpy.ndarray or None, shape (p, N)
        ``S_k^-1 e_k`` on the observed rows, 0 on the missing ones (None unless asked).
    loglik : float
        Gaussian log-likelihood of the innovations.
    quad, logdet : float
        ``sum e' S^-1 e`` and ``sum log det S`` over the samples counted.
    n_obs : int
        Number of measurement values counted.
    steady : SteadyState
        Steady-state gains and covariances (model units).
    windows : list of tuple of int
        ``(start, stop)`` of every time-varying window of the filter.
    """

    predicted: np.ndarray | None
    filtered: np.ndarray | None
    smoothed: np.ndarray | None
    innovations: np.ndarray
    whitened: np.ndarray | None
    loglik: float
    quad: float
    logdet: float
    n_obs: int
    steady: SteadyState
    windows: list[tuple[int, int]] = field(default_factory=list)
    _scale: np.ndarray | None = field(default=None, repr=False)
    _steady_b: SteadyState | None = field(default=None, repr=False)
    _cov: dict[str, list[Window]] = field(default_factory=dict, repr=False)
    _context: dict = field(default_factory=dict, repr=False)

    @property
    def n_samples(self) -> int:
        """Number of samples ``N``."""
        return int(self.innovations.shape[1])

    def loglik_at_scale(self, r: float) -> float:
        """Log-likelihood when ``Q``, ``R`` and the prior covariance are all times ``r``.

        Parameters
        ----------
        r : float
            Common factor, positive.

        Returns
        -------
        float
        """
        return float(-0.5 * (self.logdet + self.n_obs * np.log(2 * np.pi * r) + self.quad / r))

    def profile_loglik(self, r_min: float = 0.0) -> tuple[float, float]:
        """Log-likelihood maximised over a common factor ``r`` of Q, R and the prior.

        Parameters
        ----------
        r_min : float
            Smallest factor admitted.

        Returns
        -------
        tuple of float
            ``(log-likelihood, r)`` with ``r = max(quad / n_obs, r_min)``.
        """
        r = max(self.quad / max(self.n_obs, 1), r_min, np.finfo(float).tiny)
        return self.loglik_at_scale(r), float(r)

    def _steady_cov(self, kind: str) -> np.ndarray:
        ss = self._steady_b
        value = {"predicted": ss.P, "filtered": ss.Pf, "smoothed": ss.Ps}[kind]
        if value is None:
            raise ParameterError(f"the {kind} covariance was not computed")
        return value

    def _check_kind(self, kind: str) -> None:
        if kind not in _KINDS or kind not in self._cov:
            have = [k for k in _KINDS if k in self._cov]
            raise ParameterError(f"kind must be one of {have}, got {kind!r}")

    def _unscale(self, P: np.ndarray) -> np.ndarray:
        if self._scale is None:
            return P
        s = self._scale
        return P * np.multiply.outer(s, s).reshape((1,) * (P.ndim - 2) + (s.size, s.size))

    def variances(self, kind: str = "smoothed", transform: object = None) -> np.ndarray:
        """Marginal variances of the states, or of linear combinations of them, at every
        sample.

        Parameters
        ----------
        kind : {"predicted", "filtered", "smoothed"}
            Which covariance.
        transform : array_like, shape (m, n), optional
            Matrix ``M`` (in the model's units): the variances of ``M x`` instead of those
            of ``x``, from the full covariances (never stored for every sample).

        Returns
        -------
        numpy.ndarray, shape (n, N) or (m, N)
            Squares of the state units (of the units of ``M x``).
        """
        self._check_kind(kind)
        if transform is None:
            steady = np.diag(self._steady_cov(kind))
            out = np.repeat(steady[:, None], self.n_samples, axis=1)
            for w in self._cov[kind]:
                out[:, w.start : w.stop] = np.diagonal(w.cov, axis1=1, axis2=2).T
            if self._scale is not None:
                out *= (self._scale**2)[:, None]
            return out
        M = np.asarray(transform, dtype=float)
        n = self._steady_cov(kind).shape[0]
        if M.ndim != 2 or M.shape[1] != n:
            raise ParameterError(f"transform must have shape (m, {n}), got {M.shape}")
        if self._scale is not None:
            M = M * self._scale[None, :]  # the covariances are kept in balanced units
        steady = np.einsum("ij,jk,ik->i", M, self._steady_cov(kind), M)
        out = np.repeat(steady[:, None], self.n_samples, axis=1)
        for w in self._cov[kind]:
            out[:, w.start : w.stop] = np.sum((M @ w.cov) * M, axis=2).T
        return out

    def covariances(self, kind: str = "smoothed", k: int | None = None) -> np.ndarray:
        """The covariance at sample ``k``, or all of them (memory: ``8 n^2 N`` bytes).

        Parameters
        ----------
        kind : {"predicted", "filtered", "smoothed"}
            Which covariance.
        k : int, optional
            One sample.

        Returns
        -------
        numpy.ndarray, shape (n, n, N), or (n, n) for one sample
        """
        self._check_kind(kind)
        steady = self._steady_cov(kind)
        if k is not None:
            k = int(k) % self.n_samples
            inside = [w.cov[k - w.start] for w in self._cov[kind] if w.start <= k < w.stop]
            return self._unscale(inside[0] if inside else steady)
        out = np.empty((self.n_samples,) + steady.shape)
        out[:] = steady
        for w in self._cov[kind]:
            out[w.start : w.stop] = w.cov
        return self._unscale(out).transpose(1, 2, 0)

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

__all__ = ["StateEstimate", "Window", "DecayWindow"]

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

    def at(self, i: int) -> np.ndarray:
        """The covariance at sample ``start + i`` (n, n)."""
        return self.cov[i]

    def quadratic(self, M: np.ndarray) -> np.ndarray:
        """``diag(M P_k M')`` at every sample of the window, shape (m, stop - start)."""
        return np.sum((M @ self.cov) * M, axis=2).T

    def diagonal(self) -> np.ndarray:
        """The variances at every sample of the window, shape (n, stop - start)."""
        return np.diagonal(self.cov, axis1=1, axis2=2).T


class DecayWindow(Window):
    """A covariance that returns to its steady value ``base`` in closed form: kept as
    blocks, never as one array per sample unless :attr:`cov` is asked for.

    Over a block ``[lo, hi)`` the covariance at sample ``hi - 1 - j`` is ``base +
    sym(A_j D A_j' + E_j)`` (``sym(X) = (X + X') / 2``), with tables ``A`` and ``E``
    shared by all blocks and one ``D`` per block: the smoothed covariance of a steady
    stretch going back from the end of a record (``A_j = J^(j+1)``), which a force with an
    intensity near zero keeps away from its steady value over the whole record (8 n^2 N
    bytes as arrays: 1.6 GB for 1e6 samples of 14 states).

    Parameters
    ----------
    base : numpy.ndarray, shape (n, n)
        The steady covariance.
    A, E : numpy.ndarray, shape (B, n, n)
        The tables (at least as long as the longest block).
    blocks : list of (int, int, numpy.ndarray)
        ``(lo, hi, D)``, contiguous and increasing, covering the window.
    """

    def __init__(self, base: np.ndarray, A: np.ndarray, E: np.ndarray, blocks: list[tuple]) -> None:
        object.__setattr__(self, "start", int(blocks[0][0]))
        object.__setattr__(self, "stop", int(blocks[-1][1]))
        object.__setattr__(self, "_parts", (base, A, E, tuple(blocks)))

    def __repr__(self) -> str:
        return f"DecayWindow(start={self.start}, stop={self.stop}, blocks={len(self._parts[3])})"

    def _lags(self, D: np.ndarray, lags: slice) -> np.ndarray:
        """``base + sym(A_j D A_j' + E_j)`` for the lags ``j`` of a block from ``D``."""
        base, A, E, _ = self._parts
        Dm = A[lags] @ D @ A[lags].transpose(0, 2, 1) + E[lags]
        return 0.5 * (Dm + Dm.transpose(0, 2, 1)) + base

    @property
    def cov(self) -> np.ndarray:  # type: ignore[override]
        """Every covariance of the window, shape (stop - start, n, n) (materialised)."""
        base = self._parts[0]
        out = np.empty((self.stop - self.start, *base.shape))
        for lo, hi, D in self._parts[3]:
            out[lo - self.start : hi - self.start] = self._lags(D, slice(hi - lo))[::-1]
        return out

    def at(self, i: int) -> np.ndarray:
        """The covariance at sample ``start + i`` (n, n)."""
        k = self.start + int(i)
        for lo, hi, D in self._parts[3]:
            if lo <= k < hi:
                j = hi - 1 - k
                return self._lags(D, slice(j, j + 1))[0]
        raise IndexError(f"sample {k} is outside the window [{self.start}, {self.stop})")

    def quadratic(self, M: np.ndarray) -> np.ndarray:
        """``diag(M P_k M')`` at every sample of the window, shape (m, stop - start)."""
        base, A, E, blocks = self._parts
        m, n = M.shape
        out = np.empty((m, self.stop - self.start))
        steady = np.sum((M @ base) * M, axis=1)
        ME = np.sum((M @ E) * M, axis=2)  # (B, m): the same for every block
        # diag(M A_j D A_j' M') = sum_ab (M A_j)[:, a] (M A_j)[:, b] D[a, b]: for all the
        # blocks of one length at once, one product of their D (as rows) with the table
        # of those outer products (a record of 1e6 samples has thousands of blocks)
        by_length: dict[int, list[int]] = {}
        for i, (lo, hi, _) in enumerate(blocks):
            by_length.setdefault(hi - lo, []).append(i)
        for b, members in by_length.items():
            MA = M @ A[:b]  # (b, m, n)
            outer = (MA[:, :, :, None] * MA[:, :, None, :]).reshape(b * m, n * n)
            Ds = np.stack([blocks[i][2] for i in members]).reshape(len(members), n * n)
            q = (Ds @ outer.T).reshape(len(members), b, m) + ME[:b]
            for g, i in enumerate(members):
                lo, hi, _ = blocks[i]
                out[:, lo - self.start : hi - self.start] = (q[g, ::-1] + steady).T
        return out

    def diagonal(self) -> np.ndarray:
        """The variances at every sample of the window, shape (n, stop - start)."""
        return self.quadratic(np.eye(self._parts[0].shape[0]))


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
                out[:, w.start : w.stop] = w.diagonal()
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
            out[:, w.start : w.stop] = w.quadratic(M)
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
            inside = [w.at(k - w.start) for w in self._cov[kind] if w.start <= k < w.stop]
            return self._unscale(inside[0] if inside else steady)
        out = np.empty((self.n_samples,) + steady.shape)
        out[:] = steady
        for w in self._cov[kind]:
            out[w.start : w.stop] = w.cov
        return self._unscale(out).transpose(1, 2, 0)

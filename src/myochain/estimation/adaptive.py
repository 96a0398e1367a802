"""An integrator chain whose process intensity changes from one sampling interval to the next.

The model of one signal sampled at times ``t_0 < ... < t_{N-1}`` (any spacing) is an
integrator chain of ``n`` states (position and its ``n - 1`` derivatives) driven by white
noise of intensity ``q_k`` over interval ``k`` (``t_k`` to ``t_{k+1}``) and observed in
position with white noise of variance ``r``:

``x[k+1] = F_k x[k] + w[k]``, ``w[k] ~ N(0, q_k Q1_k)``, ``y[k] = x_0[k] + v[k]``,
``v ~ N(0, r)``,

with ``F_k`` and ``Q1_k`` the exact discretisation over ``dt_k = t_{k+1} - t_k`` (the
closed forms of :func:`integrator_chain`). The first state has a flat (improper) prior, so
the estimate at the first and last samples is the one the data give, without a diffuse
start to wash out.

For given ``q_k`` and ``r`` the posterior of all states is Gaussian with a block-tridiagonal
precision ``J`` (blocks ``n x n``); it is factored as a banded matrix
(:func:`scipy.linalg.cholesky_banded`, ``O(N n^3)``), the means come from the banded
solve and the marginal covariances (and the covariance between neighbouring states) from
the factor by the selected-inverse (Takahashi) recursion
``S_kk = W_k + M_k' S_{k+1,k+1} M_k`` with ``W_k = (L_kk L_kk')^-1`` and
``M_k = L_{k+1,k} L_kk^-1``, evaluated as an associative scan in ``log2 N`` vectorised
steps instead of a loop over the samples.

The ``q_k`` and ``r`` are set by type-II maximum likelihood (sparse Bayesian learning, or
automatic relevance determination). First one intensity for all intervals (the
stationary model) by MacKay's fixed point ``q <- sum a_k / sum g_k``, with
``a_k = E[w_k]' Q1_k^-1 E[w_k]`` and ``g_k = n - tr(Q1_k^-1 Cov w_k) / q`` (the number of
the ``n`` noise directions of interval ``k`` the data determine); then each interval on
its own by expectation-maximisation, ``q_k <- (a_k + tr(Q1_k^-1 Cov w_k)) / n``, which
never lowers the likelihood (the fixed point per interval is unstable where ``g_k`` is
tiny). The measurement variance follows
``r <- sum (y_k - E x_0[k])^2 / (N_obs - sum Var x_0[k] / r)`` throughout. Each stage
stops when the estimate of the state ``n - 2`` (the acceleration of white snap) changes
by less than ``tol`` relative to its RMS. Intervals the data do not need fall towards
the floor; intervals with a burst keep a large intensity.

The marginal variances returned are those of the posterior with every ``q_k`` raised to
the largest within ``n`` intervals (a margin for the uncertainty of where a burst
starts; the uncertainty of the ``q_k`` is not otherwise included).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
import scipy.linalg

from ..errors import ParameterError

__all__ = [
    "AdaptiveFit",
    "adaptive_smooth",
    "integrator_chain",
    "MIN_ORDER",
    "MAX_ORDER",
]

#: Smallest and largest number of states of the chain (white jerk: 3, white snap: 4).
MIN_ORDER, MAX_ORDER = 2, 6
#: Floor of every ``q_k`` relative to the largest (keeps ``J`` well conditioned).
_FLOOR = 1e-8


def integrator_chain(n: int, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact transition and unit-intensity noise of an ``n``-state integrator chain.

    In balanced units (state ``i`` times ``h^i`` for a reference interval ``h``) and for
    intervals ``tau`` given in units of ``h``: ``F[i, j] = tau^(j-i) / (j-i)!`` and
    ``Q1[i, j] = tau^p / ((n-1-i)! (n-1-j)! p)`` with ``p = 2 n - 1 - i - j``; the physical
    noise covariance for intensity ``q`` is ``q h^(2 n - 1) Q1`` in the balanced units.

    Parameters
    ----------
    n : int
        Number of states.
    tau : numpy.ndarray, shape (K,)
        Interval lengths in units of the reference interval (dimensionless, positive).

    Returns
    -------
    F, Q1 : numpy.ndarray, shape (K, n, n)
    """
    tau = np.asarray(tau, dtype=float)
    F = np.zeros((tau.size, n, n))
    Q1 = np.zeros((tau.size, n, n))
    for i in range(n):
        for j in range(n):
            if j >= i:
                F[:, i, j] = tau ** (j - i) / factorial(j - i)
            p = 2 * n - 1 - i - j
            Q1[:, i, j] = tau**p / (factorial(n - 1 - i) * factorial(n - 1 - j) * p)
    return F, Q1


@dataclass(frozen=True)
class AdaptiveFit:
    """The posterior of an integrator chain with per-interval intensities.

    Attributes
    ----------
    mean : numpy.ndarray, shape (n, N)
        Posterior means of position (m) and its derivatives (m/s^i) at every sample.
    variance : numpy.ndarray, shape (n, N)
        Their marginal posterior variances.
    intensity : numpy.ndarray, shape (N - 1,)
        Fitted ``q_k`` of every interval, m^2/s^(2 n - 1).
    noise_var : float
        Measurement variance ``r`` in m^2 (fitted unless given).
    log_likelihood : float
        Log marginal likelihood of the observed samples at the fitted values (flat prior
        on the first state; comparable between fits of the same samples and order only).
    iterations : int
        Fixed-point iterations run (stationary start included).
    converged : bool
        True if the stopping rule was met before ``max_iter``.
    """

    mean: np.ndarray
    variance: np.ndarray
    intensity: np.ndarray
    noise_var: float
    log_likelihood: float
    iterations: int
    converged: bool

    @property
    def active(self) -> int:
        """Intervals whose intensity is above a thousandth of the median one."""
        return int(np.sum(self.intensity > 1e3 * np.median(self.intensity)))


class _Chain:
    """The banded posterior of the chain for one signal; :meth:`solve` for given ``q, r``."""

    def __init__(self, t: np.ndarray, y: np.ndarray, n: int) -> None:
        self.n, self.N = n, t.size
        d = np.diff(t)
        self.h = float(np.median(d))
        self.F, C = integrator_chain(n, d / self.h)
        self.Ci = np.linalg.inv(C)
        self.logdetC = np.linalg.slogdet(C)[1]
        self.obs = ~np.isnan(y)
        self.offset = float(np.mean(y[self.obs]))
        self.y = np.where(self.obs, y - self.offset, 0.0)
        self.n_obs = int(self.obs.sum())
        self.scale = self.h ** -np.arange(n, dtype=float)
        Fi = self.F
        # Per unit precision 1/lambda: the blocks F' Ci F, Ci and -Ci F of interval k.
        self._FtCF = np.einsum("kji,kjl,klm->kim", Fi, self.Ci, Fi)
        self._CF = -np.einsum("kij,kjl->kil", self.Ci, Fi)

    def solve(self, lam: np.ndarray, r: float) -> dict[str, np.ndarray | float]:
        """Means, marginal and neighbour covariances (balanced units) for ``lambda_k, r``."""
        n, N = self.n, self.N
        inv = (1.0 / lam)[:, None, None]
        D = np.zeros((N, n, n))
        D[:-1] += self._FtCF * inv
        D[1:] += self.Ci * inv
        D[self.obs, 0, 0] += 1.0 / r
        O = self._CF * inv  # J_{k+1,k}
        ab = np.zeros((2 * n, N, n))
        for i in range(n):
            for j in range(i + 1):
                ab[i - j, :, j] = D[:, i, j]
            for j in range(n):
                if 0 < n + i - j < 2 * n:
                    ab[n + i - j, :-1, j] = O[:, i, j]
        ab = ab.reshape(2 * n, N * n)
        c = scipy.linalg.cholesky_banded(ab, lower=True)
        rhs = np.zeros((N, n))
        rhs[:, 0] = self.y / r
        mu = scipy.linalg.cho_solve_banded((c, True), rhs.ravel()).reshape(N, n)
        c3 = c.reshape(2 * n, N, n)
        L = np.zeros((N, n, n))
        B = np.zeros((N - 1, n, n))
        for i in range(n):
            for j in range(i + 1):
                L[:, i, j] = c3[i - j, :, j]
            for j in range(n):
                if n + i - j < 2 * n:
                    B[:, i, j] = c3[n + i - j, :-1, j]
        Li = _lower_inverse(L)
        W = np.swapaxes(Li, 1, 2) @ Li
        M = np.zeros((N, n, n))
        M[:-1] = B @ Li[:-1]
        S = _suffix_scan(W, M)
        # S_{k+1,k} = -S_{k+1,k+1} M_k
        S10 = -S[1:] @ M[:-1]
        logdet = 2.0 * float(np.sum(np.log(c[0])))
        w = mu[1:] - np.einsum("kij,kj->ki", self.F, mu[:-1])
        a = np.einsum("ki,kij,kj->k", w, self.Ci, w)
        FS = self.F @ np.swapaxes(S10, 1, 2)  # F_k S_{k,k+1}
        covw = S[1:] - FS - np.swapaxes(FS, 1, 2) + self.F @ S[:-1] @ np.swapaxes(self.F, 1, 2)
        tr = np.sum(self.Ci * np.swapaxes(covw, 1, 2), axis=(1, 2))
        res = np.where(self.obs, self.y - mu[:, 0], 0.0)
        quad = float(np.sum(res**2) / r + np.sum(a / lam))
        ll = -0.5 * (
            self.n_obs * np.log(2 * np.pi * r)
            - n * np.log(2 * np.pi)
            + float(np.sum(n * np.log(lam) + self.logdetC))
            + logdet
            + quad
        )
        return {"mu": mu, "S": S, "a": a, "tr": tr, "res2": res**2, "ll": ll}


def _lower_inverse(L: np.ndarray) -> np.ndarray:
    """Inverses of a stack of lower-triangular matrices ``(K, n, n)`` by substitution."""
    n = L.shape[1]
    Li = np.zeros_like(L)
    d = 1.0 / np.einsum("kii->ki", L)
    for i in range(n):
        Li[:, i, i] = d[:, i]
        for j in range(i):
            acc = np.zeros(L.shape[0])
            for k in range(j, i):
                acc += L[:, i, k] * Li[:, k, j]
            Li[:, i, j] = -acc * d[:, i]
    return Li


def _solve(chain: _Chain, lam: np.ndarray, r: float) -> tuple[dict, np.ndarray]:
    """:meth:`_Chain.solve`, raising the smallest ``lambda_k`` until ``J`` factors.

    A ``lambda_k`` many decades below the largest makes the precision numerically
    singular; ten-fold steps of the floor restore it (and change the estimate little:
    those intervals are practically rigid either way).
    """
    for _ in range(40):
        try:
            return chain.solve(lam, r), lam
        except np.linalg.LinAlgError:
            lam = np.maximum(lam, 10.0 * float(np.min(lam)))
    raise RuntimeError("the banded posterior precision does not factor")  # pragma: no cover


def _suffix_scan(W: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``S_k = W_k + M_k' S_{k+1} M_k`` backwards from ``S_{N-1} = W_{N-1}``, by halving.

    Each element is the map ``X -> W + M' X M``; composing ``k`` with ``k + 1`` gives
    ``(W_k + M_k' W_{k+1} M_k, M_{k+1} M_k)``. Composing the pairs ``(0, 1), (2, 3), ...``
    leaves the same recursion on the even samples (half as long); once it is solved, each
    odd sample follows from its even successor in one vectorised step. ``O(N)`` work in
    ``log2 N`` levels, each a few batched products.
    """
    N = W.shape[0]
    if N == 1:
        return 0.5 * (W + np.swapaxes(W, 1, 2))
    e = np.arange(0, N - 1, 2)  # even samples with a successor
    Mt = np.swapaxes(M[e], 1, 2)
    W2 = W[::2].copy()
    M2 = M[::2].copy()
    W2[: e.size] = W[e] + Mt @ W[e + 1] @ M[e]
    M2[: e.size] = M[e + 1] @ M[e]
    S = np.empty_like(W)
    S[::2] = _suffix_scan(W2, M2)
    o = np.arange(1, N, 2)
    has_next = o + 1 < N
    oo = o[has_next]
    S[oo] = W[oo] + np.swapaxes(M[oo], 1, 2) @ S[oo + 1] @ M[oo]
    if not has_next[-1]:
        S[o[-1]] = 0.5 * (W[o[-1]] + W[o[-1]].T)
    return S


def adaptive_smooth(
    t: np.ndarray,
    y: np.ndarray,
    *,
    order: int = 4,
    noise_var: float | None = None,
    max_iter: int = 30,
    tol: float = 1e-3,
    start: tuple[float, float] | None = None,
) -> AdaptiveFit:
    """Smooth one signal with per-interval process intensities fitted by type-II likelihood.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Strictly increasing sample times in s (any spacing).
    y : numpy.ndarray, shape (N,)
        Samples in m; NaN marks a missing sample (at least ``order + 2`` observed).
    order : int
        Number of states: 3 (white jerk), 4 (white snap, the default), ...
    noise_var : float, optional
        Known measurement variance in m^2; fitted if None.
    max_iter : int
        Most fixed-point iterations of the per-interval stage.
    tol : float
        Stop when the estimate of state ``order - 2`` changes by less than ``tol`` times
        its RMS (dimensionless).
    start : tuple of float, optional
        ``(q, r)``: a starting intensity (m^2/s^(2 order - 1)) and measurement variance
        (m^2) for the stationary stage, e.g. a stationary maximum-likelihood fit; a crude
        start from the fourth differences when None.

    Returns
    -------
    AdaptiveFit

    Raises
    ------
    ParameterError
        If the arrays do not match, ``t`` is not increasing, too few samples are observed
        or a setting is out of range.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape:
        raise ParameterError(f"t and y must be 1-D of the same length, got {t.shape}, {y.shape}")
    if not (MIN_ORDER <= order <= MAX_ORDER):
        raise ParameterError(f"order must be in [{MIN_ORDER}, {MAX_ORDER}], got {order!r}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ParameterError("t must be finite and strictly increasing")
    if np.any(np.isinf(y)):
        raise ParameterError("y must not contain infinite values (NaN marks a missing sample)")
    if int(np.sum(~np.isnan(y))) < order + 2:
        raise ParameterError(f"y needs at least {order + 2} observed (non-NaN) samples")
    if noise_var is not None and not (np.isfinite(noise_var) and noise_var > 0):
        raise ParameterError(f"noise_var must be finite and positive (m^2), got {noise_var!r}")
    chain = _Chain(t, y, order)
    n, K = order, t.size - 1
    obs_y = chain.y[chain.obs]
    spread = float(np.var(obs_y)) or 1.0
    r = float(noise_var) if noise_var is not None else _initial_noise(obs_y, spread)
    lam = np.full(K, r * 1e-3)
    if start is not None:
        q0, r0 = (float(v) for v in start)
        if not (np.isfinite(q0) and q0 > 0 and np.isfinite(r0) and r0 > 0):
            raise ParameterError(f"start must be two positive numbers (q, r), got {start!r}")
        lam = np.full(K, q0 * chain.h ** (2 * n - 1))
        r = float(noise_var) if noise_var is not None else r0
    sol = None
    iterations, converged = 0, False
    target = max(n - 2, 0)
    # Stage 1: one intensity for all intervals (the stationary model); stage 2: one each.
    for tied in (True, False):
        prev = None
        for _ in range(30 if tied else max_iter):
            sol, lam = _solve(chain, lam, r)
            iterations += 1
            a, tr = sol["a"], sol["tr"]
            g = np.clip(n - tr / lam, 1e-9, n)
            if tied:
                lam = _constrain(np.full(K, float(np.sum(a) / np.sum(g))), n, None)
                edge = float(lam[0])
            else:
                lam = _constrain((a + tr) / n, n, edge)
            if noise_var is None:
                var0 = sol["S"][chain.obs, 0, 0]
                dof = chain.n_obs - float(np.sum(var0)) / r
                r = max(float(np.sum(sol["res2"])) / max(dof, 1.0), 1e-30 * spread)
            cur = sol["mu"][:, target]
            if prev is not None:
                rms = float(np.sqrt(np.mean(cur**2))) or 1.0
                if float(np.sqrt(np.mean((cur - prev) ** 2))) < tol * rms:
                    converged = not tied
                    break
            prev = cur
    sol, lam = _solve(chain, lam, r)
    scale = chain.scale
    mean = sol["mu"].T * scale[:, None]
    mean[0] += chain.offset
    # The band: the posterior variance with every q_k raised to the largest within
    # `order` intervals (the fitted q_k locate a burst only to within a few samples).
    wide = _dilate(lam, n) if K > 2 * n else lam
    S = _solve(chain, wide, r)[0]["S"] if wide is not lam else sol["S"]
    var = np.einsum("kii->ik", S) * (scale**2)[:, None]
    return AdaptiveFit(
        mean=mean,
        variance=np.maximum(var, 0.0),
        intensity=lam / chain.h ** (2 * n - 1),
        noise_var=float(r),
        log_likelihood=float(sol["ll"]),
        iterations=iterations,
        converged=converged,
    )


def _constrain(lam: np.ndarray, n: int, edge: float | None) -> np.ndarray:
    """Floor the ``lambda_k``; the ``2 n`` intervals at each end keep ``edge``.

    With a flat prior on the first state, the first samples pin that state, and a burst
    there cannot be told from the noise with data on one side only (nor at the end);
    left free, the intensities of the end intervals run away and the derivatives at the
    ends with them. They keep the stationary intensity ``edge`` (None: no constraint).
    """
    lam = np.maximum(lam, np.finfo(float).tiny)
    if edge is not None and lam.size > 4 * n + 2:
        lam[: 2 * n] = edge
        lam[-2 * n :] = edge
    return np.maximum(lam, _FLOOR * float(np.max(lam)))


def _dilate(lam: np.ndarray, m: int) -> np.ndarray:
    """``max(lam[k - m : k + m + 1])`` for every ``k`` (clipped at the ends)."""
    from numpy.lib.stride_tricks import sliding_window_view

    padded = np.concatenate([np.full(m, lam[0]), lam, np.full(m, lam[-1])])
    return sliding_window_view(padded, 2 * m + 1).max(axis=1)


def _initial_noise(y: np.ndarray, spread: float) -> float:
    """A start for ``r``: the variance of the fourth differences over 70 (white noise)."""
    if y.size < 6:
        return spread
    d4 = np.diff(y, 4)
    return max(float(np.mean(d4**2)) / 70.0, 1e-12 * spread)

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
stationary model): given as a start (the steady-state white-snap fit, which maximises the
same likelihood up to the prior of the first samples), or fitted here by MacKay's fixed
point ``q <- sum a_k / sum g_k``, with ``a_k = E[w_k]' Q1_k^-1 E[w_k]`` and
``g_k = n - tr(Q1_k^-1 Cov w_k) / q`` (the number of the ``n`` noise directions of
interval ``k`` the data determine). Then each interval on its own by
expectation-maximisation, ``q_k <- (a_k + tr(Q1_k^-1 Cov w_k)) / n``, which never lowers
the likelihood (the fixed point per interval is unstable where ``g_k`` is tiny), with the
measurement variance by ``r <- sum (y_k - E x_0[k])^2 / (N_obs - sum Var x_0[k] / r)``.
EM converges linearly and slowly; it is extrapolated by SQUAREM with a safeguard that
keeps the likelihood rising (:func:`_squarem`). Intervals the data do not need fall
towards the floor; intervals with a burst keep a large intensity. The likelihood keeps
creeping up as the quiet intervals fall, long after the estimate has settled, so the
iteration is stopped on a budget of posterior solves (``max_iter``) or when two cycles
gain less than ``tol`` nats per sample each on average.

Where the noise variance is many decades above the process variance of one sample the
precision is so ill-conditioned that the solve by its banded factor alone is off by up
to several posterior sd; the mean is refined from the residual of the unformed
precision (:meth:`_Chain.precision_times`), a few extra banded solves with the same
factor.

Where the noise variance is some 1e10 times the process variance of one sample (smooth
motion sampled at 1 kHz) the banded precision does not factor at all. The same posterior
then comes from a time-varying Kalman filter and RTS smoother in a loop over the samples
(:class:`_KalmanChain`), with de Jong's backward recursion for the noise of each interval
(``route`` of :func:`adaptive_smooth`); it keeps its digits at any ratio, at about 0.1 ms
per sample and solve.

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
    "precision_loss",
    "MIN_ORDER",
    "MAX_ORDER",
    "PRECISION_TOLERANCE",
]

#: Smallest and largest number of states of the chain (white jerk: 3, white snap: 4).
MIN_ORDER, MAX_ORDER = 2, 6
#: Largest difference, in nats per observed sample, between the banded posterior's
#: log-likelihood and the Kalman filter's at the same stationary intensity, up to which
#: the banded posterior is computed at all. The two differ only by the prior of the
#: first samples (flat here, practically diffuse there) and by rounding, which grows with
#: the noise variance over the process variance of one sample and with the length of the
#: record. With the refined mean (:data:`REFINE_STEPS`), measured on transients of
#: 160-800 samples at 200 Hz to 1 kHz with 0.1-1 % noise (two seeds, ratios up to 1e9):
#: 2.7e-6 to 1.9e-4 per sample on 52 of 54; on the other two, where the ratio is
#: 4e10-5e10 (a load step at 1 kHz in 1 % noise), the refinement does not converge and
#: :func:`precision_loss` is infinite.
PRECISION_TOLERANCE = 1e-3
#: Most refinement steps of the posterior mean per solve, and the change of the mean, in
#: posterior sd of each state, below which refinement stops (:meth:`_Chain._refined_mean`).
REFINE_STEPS, REFINE_TOLERANCE = 6, 1e-3
#: Floor of every ``q_k`` relative to the largest (keeps ``J`` well conditioned).
_FLOOR = 1e-8
_STEP0 = 64.0
#: Prior variance of the first state of :class:`_KalmanChain`, per variance of the data.
_DIFFUSE = 1e6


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
        on the first state, practically flat on the Kalman filter's route; comparable
        between fits of the same samples, order and route only).
    iterations : int
        Fixed-point iterations run (stationary start included).
    converged : bool
        True if the stopping rule was met before ``max_iter``.
    accurate : bool
        False if the banded posterior lost its accuracy in floating point: the stationary
        stage's precision did not factor at the intensity asked, or the final mean could
        not be refined (the noise variance too many decades above the process variance
        of one sample) and the Kalman filter's route was not accurate either.
    route : str
        ``"banded"`` (the banded posterior) or ``"Kalman filter"`` (the time-varying
        filter and smoother that takes over where the banded precision is inaccurate;
        about 0.1 ms per sample and solve).
    """

    mean: np.ndarray
    variance: np.ndarray
    intensity: np.ndarray
    noise_var: float
    log_likelihood: float
    iterations: int
    converged: bool
    accurate: bool = True
    route: str = "banded"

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
        # A uniform grid has a handful of distinct intervals (rounding): each matrix is
        # made once per distinct interval (the same numbers as interval by interval).
        tau, which = np.unique(d / self.h, return_inverse=True)
        F, C = integrator_chain(n, tau)
        Ci = np.linalg.inv(C)
        self.F, self.C, self.Ci = F[which], C[which], Ci[which]
        # For J x (precision_times): F_k = diag(tau^-i) F(1) diag(tau^j) and
        # Ci_k = tau^-(2 n - 1) diag(tau^i) Ci(1) diag(tau^j), one matrix each.
        tk = (d / self.h)[:, None]
        self._pow = tk ** np.arange(n)
        self._ipow = 1.0 / self._pow
        self._cscale = tk[:, 0] ** -(2 * n - 1)
        F1, C1 = integrator_chain(n, np.ones(1))
        self._F1, self._Ci1 = F1[0], np.linalg.inv(C1[0])
        self.logdetC = float(np.sum(np.linalg.slogdet(C)[1][which]))
        self.obs = ~np.isnan(y)
        self.offset = float(np.mean(y[self.obs]))
        self.y = np.where(self.obs, y - self.offset, 0.0)
        self.n_obs = int(self.obs.sum())
        self.scale = self.h ** -np.arange(n, dtype=float)
        # Per unit precision 1/lambda_k, interval k adds F' Ci F to the diagonal block of
        # sample k, Ci to that of sample k + 1 and -Ci F below the diagonal: in the
        # lower band storage of scipy (row d of column k n + j holds J[k n + j + d, k n + j]).
        CF = -(Ci @ F)
        self._CF = CF[which]
        self._FtCF = (-(np.swapaxes(F, 1, 2) @ CF))[which]
        # the same three laid out (n, n, N - 1), for the traces of :meth:`solve`
        self._Ci_t, self._CF_t, self._FtCF_t = (
            np.ascontiguousarray(x.transpose(1, 2, 0)) for x in (self.Ci, self._CF, self._FtCF)
        )
        N = self.N
        head = np.zeros((2 * n, N, n))  # the terms of interval k in the columns of sample k
        tail = np.zeros((2 * n, N, n))  # those of interval k - 1 in the columns of sample k
        for j in range(n):
            for i in range(j, n):
                head[i - j, :-1, j] = self._FtCF[:, i, j]
                tail[i - j, 1:, j] = self.Ci[:, i, j]
            for i in range(n):
                head[n + i - j, :-1, j] = self._CF[:, i, j]
        self._head, self._tail = head, tail[:n]
        self._noise = self.obs.astype(float)

    def solve(self, lam: np.ndarray, r: float, full: bool = True) -> dict[str, np.ndarray | float]:
        """Means, marginal and neighbour covariances (balanced units) for ``lambda_k, r``.

        With ``full=False`` only the means, the marginal covariances and the
        log-likelihood.
        """
        n, N = self.n, self.N
        inv = (1.0 / lam)[None, :, None]
        ab = np.empty((2 * n, N, n))
        np.multiply(self._head[:, :-1], inv, out=ab[:, :-1])
        ab[:, -1] = 0.0
        ab[:n, 1:] += self._tail[:, 1:] * inv
        ab[0, :, 0] += self._noise / r
        ab = ab.reshape(2 * n, N * n)
        c = scipy.linalg.cholesky_banded(ab, lower=True, overwrite_ab=True, check_finite=False)
        rhs = np.zeros((N, n))
        rhs[:, 0] = self.y / r
        # The blocks of the factor, L_kk[i, j] in band row i - j and L_{k+1,k}[i, j] in
        # row n + i - j (zero outside the band), laid out (n, n, N): the products below are then
        # elementwise over the samples, which release the GIL (stacked 4 x 4 matmuls
        # call BLAS once per block and hold it; in two threads they ran 2-5 times
        # slower than in one).
        cb = c.reshape(2 * n, N, n)
        L = np.zeros((n, n, N))
        B = np.zeros((n, n, N - 1))
        for i in range(n):
            for j in range(n):
                if i >= j:
                    L[i, j] = cb[i - j, :, j]
                if n + i - j < 2 * n:
                    B[i, j] = cb[n + i - j, :-1, j]
        Li = _lower_inverse(L)
        W = _products(Li, Li, transpose=True)
        M = np.zeros((n, n, N))
        M[..., :-1] = _products(B, Li[..., :-1])
        St = _suffix_scan(W, M)
        S = St.transpose(2, 0, 1)  # (N, n, n), a view
        sd = np.sqrt(np.maximum(np.einsum("iik->ki", St), 0.0))
        mu, refined = self._refined_mean(c, rhs, lam, r, sd)
        logdet = 2.0 * float(np.sum(np.log(c[0])))
        w = mu[1:] - np.einsum("kij,kj->ki", self.F, mu[:-1])
        a = np.einsum("ki,kij,kj->k", w, self.Ci, w)
        res = np.where(self.obs, self.y - mu[:, 0], 0.0)
        quad = float(np.sum(res**2) / r + np.sum(a / lam))
        ll = -0.5 * (
            self.n_obs * np.log(2 * np.pi * r)
            - n * np.log(2 * np.pi)
            + n * float(np.sum(np.log(lam)))
            + self.logdetC
            + logdet
            + quad
        )
        out = {"mu": mu, "S": S, "res2": res**2, "ll": ll, "refined": refined}
        if full:
            # tr(Ci_k Cov w_k) with w_k = x_{k+1} - F_k x_k: the traces of the blocks of
            # the interval's precision against the joint covariance of the two samples,
            # S_{k+1,k} = -S_{k+1,k+1} M_k.
            S10 = _products(St[..., 1:], M[..., :-1])
            tr = (
                np.einsum("ijk,ijk->k", self._Ci_t, St[..., 1:])
                - 2.0 * np.einsum("ijk,ijk->k", self._CF_t, S10)
                + np.einsum("ijk,ijk->k", self._FtCF_t, St[..., :-1])
            )
            out.update(a=a, tr=tr)
        return out

    def precision_times(self, x: np.ndarray, lam: np.ndarray, r: float) -> np.ndarray:
        """``J x`` for states ``x`` (N, n), from the intervals' differences
        ``x_{k+1} - F_k x_k`` rather than from the formed band of ``J`` (the interval
        matrices as scalings of those of the unit interval)."""
        _, g = self._interval_noise(x, lam)
        back = self._pow * ((self._ipow * g) @ self._F1)
        out = np.zeros_like(x)
        out[1:] += g
        out[:-1] -= back
        out[:, 0] += self._noise * x[:, 0] / r
        return out

    def _interval_noise(self, x: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``w_k = x_{k+1} - F_k x_k`` and ``Ci_k w_k / lambda_k`` (each (N - 1, n))."""
        p, ip = self._pow, self._ipow
        w = x[1:] - ip * ((p * x[:-1]) @ self._F1.T)
        g = p * ((p * w) @ self._Ci1) * (self._cscale / lam)[:, None]  # Ci(1) is symmetric
        return w, g

    def _refined_mean(
        self, c: np.ndarray, rhs: np.ndarray, lam: np.ndarray, r: float, sd: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """The posterior mean ``J^-1 rhs`` by the banded factor ``c`` of ``J``, refined.

        Where the noise variance is many decades above the process variance of one
        sample, ``J`` is so ill-conditioned that the solve by its factor is off by up to
        several posterior sd (the factor has lost the slow polynomial motions that only
        the measurements pin down). The residual ``rhs - J mu``, formed from the
        intervals' differences (:meth:`precision_times`) and solved by the same factor,
        corrects it: :data:`REFINE_STEPS` at most, until a correction moves no state by
        more than :data:`REFINE_TOLERANCE` of its posterior sd ``sd`` (N, n) and no
        interval's noise ``w_k`` by more than that share of its prior sd (``w' Ci w /
        lambda``; the fit of the intensities reads the means through ``w_k``, a small
        difference of strongly correlated states). Returns the mean and whether the
        refinement converged (if not, the factor is too inaccurate for it).
        """
        N, n = rhs.shape
        mu = scipy.linalg.cho_solve_banded((c, True), rhs.ravel(), check_finite=False)
        mu = mu.reshape(N, n)
        tol = REFINE_TOLERANCE * sd
        for _ in range(REFINE_STEPS):
            res = rhs - self.precision_times(mu, lam, r)
            step = scipy.linalg.cho_solve_banded(
                (c, True), res.ravel(), overwrite_b=True, check_finite=False
            ).reshape(N, n)
            mu += step
            dw, g = self._interval_noise(step, lam)
            if np.all(np.abs(step) <= tol) and np.all(
                np.einsum("ki,ki->k", dw, g) <= REFINE_TOLERANCE**2
            ):
                return mu, True
        return mu, False


class _KalmanChain:
    """The same posterior as :class:`_Chain`, by a time-varying Kalman filter and RTS
    smoother in a plain loop over the samples (the covariance form keeps its digits at
    any ratio of the noise to the process variance, where the banded precision does not
    factor); about 0.1 ms per sample and solve, so it runs only where the banded one is
    inaccurate. The prior of the first state is practically flat (variance
    :data:`_DIFFUSE` times the data's spread in every balanced state); its likelihood
    then differs from the banded one by a constant of that prior.
    """

    def __init__(self, chain: _Chain) -> None:
        self.n, self.N, self.h = chain.n, chain.N, chain.h
        self.obs, self.y, self.n_obs = chain.obs, chain.y, chain.n_obs
        self.offset, self.scale = chain.offset, chain.scale
        self.F, self.C, self.Ci = chain.F, chain.C, chain.Ci
        spread = float(np.var(self.y[self.obs])) or 1.0
        self._P0 = _DIFFUSE * spread * np.eye(self.n)
        self._x0 = np.zeros(self.n)
        self._x0[0] = float(self.y[self.obs][0])

    def solve(self, lam: np.ndarray, r: float, full: bool = True) -> dict[str, np.ndarray | float]:
        """Means and marginal covariances (balanced units), and the intervals' ``a_k`` and
        ``tr(Ci_k Cov w_k)`` for ``lambda_k, r``.

        The filter in prediction form and de Jong's backward recursion (``r_k``, ``N_k``:
        the information on ``x_{k+1}`` from the samples after ``k``); the disturbance
        of interval ``k`` then has mean ``Q_k r_k`` and covariance ``Q_k - Q_k N_k Q_k``,
        so that ``tr(Ci_k Cov w_k) = n lambda_k - lambda_k^2 tr(C_k N_k)`` keeps its digits
        where ``Cov w_k`` is a small difference of large state covariances.
        """
        n, N = self.n, self.N
        F, C, y, obs = self.F, self.C, self.y, self.obs
        ap, Pp = np.empty((N, n)), np.empty((N, n, n))  # predicted
        af, Pf = np.empty((N, n)), np.empty((N, n, n))  # filtered
        v, Sinv = np.zeros(N), np.zeros(N)
        Kg = np.zeros((N, n))  # F_k P_k H' S^-1 (prediction form)
        x, P = self._x0.copy(), self._P0.copy()
        eye = np.eye(n)
        ll = 0.0
        for k in range(N):
            ap[k], Pp[k] = x, P
            if obs[k]:
                S = P[0, 0] + r
                v[k], Sinv[k] = y[k] - x[0], 1.0 / S
                gain = P[:, 0] / S
                x = x + gain * v[k]
                A = eye.copy()
                A[:, 0] -= gain
                P = A @ P @ A.T + r * np.outer(gain, gain)  # Joseph form
                ll -= 0.5 * (np.log(2 * np.pi * S) + v[k] ** 2 / S)
                if k < N - 1:
                    Kg[k] = F[k] @ gain
            af[k], Pf[k] = x, P
            if k < N - 1:
                x = F[k] @ x
                P = F[k] @ P @ F[k].T + lam[k] * C[k]
                P = 0.5 * (P + P.T)
        mu, Sm = af.copy(), Pf.copy()
        rv, Nm = np.zeros(n), np.zeros((n, n))  # r_k, N_k: what the samples after k say
        a, tr = np.zeros(N - 1), np.zeros(N - 1)
        for k in range(N - 1, -1, -1):
            if k < N - 1:
                # RTS for the states; the disturbance of interval k from r_k, N_k
                G = np.linalg.solve(Pp[k + 1], F[k] @ Pf[k]).T  # Pf F' Pp^-1
                mu[k] = af[k] + G @ (mu[k + 1] - ap[k + 1])
                Vk = Pf[k] + G @ (Sm[k + 1] - Pp[k + 1]) @ G.T
                Sm[k] = 0.5 * (Vk + Vk.T)
                m = lam[k] * (C[k] @ rv)
                a[k] = float(m @ self.Ci[k] @ m)
                tr[k] = n * lam[k] - lam[k] ** 2 * float(np.einsum("ij,ji->", C[k], Nm))
                L = F[k].copy()
                L[:, 0] -= Kg[k]
                rv = L.T @ rv
                Nm = L.T @ Nm @ L
            if obs[k]:
                rv[0] += Sinv[k] * v[k]
                Nm[0, 0] += Sinv[k]
        res = np.where(obs, y - mu[:, 0], 0.0)
        out = {"mu": mu, "S": Sm, "res2": res**2, "ll": float(ll), "refined": True}
        if full:
            out.update(a=a, tr=tr)
        return out


def _lower_inverse(L: np.ndarray) -> np.ndarray:
    """Inverses of a stack of lower-triangular matrices laid out ``(n, n, K)``, by
    substitution."""
    n = L.shape[0]
    Li = np.zeros_like(L)
    d = 1.0 / np.einsum("iik->ik", L)
    for i in range(n):
        Li[i, i] = d[i]
        for j in range(i):
            acc = L[i, j] * Li[j, j]
            for k in range(j + 1, i):
                acc += L[i, k] * Li[k, j]
            Li[i, j] = -acc * d[i]
    return Li


def _products(A: np.ndarray, B: np.ndarray, transpose: bool = False) -> np.ndarray:
    """``A_k B_k`` (``A_k' B_k`` with ``transpose``) for stacks laid out ``(n, n, K)``.

    One elementwise multiply-add over the ``K`` samples per term: for blocks this small
    it is as fast as a stacked matmul in one thread, and unlike it it runs in parallel.
    """
    n = A.shape[0]
    C = np.empty((n, n, A.shape[2]))
    tmp = np.empty(A.shape[2])
    for i in range(n):
        for m in range(n):
            acc = C[i, m]
            np.multiply(A[0, i] if transpose else A[i, 0], B[0, m], out=acc)
            for j in range(1, n):
                np.multiply(A[j, i] if transpose else A[i, j], B[j, m], out=tmp)
                acc += tmp
    return C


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


#: Below this many samples the scan of :func:`_suffix_scan` takes stacked matmuls (the
#: elementwise products' Python overhead, a few microseconds per term, then dominates).
_SCAN_STACKED = 4096


def _suffix_scan(W: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``S_k = W_k + M_k' S_{k+1} M_k`` backwards from ``S_{N-1} = W_{N-1}``, by halving.

    Each element is the map ``X -> W + M' X M``; composing ``k`` with ``k + 1`` gives
    ``(W_k + M_k' W_{k+1} M_k, M_{k+1} M_k)``. Composing the pairs ``(0, 1), (2, 3), ...``
    leaves the same recursion on the even samples (half as long); once it is solved, each
    odd sample follows from its even successor in one vectorised step. ``O(N)`` work in
    ``log2 N`` levels (an odd length gets a zero map appended, which leaves the recursion
    as it is: ``M_{N-1} = 0``). ``W``, ``M`` and the result are laid out ``(n, n, N)``;
    levels shorter than :data:`_SCAN_STACKED` go to :func:`_stacked_scan`.
    """
    n, N = W.shape[0], W.shape[2]
    if N <= _SCAN_STACKED:
        S = _stacked_scan(
            np.ascontiguousarray(W.transpose(2, 0, 1)), np.ascontiguousarray(M.transpose(2, 0, 1))
        )
        return np.ascontiguousarray(S.transpose(1, 2, 0))
    if N % 2:
        W = np.concatenate([W, np.zeros((n, n, 1))], axis=2)
        M = np.concatenate([M, np.zeros((n, n, 1))], axis=2)
    We, Wo, Me, Mo = W[..., 0::2], W[..., 1::2], M[..., 0::2], M[..., 1::2]
    Wh = _products(Me, _products(Wo, Me), transpose=True)
    Wh += We
    Se = _suffix_scan(Wh, _products(Mo, Me))
    S = np.empty_like(W)
    S[..., 0::2] = Se
    nxt = np.zeros_like(Se)
    nxt[..., :-1] = Se[..., 1:]
    odd = _products(Mo, _products(nxt, Mo), transpose=True)
    odd += Wo
    S[..., 1::2] = odd
    S = S[..., :N]
    S[..., -1] = 0.5 * (S[..., -1] + S[..., -1].T)
    return S


def _stacked_scan(W: np.ndarray, M: np.ndarray) -> np.ndarray:
    """:func:`_suffix_scan` for stacks laid out ``(N, n, n)``, by stacked matmuls."""
    N, n = W.shape[0], W.shape[1]
    if N == 1:
        return 0.5 * (W + np.swapaxes(W, 1, 2))
    if N % 2:
        W = np.concatenate([W, np.zeros((1, n, n))])
        M = np.concatenate([M, np.zeros((1, n, n))])
    W2, M2 = W.reshape(-1, 2, n, n), M.reshape(-1, 2, n, n)
    We, Wo, Me, Mo = W2[:, 0], W2[:, 1], M2[:, 0], M2[:, 1]
    tmp = np.matmul(Wo, Me)
    Wh = np.matmul(np.swapaxes(Me, 1, 2), tmp)
    Wh += We
    Mh = np.matmul(Mo, Me)
    Se = _stacked_scan(Wh, Mh)
    S = np.empty_like(W2)
    S[:, 0] = Se
    # S_o = W_o + M_o' S_{o+1} M_o with S_{o+1} the next even one (zero after the end).
    nxt = np.zeros_like(Se)
    nxt[:-1] = Se[1:]
    np.matmul(nxt, Mo, out=tmp)
    np.matmul(np.swapaxes(Mo, 1, 2), tmp, out=S[:, 1])
    S[:, 1] += Wo
    S = S.reshape(-1, n, n)[:N]
    S[-1] = 0.5 * (S[-1] + S[-1].T)
    return S


def adaptive_smooth(
    t: np.ndarray,
    y: np.ndarray,
    *,
    order: int = 4,
    noise_var: float | None = None,
    max_iter: int = 11,
    tol: float = 1e-4,
    start: tuple[float, float] | None = None,
    route: str = "auto",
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
        Most posterior solves of the per-interval stage (each accelerated EM cycle takes
        two; at least 1).
    tol : float
        Stop when two accelerated EM cycles raise the log-likelihood by less than ``tol``
        nats per observed sample each on average.
    start : tuple of float, optional
        ``(q, r)``: the stationary maximum-likelihood intensity (m^2/s^(2 order - 1)) and
        measurement variance (m^2), e.g. of the steady-state white-snap fit
        (:func:`myochain.kinematics.likelihood.fit_noise`); the per-interval stage starts
        from it. When None the stationary stage is fitted here (a crude start from the
        fourth differences, then up to 30 fixed-point iterations on the banded posterior).
    route : {"auto", "banded", "kalman"}
        ``"banded"``: the banded posterior; ``"kalman"``: the time-varying Kalman filter
        and smoother (:class:`_KalmanChain`, about 0.1 ms per sample and solve, accurate at
        any ratio of the noise to the process variance); ``"auto"``: banded, and the
        Kalman filter's route where the banded one turns out inaccurate
        (:attr:`AdaptiveFit.accurate`).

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
    if not (isinstance(max_iter, int | np.integer) and max_iter >= 1):
        raise ParameterError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    if not (np.isfinite(tol) and tol >= 0):
        raise ParameterError(f"tol must be finite and >= 0 (nats per sample), got {tol!r}")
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
    if route not in ("auto", "banded", "kalman"):
        raise ParameterError(f"route must be 'auto', 'banded' or 'kalman', got {route!r}")
    if start is not None:
        q0, r0 = (float(v) for v in start)
        if not (np.isfinite(q0) and q0 > 0 and np.isfinite(r0) and r0 > 0):
            raise ParameterError(f"start must be two positive numbers (q, r), got {start!r}")

    def fit(chain: _Chain | _KalmanChain) -> tuple:
        n, K = order, t.size - 1
        obs_y = chain.y[chain.obs]
        spread = float(np.var(obs_y)) or 1.0
        r = float(noise_var) if noise_var is not None else _initial_noise(obs_y, spread)
        lam = np.full(K, r * 1e-3)
        if start is not None:
            lam = np.full(K, q0 * chain.h ** (2 * n - 1))
            r = float(noise_var) if noise_var is not None else r0
        iterations = 0
        accurate = True
        if start is None:
            # Stage 1: one intensity for all intervals (the stationary model).
            prev = None
            for _ in range(30):
                sol, raised = _solve(chain, lam, r)
                # one intensity raised until the precision factors: no longer the fit's
                accurate &= raised is lam
                lam = raised
                iterations += 1
                g = np.clip(n - sol["tr"] / lam, 1e-9, n)
                lam = _constrain(np.full(K, float(np.sum(sol["a"]) / np.sum(g))), n, None)
                if noise_var is None:
                    r = _noise_update(chain, sol, r, spread)
                cur = sol["mu"][:, max(n - 2, 0)]
                if prev is not None and _rms(cur - prev) < 1e-3 * (_rms(cur) or 1.0):
                    break
                prev = cur
        edge = float(lam[0])
        # Stage 2: one intensity per interval by EM, accelerated.
        sol, lam, r, evaluations, converged = _squarem(
            chain, lam, r, edge, fit_r=noise_var is None, spread=spread, max_iter=max_iter, tol=tol
        )
        iterations += evaluations
        scale = chain.scale
        mean = sol["mu"].T * scale[:, None]
        mean[0] += chain.offset
        # The band: the posterior variance with every q_k raised to the largest within
        # `order` intervals (the fitted q_k locate a burst only to within a few samples).
        wide = _dilate(lam, n) if K > 2 * n else lam
        S = chain.solve(wide, r, full=False)["S"] if wide is not lam else sol["S"]
        var = np.einsum("kii->ik", S) * (scale**2)[:, None]
        accurate = bool(accurate and sol["refined"])
        return mean, var, lam, r, sol, iterations, converged, accurate

    banded = _Chain(t, y, order)
    chain: _Chain | _KalmanChain = banded
    iterations, accurate, used = 0, False, "banded"
    if route != "kalman":
        mean, var, lam, r, sol, iterations, converged, accurate = fit(chain)
    if not accurate and route != "banded":  # the Kalman filter's route
        chain = _KalmanChain(banded)
        mean, var, lam, r, sol, more, converged, accurate = fit(chain)
        iterations += more
        used = "Kalman filter"
    return AdaptiveFit(
        mean=mean,
        variance=np.maximum(var, 0.0),
        intensity=lam / chain.h ** (2 * order - 1),
        noise_var=float(r),
        log_likelihood=float(sol["ll"]),
        iterations=iterations,
        converged=converged,
        accurate=accurate,
        route=used,
    )


def precision_loss(
    t: np.ndarray, y: np.ndarray, q: float, r: float, loglik: float, order: int = 4
) -> float:
    """How far the banded posterior's log-likelihood is from a Kalman filter's (nats).

    At one intensity for all intervals the banded posterior and the Kalman filter compute
    the same likelihood up to the prior of the first samples; a larger difference than
    :data:`PRECISION_TOLERANCE` per observed sample means the banded precision matrix
    has lost its accuracy in floating point (the noise variance many decades above the
    process variance of one sample), and :func:`adaptive_smooth` would be meaningless on
    this signal.

    Parameters
    ----------
    t, y : numpy.ndarray, shape (N,)
        Sample times in s and samples in m (NaN = missing).
    q, r : float
        Stationary intensity (m^2/s^(2 order - 1)) and measurement variance (m^2).
    loglik : float
        The Kalman filter's log-likelihood of ``y`` at ``q, r`` (e.g.
        :attr:`myochain.kinematics.likelihood.NoiseFit.log_likelihood`).
    order : int
        Number of states of the chain.

    Returns
    -------
    float
        ``|log-likelihood (banded) - loglik|`` per observed sample; infinite if the
        precision does not factor or the refinement of its mean does not converge.
    """
    chain = _Chain(np.asarray(t, dtype=float), np.asarray(y, dtype=float), order)
    lam = np.full(chain.N - 1, float(q) * chain.h ** (2 * order - 1))
    try:
        sol = chain.solve(lam, float(r), full=False)
    except np.linalg.LinAlgError:
        return float("inf")
    if not sol["refined"]:
        return float("inf")
    return abs(float(sol["ll"]) - float(loglik)) / max(chain.n_obs, 1)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def _noise_update(chain: _Chain, sol: dict, r: float, spread: float) -> float:
    """MacKay's update of the measurement variance, ``sum res^2 / (N_obs - sum Var x_0 / r)``."""
    dof = chain.n_obs - float(np.sum(sol["S"][chain.obs, 0, 0])) / r
    return max(float(np.sum(sol["res2"])) / max(dof, 1.0), 1e-30 * spread)


def _squarem(
    chain: _Chain,
    lam: np.ndarray,
    r: float,
    edge: float,
    *,
    fit_r: bool,
    spread: float,
    max_iter: int,
    tol: float,
) -> tuple[dict, np.ndarray, float, int, bool]:
    """EM for the interval intensities (and ``r``), extrapolated by SQUAREM.

    One EM step maps ``(lambda, r)`` to ``lambda_k <- (a_k + tr(Ci_k Cov w_k)) / n`` and
    :func:`_noise_update`. EM converges linearly, slowly where intervals fall towards
    the floor; SQUAREM (Varadhan & Roland 2008, scheme S3, on the logarithms) takes two
    steps ``theta_1 = G(theta_0)``, ``theta_2 = G(theta_1)``, jumps to
    ``theta_0 + 2 alpha d_1 + alpha^2 (d_2 - d_1)`` with ``alpha = |d_1| / |d_2 - d_1|``
    (``d_i`` the steps; ``alpha = 1`` is ``theta_2``); the solve there gives its
    likelihood and the first EM step of the next cycle, so a cycle costs two solves. A
    jump that lowers the likelihood below that at ``theta_1`` is dropped (the next cycle
    starts from ``theta_1``, whose step is known) and the largest allowed ``alpha``
    shrinks four-fold; an accepted one at the largest grows it four-fold. The likelihood
    never falls (in exact arithmetic). The iteration stops when two cycles gain less than
    ``tol`` nats per observed sample each on average; at most ``max_iter`` posterior
    solves. Two, not one: the start is the stationary maximum, where the first cycle
    gains little however far the intensities will move, and where the noise is many
    decades above the process variance of one sample the log-likelihood carries
    rounding errors of a few hundredths of a nat that one cycle's gain can drown in.

    Returns the solve at the final point, the point, the number of solves and whether
    the stopping rule was met.
    """
    n, K = chain.n, chain.N - 1

    def em(lam: np.ndarray, r: float) -> tuple[dict, np.ndarray, np.ndarray, float]:
        sol, lam = _solve(chain, lam, r)
        new = _constrain((sol["a"] + sol["tr"]) / n, n, edge)
        return sol, lam, new, (_noise_update(chain, sol, r, spread) if fit_r else r)

    def pack(lam: np.ndarray, r: float) -> np.ndarray:
        return np.log(np.append(lam, r) if fit_r else lam)

    def unpack(theta: np.ndarray) -> tuple[np.ndarray, float]:
        theta = np.minimum(theta, 700.0)
        return _constrain(np.exp(theta[:K]), n, edge), float(np.exp(theta[K])) if fit_r else r

    sol0, lam0, lam1, r1 = em(lam, r)
    step_max, solves, converged = _STEP0, 1, False
    history = [float(sol0["ll"])]  # the log-likelihood after each cycle
    while solves + 2 <= max_iter:
        sol1, lam1, lam2, r2 = em(lam1, r1)
        th0, th1, th2 = pack(lam0, r), pack(lam1, r1), pack(lam2, r2)
        d1, dd = th1 - th0, th2 - 2 * th1 + th0
        norm = float(np.sqrt(np.sum(dd**2)))
        alpha = min(max(float(np.sqrt(np.sum(d1**2))) / norm, 1.0), step_max) if norm else 1.0
        lam_c, r_c = unpack(th0 + 2 * alpha * d1 + alpha**2 * dd)
        sol_c, lam_c, lam_c1, r_c1 = em(lam_c, r_c)
        solves += 2
        if float(sol_c["ll"]) >= float(sol1["ll"]):
            sol0, lam0, r, lam1, r1 = sol_c, lam_c, r_c, lam_c1, r_c1
            if alpha == step_max:
                step_max *= 4.0
        else:  # the jump lowered the likelihood: keep the plain EM step
            sol0, lam0, r, lam1, r1 = sol1, lam1, r1, lam2, r2
            step_max = max(1.0, step_max / 4.0)
        history.append(float(sol0["ll"]))
        if len(history) >= 3 and history[-1] - history[-3] < 2 * tol * chain.n_obs:
            converged = True
            break
    return sol0, lam0, r, solves, converged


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

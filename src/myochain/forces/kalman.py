"""Kalman filter and RTS smoother for the force-augmented muscle: steady-state and exact.

Two routes with the same model ``z[k+1] = F z[k] + G u[k]`` (+ process noise ``Q``),
``y[k] = H z[k]`` (+ measurement noise ``R``):

* :func:`steady_state_smoother`: the steady-state filter and smoother are linear
  time-invariant filters, run on :class:`myochain.recursion.BlockPropagator` (O(N),
  vectorised, stable; the documentation's numerical notes). The filter starts from the steady-state
  predicted covariance, so it equals the exact filter started there.
* :func:`exact_smoother`: the time-varying filter and RTS smoother in a plain loop, which
  also handles missing measurements (NaN) by dropping their rows of ``H``. Slow (tens of
  microseconds per sample); the reference for the fast route and the path for gaps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..discretization import Discretization
from ..errors import IdentificationError
from ..recursion import BlockPropagator

__all__ = [
    "SteadyState",
    "SmootherOutput",
    "steady_state",
    "steady_state_smoother",
    "exact_smoother",
]


@dataclass(frozen=True)
class SteadyState:
    """Steady-state covariances and gains of the filter and smoother.

    Attributes
    ----------
    P : numpy.ndarray
        Predicted (a priori) state covariance.
    K : numpy.ndarray
        Filter gain ``P H^T S^-1``.
    S : numpy.ndarray
        Innovation covariance ``H P H^T + R``.
    Pf : numpy.ndarray
        Filtered (a posteriori) covariance.
    J : numpy.ndarray
        Smoother gain ``Pf F^T P^-1`` (pseudo-inverse: ``P`` is singular along the flushed
        fast modes of the muscle).
    Ps : numpy.ndarray
        Smoothed covariance in the interior of the record.
    """

    P: np.ndarray
    K: np.ndarray
    S: np.ndarray
    Pf: np.ndarray
    J: np.ndarray
    Ps: np.ndarray


@dataclass(frozen=True)
class SmootherOutput:
    """States of one filter/smoother run (rows: states, columns: samples).

    ``predicted``, ``filtered`` and ``smoothed`` are None where the run did not keep them.
    """

    predicted: np.ndarray | None
    filtered: np.ndarray | None
    smoothed: np.ndarray | None
    innovations: np.ndarray
    loglik: float
    quad: float
    logdet: float
    n_obs: int

    def profile_loglik(self) -> tuple[float, float]:
        """Log-likelihood maximised over a common scale ``r`` of Q and R, and that ``r``.

        Valid for a run made with ``R = I`` and ``Q = Q~``: then ``S = r S~`` and
        ``r_hat = quad / n_obs``.
        """
        r = self.quad / self.n_obs
        ll = -0.5 * (self.logdet + self.n_obs * (np.log(r) + 1.0 + np.log(2 * np.pi)))
        return float(ll), float(r)


def _dare_doubling(
    F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray, max_iter: int = 80
) -> np.ndarray | None:
    """Predicted covariance of the filter Riccati equation by structured doubling.

    ``P = F P F^T - F P H^T (H P H^T + R)^-1 H P F^T + Q`` (Chu, Fan & Lin 2005):
    quadratic convergence, a few dozen small products; ``None`` if it does not converge.
    """
    n = F.shape[0]
    I = np.eye(n)
    A = F.T.copy()
    G = H.T @ np.linalg.solve(R, H)
    X = Q.copy()
    for _ in range(max_iter):
        W = I + G @ X
        try:
            WA = np.linalg.solve(W, A)
            WG = np.linalg.solve(W, G)
        except np.linalg.LinAlgError:
            return None
        X_new = X + A.T @ X @ WA
        G = G + A @ WG @ A.T
        A = A @ WA
        X_new = 0.5 * (X_new + X_new.T)
        if not np.all(np.isfinite(X_new)):
            return None
        done = np.abs(X_new - X).max() <= 1e-13 * np.abs(X_new).max()
        X = X_new
        if done:
            return X
    return None


def _stein_doubling(A: np.ndarray, Q: np.ndarray, max_iter: int = 100) -> np.ndarray:
    """Solve ``X = A X A^T + Q`` (A stable) by doubling: ``X = sum_k A^k Q A^kT``."""
    X = Q.copy()
    Ak = A.copy()
    for _ in range(max_iter):
        dX = Ak @ X @ Ak.T
        X = X + dX
        Ak = Ak @ Ak
        if np.abs(dX).max() <= 1e-15 * np.abs(X).max():
            break
    return 0.5 * (X + X.T)


def steady_state(
    F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray, *, smoother: bool = True
) -> SteadyState:
    """Solve the discrete Riccati equation for the steady-state filter and smoother.

    Parameters
    ----------
    F, H : numpy.ndarray
        Transition (n x n) and measurement (p x n) matrices.
    Q, R : numpy.ndarray
        Process (n x n) and measurement (p x p) noise covariances.
    smoother : bool
        Also compute the smoother gain and covariance (else they are NaN; cheaper).

    Returns
    -------
    SteadyState
    """
    P = _dare_doubling(F, H, Q, R)
    if P is None:
        try:
            P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise IdentificationError(
                f"the steady-state Kalman filter does not exist for these intensities: {exc}"
            ) from None
    P = 0.5 * (P + P.T)
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    Pf = P - K @ S @ K.T
    Pf = 0.5 * (Pf + Pf.T)
    if not smoother:
        nan = np.full_like(P, np.nan)
        return SteadyState(P, K, S, Pf, nan, nan)
    J = Pf @ F.T @ np.linalg.pinv(P, rcond=1e-13, hermitian=True)
    Ps = _stein_doubling(J, Pf - J @ P @ J.T)
    Ps = 0.5 * (Ps + Ps.T)
    return SteadyState(P, K, S, Pf, J, Ps)


def _loglik(e: np.ndarray, S: np.ndarray) -> tuple[float, float, float, int]:
    """Gaussian log-likelihood of innovations ``e`` (p x N) with constant covariance S.

    Returns (loglik, quadratic form, sum of log-determinants, number of observations).
    """
    p, N = e.shape
    sign, logdet1 = np.linalg.slogdet(S)
    if sign <= 0:
        raise IdentificationError("innovation covariance is not positive definite")
    quad = float(np.einsum("ik,ik->", e, np.linalg.inv(S) @ e))
    logdet = float(N * logdet1)
    return -0.5 * (logdet + quad + N * p * np.log(2 * np.pi)), quad, logdet, N * p


def steady_state_smoother(
    F: np.ndarray,
    G: np.ndarray,
    H: np.ndarray,
    ss: SteadyState,
    z0: np.ndarray,
    U: np.ndarray,
    Y: np.ndarray,
    *,
    smooth: bool = True,
    keep: bool = False,
) -> SmootherOutput:
    """Run the steady-state filter (and smoother) in O(N) on the block propagator.

    The predicted state obeys ``zp[k+1] = F (I - K H) zp[k] + G u[k] + F K y[k]``, an LTI
    system driven by ``[u; y]``; the smoother runs backwards,
    ``zs[k] = J zs[k+1] + (zf[k] - J zp[k+1])``, another LTI recursion.

    Parameters
    ----------
    F, G, H : numpy.ndarray
        Discrete model (n x n, n x m, p x n).
    ss : SteadyState
        Gains from :func:`steady_state`.
    z0 : numpy.ndarray, shape (n,)
        Prior mean of the first state (its covariance is taken as ``ss.P``).
    U : numpy.ndarray, shape (m, N)
        Known inputs.
    Y : numpy.ndarray, shape (p, N)
        Measurements (no NaN).
    smooth : bool
        Also run the smoother (otherwise ``smoothed`` is None).
    keep : bool
        Also return the predicted and filtered states (otherwise None).

    Returns
    -------
    SmootherOutput
    """
    n = F.shape[0]
    m, N = U.shape
    p = H.shape[0]
    K, J = ss.K, ss.J
    IKH = np.eye(n) - K @ H
    Phi = F @ IKH
    disc = Discretization(1.0, "zoh", Phi, np.hstack([G, F @ K]), np.zeros((n, m + p)))
    z0 = np.asarray(z0, dtype=float)
    UYT = np.empty((N, m + p))  # time-major inputs: contiguous chunks for the propagator
    UYT[:, :m] = U.T
    UYT[:, m:] = Y.T
    UY = UYT.T
    # Outputs of the forward run (arrays stay time-major, (N, .)): the innovations
    # e = y - H zp, the predicted state zp (when kept or smoothing: the smoother starts from
    # the last one), and the smoother's input c[k] = zf[k] - J zp[k+1], itself a linear
    # output of zp[k], u[k] and y[k] (zf = (I - K H) zp + K y).
    blocks_C = [-H]
    blocks_D = [np.hstack([np.zeros((p, m)), np.eye(p)])]
    if keep or smooth:
        blocks_C.append(np.eye(n))
        blocks_D.append(np.zeros((n, m + p)))
    if smooth:
        blocks_C.append(IKH - J @ Phi)
        blocks_D.append(np.hstack([-J @ G, K - J @ F @ K]))
    OT = BlockPropagator(disc).run(z0, UY, C=np.vstack(blocks_C), D=np.vstack(blocks_D)).T
    eT = OT[:, :p]
    stats = _loglik(eT.T, ss.S)
    predicted = filtered = smoothed = None
    if keep:
        zpT = OT[:, p : p + n]
        predicted = zpT.T
        filtered = (zpT + eT @ K.T).T
    if smooth:
        zp_last = OT[-1, p : p + n]
        zf_last = zp_last + K @ (Y[:, -1] - H @ zp_last)
        cT = OT[:, p + n :]
        back = Discretization(1.0, "zoh", J, np.eye(n), np.zeros((n, n)))
        UrT = np.empty((N, n))
        UrT[: N - 1] = cT[N - 2 :: -1]
        UrT[N - 1] = 0.0
        smoothed = BlockPropagator(back).run(zf_last, UrT.T).T[::-1].T
    return SmootherOutput(predicted, filtered, smoothed, eT.T, *stats)


def exact_smoother(
    F: np.ndarray,
    G: np.ndarray,
    H: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    z0: np.ndarray,
    P0: np.ndarray,
    U: np.ndarray,
    Y: np.ndarray,
) -> tuple[SmootherOutput, np.ndarray]:
    """Time-varying Kalman filter and RTS smoother in a loop; NaN measurements are skipped.

    Parameters
    ----------
    F, G, H : numpy.ndarray
        Discrete model (n x n, n x m, p x n).
    Q, R : numpy.ndarray
        Process and measurement noise covariances.
    z0, P0 : numpy.ndarray
        Prior mean (n,) and covariance (n x n) of the first state.
    U : numpy.ndarray, shape (m, N)
        Known inputs.
    Y : numpy.ndarray, shape (p, N)
        Measurements; NaN entries are missing.

    Returns
    -------
    SmootherOutput
        With innovations NaN where a measurement is missing.
    numpy.ndarray, shape (N, n, n)
        Smoothed covariances.
    """
    n = F.shape[0]
    N = U.shape[1]
    p = H.shape[0]
    zp = np.empty((n, N))
    zf = np.empty((n, N))
    Pp = np.empty((N, n, n))
    Pf = np.empty((N, n, n))
    e = np.full((p, N), np.nan)
    quad = logdet = 0.0
    n_obs = 0
    z, P = np.asarray(z0, dtype=float).copy(), np.asarray(P0, dtype=float).copy()
    W = G @ U
    for k in range(N):
        zp[:, k], Pp[k] = z, P
        ok = ~np.isnan(Y[:, k])
        if ok.any():
            Hk = H[ok]
            ek = Y[ok, k] - Hk @ z
            Sk = Hk @ P @ Hk.T + R[np.ix_(ok, ok)]
            Kk = np.linalg.solve(Sk, Hk @ P).T
            z = z + Kk @ ek
            P = P - Kk @ Sk @ Kk.T
            P = 0.5 * (P + P.T)
            e[ok, k] = ek
            logdet += float(np.linalg.slogdet(Sk)[1])
            quad += float(ek @ np.linalg.solve(Sk, ek))
            n_obs += int(ok.sum())
        zf[:, k], Pf[k] = z, P
        z = F @ z + W[:, k]
        P = F @ P @ F.T + Q
    zs = zf.copy()
    Ps = Pf.copy()
    for k in range(N - 2, -1, -1):
        Jk = Pf[k] @ F.T @ np.linalg.pinv(Pp[k + 1], rcond=1e-13, hermitian=True)
        zs[:, k] = zf[:, k] + Jk @ (zs[:, k + 1] - zp[:, k + 1])
        Ps[k] = Pf[k] + Jk @ (Ps[k + 1] - Pp[k + 1]) @ Jk.T
    ll = -0.5 * (logdet + quad + n_obs * np.log(2 * np.pi))
    return SmootherOutput(zp, zf, zs, e, float(ll), quad, logdet, n_obs), Ps

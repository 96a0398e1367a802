"""Steady-state Kalman filter and RTS smoother: the Riccati and Stein equations.

With constant noise the filter's predicted covariance converges to the solution ``P`` of
the discrete algebraic Riccati equation
``P = F P F' - F P H' (H P H' + R)^-1 H P F' + Q``, and the smoother's covariance in the
interior of a record to the solution ``Ps`` of the Stein equation
``Ps = J Ps J' + (Pf - J P J')`` with the smoother gain ``J = Pf F' P^+``.

Both are solved by doubling (quadratic convergence, a few dozen small products), not by
``scipy.linalg.solve_discrete_are`` / ``solve_discrete_lyapunov``. Measured on this
package's models (residual of the equation relative to the largest entry of the
solution): for the integrator chains at 1 kHz (balanced units) scipy's Riccati solver
leaves 8e-12 to 2e-9, doubling 2e-16 to 5e-16; for the 14-state force-augmented muscle
scipy leaves 1e-11 to 1e-10 at 10-20 times the cost (23-35 ms against 1-2 ms). scipy's
Lyapunov solver uses its bilinear method from 10 states on and leaves 3e-10 to 2e-8 on
the muscle; its direct method is exact but costs up to 0.1 s and is singular when an
intensity collapses to zero (a smoother pole at 1). The time-varying path switches to the
steady gains when its covariance reaches the steady one to rounding, so the steady
solution has to be exact to rounding. scipy's Riccati solver remains the fallback when
doubling does not converge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.linalg import lapack

from ..errors import IdentificationError
from .model import LinearGaussianModel

__all__ = [
    "SteadyState",
    "steady_state",
    "solve_riccati",
    "solve_stein",
    "smoother_gain",
    "cholesky_inverse",
]

#: Relative cut-off of the pseudo-inverse of the predicted covariance in the smoother
#: gain: the muscle's exactly flushed fast modes make ``P`` singular.
PINV_RCOND = 1e-13


@dataclass(frozen=True)
class SteadyState:
    """Steady-state covariances and gains of the filter and the smoother.

    Attributes
    ----------
    P : numpy.ndarray, shape (n, n)
        Predicted (a priori) state covariance.
    K : numpy.ndarray, shape (n, p)
        Filter gain ``P H' S^-1``.
    S : numpy.ndarray, shape (p, p)
        Innovation covariance ``H P H' + R``.
    Pf : numpy.ndarray, shape (n, n)
        Filtered (a posteriori) covariance.
    J : numpy.ndarray or None, shape (n, n)
        Smoother gain ``Pf F' P^+`` (pseudo-inverse); None when not computed.
    Ps : numpy.ndarray or None, shape (n, n)
        Smoothed covariance in the interior of a record; None when not computed.
    """

    P: np.ndarray
    K: np.ndarray
    S: np.ndarray
    Pf: np.ndarray
    J: np.ndarray | None = None
    Ps: np.ndarray | None = None

    def scaled(self, s: np.ndarray) -> SteadyState:
        """The same steady state for the states multiplied by ``s`` (``x' = s x``).

        Parameters
        ----------
        s : numpy.ndarray, shape (n,)
            Factor per state.

        Returns
        -------
        SteadyState
        """
        ss = np.outer(s, s)
        J = None if self.J is None else self.J * s[:, None] / s[None, :]
        Ps = None if self.Ps is None else self.Ps * ss
        return SteadyState(self.P * ss, self.K * s[:, None], self.S, self.Pf * ss, J, Ps)


def solve_riccati(
    F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray, max_iter: int = 100
) -> np.ndarray:
    """Predicted covariance of the steady-state filter (discrete Riccati equation).

    Structure-preserving doubling (Chu, Fan & Lin 2005); scipy's
    ``solve_discrete_are`` when doubling does not converge (see the module notes).

    Parameters
    ----------
    F, H : numpy.ndarray
        Transition (n x n) and measurement (p x n) matrices.
    Q, R : numpy.ndarray
        Process (n x n) and measurement (p x p) noise covariances.
    max_iter : int
        Largest number of doubling steps.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        Symmetric ``P``.

    Raises
    ------
    IdentificationError
        If no stabilising solution exists (e.g. non-positive noise).
    """
    n = F.shape[0]
    I = np.eye(n)
    A = F.T.copy()
    try:
        G = H.T @ np.linalg.solve(R, H)
    except np.linalg.LinAlgError:
        raise IdentificationError("the measurement covariance R is singular") from None
    X = Q.copy()
    for _ in range(max_iter):
        W = I + G @ X
        try:  # one factorisation for both right-hand sides
            WAG = np.linalg.solve(W, np.hstack([A, G]))
        except np.linalg.LinAlgError:
            break
        WA, WG = WAG[:, :n], WAG[:, n:]
        X_new = X + A.T @ X @ WA
        G = G + A @ WG @ A.T
        A = A @ WA
        X_new = 0.5 * (X_new + X_new.T)
        if not np.all(np.isfinite(X_new)):
            break
        done = np.abs(X_new - X).max() <= 1e-15 * np.abs(X_new).max()
        X = X_new
        if done:
            return X
    try:
        X = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise IdentificationError(
            f"the steady-state Kalman filter does not exist for these noise levels: {exc}"
        ) from None
    return 0.5 * (X + X.T)


def solve_stein(A: np.ndarray, W: np.ndarray, max_iter: int = 100) -> np.ndarray:
    """Solution of ``X = A X A' + W`` for a stable ``A`` by doubling (Smith's method).

    ``X = sum_k A^k W A'^k``, summed in ``log2`` steps (see the module notes).

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        Spectral radius below one.
    W : numpy.ndarray, shape (n, n)
        Symmetric.
    max_iter : int
        Largest number of doubling steps.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        Symmetric ``X``.
    """
    X, Ak = W.copy(), A.copy()
    for _ in range(max_iter):
        dX = Ak @ X @ Ak.T
        X_new = X + dX
        Ak = Ak @ Ak
        if (
            np.array_equal(X_new, X)
            or not np.any(Ak)
            or (np.abs(dX).max() <= 1e-17 * np.abs(X_new).max())
        ):
            X = X_new
            break
        X = X_new
    return 0.5 * (X + X.T)


def cholesky_inverse(S: np.ndarray) -> tuple[np.ndarray, float]:
    """``L^-1`` (lower triangular, ``S = L L'``) and ``log det S`` of a covariance.

    LAPACK's ``potrf`` and ``trtri`` directly: the matrices here are small and the
    factor is taken once per likelihood evaluation, where numpy's wrappers cost more
    than the arithmetic.

    Parameters
    ----------
    S : numpy.ndarray, shape (p, p)
        Symmetric positive definite.

    Returns
    -------
    tuple
        ``(L^-1, log det S)``.

    Raises
    ------
    numpy.linalg.LinAlgError
        When ``S`` is not positive definite.
    """
    c, info = lapack.dpotrf(S, lower=1, clean=1)
    if info != 0:
        raise np.linalg.LinAlgError("the innovation covariance is not positive definite")
    Li, info = lapack.dtrtri(c, lower=1)
    return Li, 2.0 * float(np.log(np.diagonal(c)).sum())


def smoother_gain(Pf: np.ndarray, F: np.ndarray, Pp_next: np.ndarray) -> np.ndarray:
    """RTS gain ``J = Pf F' Pp_next^+`` (pseudo-inverse; stacks of matrices allowed).

    Parameters
    ----------
    Pf : numpy.ndarray, shape (..., n, n)
        Filtered covariance at sample k.
    F : numpy.ndarray, shape (n, n)
        Transition.
    Pp_next : numpy.ndarray, shape (..., n, n)
        Predicted covariance at sample k + 1.

    Returns
    -------
    numpy.ndarray, shape (..., n, n)
    """
    return Pf @ F.T @ np.linalg.pinv(Pp_next, rcond=PINV_RCOND, hermitian=True)


def joseph_update(
    P: np.ndarray, H: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measurement update of a covariance in Joseph form: ``(Pf, K, S)``.

    ``(I - K H) P (I - K H)' + K R K'`` stays symmetric positive definite, so a repeated
    recursion settles onto its fixed point (the short form ``P - K S K'`` drifts).

    Parameters
    ----------
    P : numpy.ndarray, shape (n, n)
        Predicted covariance.
    H, R : numpy.ndarray
        Measurement rows (p x n) and their noise covariance (p x p).

    Returns
    -------
    tuple of numpy.ndarray
        Filtered covariance, gain (n x p) and innovation covariance (p x p).
    """
    HP = H @ P
    S = HP @ H.T + R
    K = np.linalg.solve(S, HP).T
    IKH = np.eye(P.shape[0]) - K @ H
    return IKH @ P @ IKH.T + K @ R @ K.T, K, S


def steady_state(
    model: LinearGaussianModel, *, smoother: bool = True, polish: bool = False
) -> SteadyState:
    """Steady-state gains and covariances of the filter (and of the RTS smoother).

    Solved in the balanced coordinates of ``model.scale``; results in the model's units.

    Parameters
    ----------
    model : LinearGaussianModel
        The model.
    smoother : bool
        Also compute the smoother gain ``J`` and covariance ``Ps`` (else None; cheaper).
    polish : bool
        Iterate the time-varying recursion (Joseph form) from the solution until it no
        longer changes, so that a time-varying filter started elsewhere settles exactly
        onto it (used for a non-steady start; a few small products).

    Returns
    -------
    SteadyState

    Raises
    ------
    IdentificationError
        If the steady-state filter does not exist.
    """
    b = model.balanced()
    F, H, Q, R = b.F, b.H, b.Q, b.R
    P = solve_riccati(F, H, Q, R)
    FT = F.T
    if polish:
        for _ in range(100):
            P_new = F @ joseph_update(P, H, R)[0] @ FT + Q
            if np.array_equal(P_new, P):
                break
            P = P_new
    Pf, K, S = joseph_update(P, H, R)
    J = Ps = None
    if smoother:
        J = smoother_gain(Pf, F, P)
        Ps = solve_stein(J, Pf - J @ P @ J.T)
        if polish:
            for _ in range(100):
                Ps_new = Pf + J @ (Ps - P) @ J.T
                if np.array_equal(Ps_new, Ps):
                    break
                Ps = Ps_new
    ss = SteadyState(P, K, S, Pf, J, Ps)
    return ss if model.scale is None else ss.scaled(model.scale)

"""Fast Kalman filter and RTS smoother: steady-state gains wherever the covariance allows.

With constant noise the filter covariance converges to the solution of the discrete
algebraic Riccati equation, and then the filter and the smoother are linear
time-invariant recursions (the documentation's numerical notes). The covariances do not depend on the
data, only on which samples are missing, so this module

1. runs the covariance recursion sample by sample only where it has not converged: from
   the start, and after every gap (NaN samples skip the update, so the covariance grows
   there), until it agrees with the steady state to :data:`RELATIVE_TOLERANCE`; it is
   then set to the steady state exactly;
2. propagates the means on the converged stretches as LTI systems with
   :class:`myochain.recursion.BlockPropagator` (the plain loop's rounding, vectorised);
3. does the same backwards for the RTS smoother, whose covariance has its own transients
   before every gap and at the end of the record.

Started from the steady-state covariance with no gap, this is exactly the constant-gain
filter; a time-varying filter (filterpy) started there computes the same gains to
rounding. From any other start it agrees with the time-varying filter to about
:data:`RELATIVE_TOLERANCE` once the transient is over, and exactly before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..discretization import Discretization
from ..errors import ParameterError
from ..recursion import BlockPropagator
from .models import ProcessModel, SmootherOutput, diffuse_prior

__all__ = ["SteadyStateSmoother", "ForwardPass", "RELATIVE_TOLERANCE"]

#: Covariances within this relative distance of the steady state are set to it.
RELATIVE_TOLERANCE = 1e-12


@dataclass
class ForwardPass:
    """Result of the forward (filter) pass over one marker.

    Attributes
    ----------
    xp, Pp : numpy.ndarray
        Predicted (prior) means (N, n) and covariances (N, n, n) at every sample.
    xf, Pf : numpy.ndarray
        Filtered (posterior) means and covariances.
    steady : numpy.ndarray of bool, shape (N,)
        Samples filtered with the steady-state gain.
    innovation, innovation_var : numpy.ndarray, shape (N,)
        ``z - x_prior`` (m) and its variance (m^2); NaN where the sample is missing.
    """

    xp: np.ndarray
    Pp: np.ndarray
    xf: np.ndarray
    Pf: np.ndarray
    steady: np.ndarray
    innovation: np.ndarray
    innovation_var: np.ndarray


def _close(P: np.ndarray, P_ref: np.ndarray, scale: np.ndarray) -> bool:
    # The position variance is checked first: a cheap test that fails during transients.
    if abs(P[0, 0] - P_ref[0, 0]) > RELATIVE_TOLERANCE * scale[0, 0]:
        return False
    return bool(np.all(np.abs(P - P_ref) <= RELATIVE_TOLERANCE * scale))


def _riccati(F: np.ndarray, Q: np.ndarray, r: float) -> np.ndarray:
    """Predicted covariance solving ``P = F P F' - F P h h' P F' / (h' P h + r) + Q``.

    Structure-preserving doubling (Chu, Fan & Lin 2005) with ``h = e_0``: quadratic
    convergence in small dense products.
    """
    n = F.shape[0]
    I = np.eye(n)
    A = F.T.copy()
    G = np.zeros((n, n))
    G[0, 0] = 1.0 / r
    X = Q.copy()
    for _ in range(100):
        W = np.linalg.inv(I + G @ X)
        A_new = A @ W @ A
        G = G + A @ W @ G @ A.T
        X_new = X + A.T @ X @ W @ A
        A = A_new
        done = np.allclose(X_new, X, rtol=1e-15, atol=0.0)
        X = 0.5 * (X_new + X_new.T)
        if done:
            break
    return X


def _stein(A: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Solution of ``X = A X A' + W`` for a stable ``A`` by doubling (Smith's method)."""
    X, Ak = W.copy(), A.copy()
    for _ in range(64):
        X_new = X + Ak @ X @ Ak.T
        Ak = Ak @ Ak
        if np.array_equal(X_new, X) or not np.any(Ak):
            return X_new
        X = X_new
    return X


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in ``mask``."""
    d = np.diff(np.concatenate([[False], mask, [False]]).astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


class SteadyStateSmoother:
    """Kalman filter and RTS smoother of one process model with constant noise.

    Parameters
    ----------
    model : ProcessModel
        Process model for the sampling interval.
    r : float
        Measurement variance in m^2, positive.
    q : float
        Process intensity (unit ``model.intensity_unit``), positive.

    Attributes
    ----------
    P_ss, Pf_ss, Ps_ss : numpy.ndarray
        Steady-state predicted, filtered and smoothed covariances.
    K : numpy.ndarray, shape (n,)
        Steady-state Kalman gain.
    J : numpy.ndarray, shape (n, n)
        Steady-state smoother gain.
    """

    def __init__(self, model: ProcessModel, r: float, q: float) -> None:
        for name, value in (("r", r), ("q", q)):
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be finite and positive, got {value!r}")
        self.model = model
        self.r = float(r)
        self.q = float(q)
        n = model.n_states
        F = model.F
        self._F, self._FT = F, np.ascontiguousarray(F.T)
        self._Q = model.Q(q)
        self._I = np.eye(n)
        # Solve the Riccati and Stein equations in balanced units (state i times dt^i).
        T = model.dt ** np.arange(n)
        Fb = F * T[:, None] / T[None, :]
        P = _riccati(Fb, self._Q * np.outer(T, T), self.r) / np.outer(T, T)
        # Polish on the arithmetic of the loop below, so that the loop converges onto it.
        for _ in range(100):
            P_new = self._predict(self._update(P)[0])
            if np.array_equal(P_new, P):
                break
            P = P_new
        self.P_ss = P
        self.Pf_ss, self.K = self._update(P)
        self.J = np.linalg.solve(P, F @ self.Pf_ss).T
        Jb = self.J * T[:, None] / T[None, :]
        Ps = _stein(Jb, (self.Pf_ss - self.J @ P @ self.J.T) * np.outer(T, T)) / np.outer(T, T)
        for _ in range(100):
            Ps_new = self._back_cov(self.Pf_ss, self.J, Ps, P)
            if np.array_equal(Ps_new, Ps):
                break
            Ps = Ps_new
        self.Ps_ss = Ps
        d = np.sqrt(np.diag(P))
        self._scale_p = np.outer(d, d)
        d = np.sqrt(np.diag(Ps))
        self._scale_s = np.outer(d, d)
        # x_prior[k+1] = F (I - K H) x_prior[k] + F K z[k]; outputs x_prior, x_filtered.
        IKH = self._I.copy()
        IKH[:, 0] -= self.K
        self._fwd = BlockPropagator(
            Discretization(model.dt, "zoh", F @ IKH, (F @ self.K)[:, None], np.zeros((n, 1)))
        )
        self._fwd_C = np.vstack([self._I, IKH])
        self._fwd_D = np.concatenate([np.zeros(n), self.K])[:, None]
        # Backwards: x_s[k] = J x_s[k+1] + (I - J F) x_f[k].
        self._bwd = BlockPropagator(
            Discretization(model.dt, "zoh", self.J, self._I - self.J @ F, np.zeros((n, n)))
        )

    # -- one step of the covariance recursions (the arithmetic of filterpy) -------------
    def _update(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Joseph form, as filterpy: it keeps P symmetric and positive definite, so the
        # recursion settles onto its fixed point (the optimal-gain form P - K h'P drifts).
        S = P[0, 0] + self.r
        K = P[:, 0] / S
        IKH = self._I.copy()
        IKH[:, 0] -= K
        Kc = K[:, None]
        return IKH @ P @ IKH.T + (self.r * Kc) @ Kc.T, K

    def _predict(self, P: np.ndarray) -> np.ndarray:
        return self._F @ P @ self._FT + self._Q

    @staticmethod
    def _back_cov(
        Pf: np.ndarray, J: np.ndarray, Ps_next: np.ndarray, Pp_next: np.ndarray
    ) -> np.ndarray:
        return Pf + J @ (Ps_next - Pp_next) @ J.T

    # -- passes ---------------------------------------------------------------------------
    def forward(
        self, z: np.ndarray, x0: np.ndarray | None = None, P0: np.ndarray | None = None
    ) -> ForwardPass:
        """Kalman filter over the samples ``z`` (m, NaN = missing).

        Parameters
        ----------
        z : numpy.ndarray, shape (N,)
        x0, P0 : numpy.ndarray, optional
            Prior mean and covariance at the first sample (default: the diffuse prior of
            :func:`myochain.kinematics.models.diffuse_prior`).

        Returns
        -------
        ForwardPass
        """
        z = np.asarray(z, dtype=float)
        if x0 is None or P0 is None:
            dx0, dP0 = diffuse_prior(self.model, z, self.r)
            x0 = dx0 if x0 is None else x0
            P0 = dP0 if P0 is None else P0
        N, n = z.size, self.model.n_states
        obs = ~np.isnan(z)
        missing = np.flatnonzero(~obs)
        xp, xf = np.empty((N, n)), np.empty((N, n))
        Pp, Pf = np.empty((N, n, n)), np.empty((N, n, n))
        steady = np.zeros(N, dtype=bool)
        x = np.array(x0, dtype=float)
        P = np.array(P0, dtype=float)
        converged = _close(P, self.P_ss, self._scale_p)
        if converged:
            P = self.P_ss
        k = 0
        while k < N:
            if converged and obs[k]:
                i = np.searchsorted(missing, k)
                j = int(missing[i]) if i < missing.size else N
                out = self._fwd.run(x, z[None, k:j], C=self._fwd_C, D=self._fwd_D)
                xp[k:j] = out[:n].T
                xf[k:j] = out[n:].T
                Pp[k:j] = self.P_ss
                Pf[k:j] = self.Pf_ss
                steady[k:j] = True
                x = self._F @ xf[j - 1]
                P = self.P_ss
                k = j
                continue
            xp[k], Pp[k] = x, P
            if obs[k]:
                P, K = self._update(P)
                x = x + K * (z[k] - x[0])
            xf[k], Pf[k] = x, P
            x = self._F @ x
            P = self._predict(P)
            converged = _close(P, self.P_ss, self._scale_p)
            if converged:
                P = self.P_ss
            k += 1
        innovation = np.where(obs, z - xp[:, 0], np.nan)
        innovation_var = np.where(obs, Pp[:, 0, 0] + self.r, np.nan)
        return ForwardPass(xp, Pp, xf, Pf, steady, innovation, innovation_var)

    def backward(self, fwd: ForwardPass) -> SmootherOutput:
        """RTS smoother over a forward pass.

        Returns
        -------
        SmootherOutput
        """
        xf, Pf, Pp, steady = fwd.xf, fwd.Pf, fwd.Pp, fwd.steady
        N, n = xf.shape
        xs, Ps = np.empty_like(xf), np.empty_like(Pf)
        xs[N - 1], Ps[N - 1] = xf[N - 1], Pf[N - 1]
        starts, _ = _runs(steady)
        run_start = np.zeros(N, dtype=np.intp)
        if starts.size:
            pos = np.searchsorted(starts, np.arange(N), side="right") - 1
            run_start = np.where(pos >= 0, starts[np.maximum(pos, 0)], 0)
        converged = False  # Ps[k + 1] is exactly the steady state
        k = N - 2
        while k >= 0:
            if steady[k] and converged:
                a = int(run_start[k])
                U = np.zeros((n, k - a + 2))
                U[:, : k - a + 1] = xf[a : k + 1][::-1].T
                out = self._bwd.run(xs[k + 1], U)
                xs[a : k + 1] = out[:, 1:][:, ::-1].T
                Ps[a : k + 1] = self.Ps_ss
                k = a - 1
                continue
            if steady[k]:
                J = self.J
            else:
                J = Pf[k] @ self._FT @ np.linalg.inv(Pp[k + 1])
            xs[k] = xf[k] + J @ (xs[k + 1] - self._F @ xf[k])
            Ps[k] = self._back_cov(Pf[k], J, Ps[k + 1], Pp[k + 1])
            converged = steady[k] and _close(Ps[k], self.Ps_ss, self._scale_s)
            if converged:
                Ps[k] = self.Ps_ss
            k -= 1
        return SmootherOutput(xs, Ps, xf, Pf)

    def smooth(
        self, z: np.ndarray, x0: np.ndarray | None = None, P0: np.ndarray | None = None
    ) -> SmootherOutput:
        """Filter and smooth the samples ``z`` (m, NaN = missing); see :meth:`forward`."""
        return self.backward(self.forward(z, x0, P0))

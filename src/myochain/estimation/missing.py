"""Likelihood of a record with missing values from one steady-state filter pass.

Fill every missing measurement with any value ``z`` and treat the fill error ``beta =
z - y`` as an unknown additive shift of that measurement with a flat prior. Integrating
the shifts out gives exactly the likelihood of the observed values (the marginal of a
Gaussian), so (Kohn & Ansley 1986; Gomez & Maravall 1994) the likelihood of a record with
gaps is that of the filled record under the steady-state filter, corrected by a
generalised least-squares fit of the shifts to its innovations:

``log p(y_obs) = -(log det(Sigma) + e' Sigma^-1 e - s' C^-1 s + log det C
+ n_obs log(2 pi)) / 2``

with ``e`` the steady filter's innovations of the filled record (``Sigma`` their
covariance, ``N`` blocks ``S``), ``C = X' Sigma^-1 X`` and ``s = X' Sigma^-1 e`` for the
innovation signatures ``X`` of the shifts: a shift of row ``i`` at sample ``tau`` adds
``psi_0 = e_i`` to the innovation at ``tau`` and ``psi_m = -H Phi^(m-1) F K e_i`` at
``tau + m``, ``Phi = F (I - K H)``. The signatures are cut where they carry less than
:data:`SIGNATURE_CUT` of their size; shifts further apart than a signature are
independent, so the fit splits into clusters. The cost is one steady pass plus a small
least-squares problem per gap: the maximum-likelihood search pays no time-varying loop.
"""

from __future__ import annotations

import numpy as np

from .recovery import CHUNK, powers

__all__ = ["SIGNATURE_CUT", "MAX_ENTRIES", "ShiftFit"]

#: Relative whitened size at which a signature is cut.
SIGNATURE_CUT = 1e-10
#: Largest dense regression (shifts x samples x rows) fitted; beyond, the time-varying
#: route is used.
MAX_ENTRIES = 20_000_000


class ShiftFit:
    """Innovation signatures of additive shifts of the measurements.

    Parameters
    ----------
    F, H : numpy.ndarray
        Model matrices.
    K, S : numpy.ndarray
        Steady-state gain and innovation covariance.
    limit : int
        Longest signature (samples).
    """

    def __init__(
        self, F: np.ndarray, H: np.ndarray, K: np.ndarray, S: np.ndarray, limit: int
    ) -> None:
        n, p = K.shape
        Phi = F @ (np.eye(n) - K @ H)
        self.Li = np.linalg.inv(np.linalg.cholesky(S))
        base = powers(Phi, CHUNK + 1)
        FK = F @ K
        parts = [self.Li[None]]  # psi_0 = I, whitened
        size0 = np.abs(self.Li).max()
        j_phi = np.eye(n)
        total = 1
        while total < limit:
            L = min(CHUNK, limit - total)
            psi = -(self.Li @ (H @ (base[:L] @ j_phi) @ FK))  # (L, p, p), lags total..
            big = np.flatnonzero(np.abs(psi).reshape(L, -1).max(axis=1) >= SIGNATURE_CUT * size0)
            keep = L if big.size and big[-1] == L - 1 else (int(big[-1]) + 1 if big.size else 0)
            parts.append(psi[:keep])
            total += keep
            if keep < L:
                break
            j_phi = base[L] @ j_phi
        self.psi = np.concatenate(parts)  # (T, p, p): column i = whitened signature of row i
        self.T = self.psi.shape[0]

    def correction(
        self, missing: np.ndarray, ew: np.ndarray
    ) -> tuple[float, float, np.ndarray] | None:
        """Corrections of ``quad`` and ``logdet`` for the shifts, and the shifts.

        Parameters
        ----------
        missing : numpy.ndarray, shape (k, 2)
            ``(sample, row)`` of every missing value, sorted by sample.
        ew : numpy.ndarray, shape (p, N)
            Whitened innovations ``L^-1 e`` of the filled record (``S = L L'``).

        Returns
        -------
        tuple or None
            ``(d_quad, d_logdet, beta)``: add to ``e' Sigma^-1 e`` and to
            ``log det Sigma``; the fitted shifts (k,). None when a cluster is too large
            for the dense fit (:data:`MAX_ENTRIES`).
        """
        p, N = ew.shape
        k = missing.shape[0]
        beta = np.empty(k)
        d_quad = d_logdet = 0.0
        tau = missing[:, 0]
        cuts = np.flatnonzero(np.diff(tau) >= self.T) + 1
        for idx in np.split(np.arange(k), cuts):
            t0 = int(tau[idx[0]])
            t1 = min(N, int(tau[idx[-1]]) + self.T)
            W = t1 - t0
            if idx.size * W * p > MAX_ENTRIES:
                return None
            X = np.zeros((idx.size, W, p))
            for a, (t, row) in enumerate(missing[idx]):
                m = min(self.T, N - t)
                X[a, t - t0 : t - t0 + m] = self.psi[:m, :, row]
            Xf = X.reshape(idx.size, W * p)
            C = Xf @ Xf.T
            s = Xf @ ew[:, t0:t1].T.reshape(W * p)
            Lc = np.linalg.cholesky(C)
            u = np.linalg.solve(Lc, s)
            beta[idx] = np.linalg.solve(Lc.T, u)
            d_quad -= float(u @ u)
            d_logdet += 2.0 * float(np.sum(np.log(np.diag(Lc))))
        return d_quad, d_logdet, beta

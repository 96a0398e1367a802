"""The filter across a gap from one steady-state pass: missing values as unknown shifts.

Fill every missing measurement of a gap with any value and treat the fill error
``beta = fill - y`` as an unknown additive shift of that measurement, with a flat prior.
Integrating the shifts out gives exactly the density of the observed values (the marginal
of a Gaussian; Kohn & Ansley 1986, Gomez & Maravall 1994). So over a gap ``[g0, E)``
entered with the filter at its steady state:

* the steady filter runs over the filled segment; its innovations are
  ``e~ = e + X beta``, where ``e`` are the steady innovations of the complete data and
  the signature of a shift of row ``i`` at sample ``tau`` is ``psi_0 = e_i`` at ``tau`` and
  ``psi_m = -H Phi^(m-1) F K e_i`` at ``tau + m`` (``Phi = F (I - K H)``);
* the log-likelihood of the segment's observed values is the steady one of ``e~`` with
  ``e~' S^-1 e~`` reduced by ``s' C^-1 s`` and ``log det`` increased by ``log det C``
  (``C = X' S^-1 X``, ``s = X' S^-1 e~``, generalised least squares of the shifts);
* the predicted state at ``E`` is the steady filter's ``x~_E - Xi beta_hat`` with
  covariance ``P_ss + Xi C^-1 Xi'``, ``Xi`` holding ``Phi^(E - tau - 1) F K e_i``.

From ``E`` on, :mod:`.recovery` takes the filter back to the steady state. The cost is a
steady pass and a least-squares problem of one unknown per missing value, instead of a
time-varying loop: maximum likelihood over a record with gaps pays almost nothing.
"""

from __future__ import annotations

import numpy as np

from .recovery import row_powers

__all__ = ["MAX_ENTRIES", "GapFit"]

#: Largest dense regression (missing values x samples x rows) fitted; beyond it the
#: time-varying loop is used.
MAX_ENTRIES = 5_000_000


class GapFit:
    """Innovation and state signatures of additive shifts of the measurements.

    Parameters
    ----------
    F, H : numpy.ndarray
        Model matrices.
    K, S : numpy.ndarray
        Steady-state gain and innovation covariance.
    """

    def __init__(self, F: np.ndarray, H: np.ndarray, K: np.ndarray, S: np.ndarray) -> None:
        n = F.shape[0]
        self.H = H
        self.Phi = F @ (np.eye(n) - K @ H)
        self.Li = np.linalg.inv(np.linalg.cholesky(S))  # S^-1 = Li' Li
        self.FK = F @ K
        self.phiFK = self.FK[None]  # Phi^m F K, m = 0 ..

    def _grow(self, L: int) -> None:
        if self.phiFK.shape[0] < L:
            self.phiFK = row_powers(self.FK, self.Phi, L, left=False)

    def regression(self, g0: int, E: int, missing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Whitened signatures ``X`` (k, E - g0, p) and state responses ``Xi`` (n, k).

        Parameters
        ----------
        g0, E : int
            The segment.
        missing : numpy.ndarray, shape (k, 2)
            ``(sample, row)`` of the missing values in the segment.

        Returns
        -------
        tuple of numpy.ndarray
        """
        L = E - g0
        self._grow(L)
        p = self.H.shape[0]
        # whitened signatures by lag, preceded by L zero lags: row a of X reads lags
        # (j - tau_a) for the samples j of the segment
        lags = np.zeros((2 * L, p, p))
        lags[L] = self.Li  # psi_0 = e_i
        lags[L + 1 :] = -(self.Li @ (self.H @ self.phiFK[: L - 1]))
        j0 = missing[:, 0] - g0
        idx = (L - j0)[:, None] + np.arange(L)[None, :]
        X = lags[idx, :, missing[:, 1][:, None]]  # (k, L, p)
        Xi = self.phiFK[E - 1 - missing[:, 0], :, missing[:, 1]].T  # Phi^(E-tau-1) F K e_i
        return X, Xi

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
* the signatures go on after the segment: at ``E + j`` they are ``-H Phi^j Xi``, with
  ``Xi`` holding ``Phi^(E - tau - 1) F K e_i``, so the rest of the record adds
  ``Xi' O_J Xi`` to ``C`` and ``-Xi' z`` to ``s``, where
  ``O_J = sum_{j<J} Phi^j' H' S^-1 H Phi^j`` and ``z = sum_{j<J} Phi^j' H' S^-1 e~_{E+j}``
  over the ``J`` samples left (at most the :attr:`GapFit.horizon`, where ``Phi^J`` has
  decayed below rounding).

So the likelihood of a record with gaps is that of one steady pass over the filled data,
corrected by one least-squares problem per cluster of gaps (gaps closer than the horizon
form one cluster): no time-varying loop, no second pass, and the cost of the correction
does not grow with the record. ``O_J`` comes from a doubling table
(``O_{a+b} = O_a + Phi^a' O_b Phi^a``) and ``z`` from blocks of the whitened signatures.
"""

from __future__ import annotations

import numpy as np

from .recovery import row_powers

__all__ = ["MAX_ENTRIES", "MAX_WORK", "HORIZON_TOLERANCE", "GapFit"]

#: Largest dense regression (missing values x samples x rows) fitted; beyond it the
#: time-varying loop is used.
MAX_ENTRIES = 5_000_000
#: Largest cost of one cluster's normal equations (missing values^2 x samples x rows,
#: about a flop each): beyond it the time-varying loop through the gaps is cheaper.
MAX_WORK = 20_000_000
#: The signatures have ended where every entry of ``Phi^J`` (balanced coordinates) is
#: below this.
HORIZON_TOLERANCE = 1e-16
_MAX_DOUBLINGS = 62


class GapFit:
    """Innovation and state signatures of additive shifts of the measurements.

    Parameters
    ----------
    F, H : numpy.ndarray
        Model matrices.
    K, S : numpy.ndarray
        Steady-state gain and innovation covariance.
    limit : int, optional
        Samples of the record: the horizon is not sought beyond them.
    """

    def __init__(
        self, F: np.ndarray, H: np.ndarray, K: np.ndarray, S: np.ndarray, limit: int | None = None
    ) -> None:
        n = F.shape[0]
        self.H = H
        self.Phi = F @ (np.eye(n) - K @ H)
        self.Li = np.linalg.inv(np.linalg.cholesky(S))  # S^-1 = Li' Li
        self.LH = self.Li @ H
        self.FK = F @ K
        self.phiFK = self.FK[None]  # Phi^m F K, m = 0 ..
        # doubling table: O[i] = O_(2^i), Pw[i] = Phi^(2^i), until Phi^(2^i) has decayed
        O, Pw = [self.LH.T @ self.LH], [self.Phi]
        most = _MAX_DOUBLINGS if limit is None else max(1, int(limit) - 1).bit_length() + 1
        decayed = np.abs(Pw[-1]).max() <= HORIZON_TOLERANCE
        while not decayed and len(Pw) < most:
            O.append(O[-1] + Pw[-1].T @ O[-1] @ Pw[-1])
            Pw.append(Pw[-1] @ Pw[-1])
            decayed = np.abs(Pw[-1]).max() <= HORIZON_TOLERANCE
        self._O, self._Pw = O, Pw
        #: Samples after which a shift's signature has decayed below rounding (the
        #: largest int when it does not within the record: every gap then interacts).
        self.horizon = 2 ** (len(Pw) - 1) if decayed else np.iinfo(np.int64).max
        self._blocks: dict[int, np.ndarray] = {}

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

    def gram(self, J: int) -> np.ndarray:
        """``O_J = sum_{j<J} Phi^j' H' S^-1 H Phi^j`` (n, n), from the doubling table.

        Parameters
        ----------
        J : int
            Samples summed (at least 1); from the horizon on, the infinite sum.

        Returns
        -------
        numpy.ndarray
        """
        if J >= self.horizon:
            return self._O[-1]
        acc = np.zeros_like(self._O[0])
        Pa = np.eye(acc.shape[0])  # Phi^a, a the samples summed so far
        for i in range(len(self._O)):
            if (J >> i) & 1:
                acc += Pa.T @ self._O[i] @ Pa
                Pa = self._Pw[i] @ Pa
        return acc

    def adjoint(self, ew: np.ndarray) -> np.ndarray:
        """``z = sum_j Phi^j' H' L^-T ew_j`` over the columns of ``ew`` (n,).

        Blocks of ``B`` samples: ``z = sum_b Phi^(bB)' (sum_i (L^-1 H Phi^i)' ew_(bB+i))``,
        the inner sums as one product, the outer one by Horner's rule.

        Parameters
        ----------
        ew : numpy.ndarray, shape (p, J)
            Whitened innovations ``L^-1 e~`` (``S = L L'``).

        Returns
        -------
        numpy.ndarray
        """
        p, J = ew.shape
        # blocks of about sqrt(J) samples (between 64 and 4096): both sums stay short
        B = min(J, 2 ** int(np.clip(np.ceil(0.5 * np.log2(max(J, 2))), 6, 12)))
        if B not in self._blocks:
            self._blocks[B] = row_powers(self.LH, self.Phi, B)  # (B, p, n)
        G = self._blocks[B]
        nb = -(-J // B)
        pad = np.zeros((nb * B, p))  # time-major: block b is row b of a (nb, B p) matrix
        pad[:J] = ew.T
        inner = pad.reshape(nb, B * p) @ G.reshape(B * p, -1)
        z = inner[-1]
        if nb > 1:
            i = int(np.log2(B))
            PhiBT = (self._Pw[i] if i < len(self._Pw) else np.linalg.matrix_power(self.Phi, B)).T
            for b in range(nb - 2, -1, -1):
                z = PhiBT @ z + inner[b]
        return z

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
does not grow with the record. ``O_J`` and ``z`` come from one table of the whitened
signatures over a block of samples, summed block by block by Horner's rule.
"""

from __future__ import annotations

import numpy as np

from .recovery import row_powers

__all__ = [
    "MAX_ENTRIES",
    "MAX_WORK",
    "HORIZON_TOLERANCE",
    "Cluster",
    "GapFit",
]

#: Largest dense regression (missing values x samples x rows) fitted; beyond it the
#: time-varying loop is used.
MAX_ENTRIES = 5_000_000
#: Largest cost of one cluster's normal equations (missing values^2 x samples x rows,
#: about a flop each): beyond it the time-varying loop through the gaps is cheaper.
MAX_WORK = 20_000_000
#: The signatures have ended where the Frobenius norm of ``Phi^J`` (balanced
#: coordinates) is below this.
HORIZON_TOLERANCE = 1e-16
_MAX_DOUBLINGS = 62
_NEVER = int(np.iinfo(np.int64).max)


class Cluster:
    """The missing values of one segment of a record, with the indices of its regression
    (data only: prepared once for many runs).

    Parameters
    ----------
    g0, E : int
        The segment ``[g0, E)``: from the first sample with a missing value to the end of
        the last gap of the cluster.
    missing : numpy.ndarray, shape (k, 2)
        ``(sample, row)`` of the missing values in the segment, by sample.
    """

    def __init__(self, g0: int, E: int, missing: np.ndarray) -> None:
        self.g0, self.E, self.missing = g0, E, missing
        r = missing[:, 1]
        if r.size and (r == r[0]).all():  # one row: no sort
            self.rows, self.where = r[:1].copy(), np.zeros(r.size, dtype=np.intp)
        else:
            self.rows, self.where = np.unique(r, return_inverse=True)
        L = E - g0
        #: Rows of the zero-padded lag table (row-major by (row, lag), 2 L lags per row)
        #: that make up each missing value's signature over the segment (k, L): lag
        #: ``j - j0`` at sample ``g0 + j`` for the value at ``g0 + j0``.
        self.take = (self.where * (2 * L) + L - (missing[:, 0] - g0))[:, None] + np.arange(L)
        #: Samples from each missing value to the segment's last one.
        self.to_end = E - 1 - missing[:, 0]


class GapFit:
    """Innovation and state signatures of additive shifts of the measurements.

    One table of the whitened innovation responses ``L^-1 H Phi^m`` serves both the
    signatures inside a segment and the sums after it (:meth:`tail`).

    Parameters
    ----------
    F, H : numpy.ndarray
        Model matrices.
    K : numpy.ndarray
        Steady-state gain.
    Li : numpy.ndarray
        Inverse lower Cholesky factor of the steady innovation covariance (``S^-1 =
        Li' Li``; :func:`.steady.cholesky_inverse`).
    limit : int, optional
        Samples of the record: the horizon is not sought beyond them.
    """

    def __init__(
        self, F: np.ndarray, H: np.ndarray, K: np.ndarray, Li: np.ndarray, limit: int | None = None
    ) -> None:
        self.H = H
        self.FK = F @ K
        self.Phi = F - self.FK @ H
        self.Li = Li
        self.LH = Li @ H
        # doubling table: Pw[i] = Phi^(2^i), until Phi^(2^i) has decayed
        Pw = [self.Phi]
        most = _MAX_DOUBLINGS if limit is None else max(1, int(limit) - 1).bit_length() + 1
        tol2 = HORIZON_TOLERANCE**2
        v = Pw[-1].ravel()
        decayed = float(v @ v) <= tol2
        while not decayed and len(Pw) < most:
            A = Pw[-1] @ Pw[-1]
            Pw.append(A)
            v = A.ravel()
            decayed = float(v @ v) <= tol2
        self._Pw = Pw
        #: Samples after which a shift's signature has decayed below rounding (the
        #: largest int when it does not within the record: every gap then interacts).
        self.horizon = 2 ** (len(Pw) - 1) if decayed else _NEVER
        self._T = self.LH[None]  # L^-1 H Phi^m, m = 0 ..

    def _left(self, count: int) -> np.ndarray:
        """``L^-1 H Phi^m`` for ``m < count`` (count, p, n)."""
        if self._T.shape[0] < count:  # at least a block of the adjoint: one table
            self._T = row_powers(self.LH, self.Phi, max(count, 64), squares=self._Pw)
        return self._T[:count]

    def regression(self, cluster: Cluster) -> tuple[np.ndarray, np.ndarray]:
        """Whitened signatures ``X`` (k, L, p) and state responses ``Xi`` (n, k) of a
        segment's missing values (``L = E - g0`` samples).

        Parameters
        ----------
        cluster : Cluster
            The segment and its missing values.

        Returns
        -------
        tuple of numpy.ndarray
            ``X[a, j]`` is the whitened innovation at sample ``g0 + j`` of a unit shift
            of missing value ``a``.
        """
        L = cluster.E - cluster.g0
        p = self.H.shape[0]
        rows, where = cluster.rows, cluster.where
        FKr = self.FK[:, rows]
        # whitened signatures by lag, preceded by L zero lags, per row with a missing
        # value: lag 0 is L^-1 e_i, lag m >= 1 is -L^-1 H Phi^(m-1) F K e_i
        lags = np.zeros((2 * L, p, rows.size))
        lags[L] = self.Li[:, rows]
        if L > 1:
            np.negative(self._left(L - 1) @ FKr, out=lags[L + 1 :])
        if rows.size > 1:
            lags = lags.transpose(2, 0, 1).copy()
        X = lags.reshape(-1, p).take(cluster.take, axis=0)  # (k, L, p)
        # Phi^(E - tau - 1) F K e_i: the state a shift leaves at the segment's end
        right = row_powers(FKr, self.Phi, L, left=False, squares=self._Pw)  # (L, n, rows)
        Xi = right[cluster.to_end, :, where].T
        return X, Xi

    @staticmethod
    def block(J: int) -> int:
        """Samples per block of :meth:`tail` over ``J`` samples: a power of two near
        ``4 sqrt(J)``, between 64 and 4096 (few products either way: a table of that many
        lags, ``J / block`` steps of Horner's rule, and the block's power of ``Phi`` is in
        the doubling table)."""
        half = ((max(J, 2) - 1).bit_length() + 1) // 2
        return min(J, 1 << min(12, max(6, half + 2)))

    def reserve(self, count: int) -> None:
        """Form the table of ``L^-1 H Phi^m`` for ``m < count`` at once (the regression and
        :meth:`tail` of a record's gaps read it; one table instead of one each)."""
        self._left(count)

    def tail(self, ew: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The signatures' sums over the ``J`` samples after a segment: the Gramian
        ``O_J = sum_{j<J} Phi^j' H' S^-1 H Phi^j`` (n, n) and the adjoint
        ``z = sum_j Phi^j' H' L^-T ew_j`` (n,).

        Blocks of ``B`` samples (:meth:`block`): with ``G`` the table of the whitened
        responses ``L^-1 H Phi^i`` (i < B), ``z = sum_b Phi^(bB)' (G' ew_b)`` and
        ``O_J = sum_b Phi^(bB)' (G_b' G_b) Phi^(bB)``, both by Horner's rule from the last
        (possibly partial) block.

        Parameters
        ----------
        ew : numpy.ndarray, shape (p, J)
            Whitened innovations ``L^-1 e~`` (``S = L L'``).

        Returns
        -------
        tuple of numpy.ndarray
            ``(O_J, z)``.
        """
        p, J = ew.shape
        B = self.block(J)
        G = self._left(B).reshape(B * p, -1)
        nb = -(-J // B)
        pad = np.zeros((nb * B, p))  # time-major: block b is row b of a (nb, B p) matrix
        pad[:J] = ew.T
        inner = pad.reshape(nb, B * p) @ G
        last = G[: (J - (nb - 1) * B) * p]  # the last block's rows
        O = last.T @ last
        z = inner[-1]
        if nb > 1:
            OB = G.T @ G
            i = B.bit_length() - 1
            PhiB = self._Pw[i] if i < len(self._Pw) else np.linalg.matrix_power(self.Phi, B)
            PhiBT = PhiB.T
            for b in range(nb - 2, -1, -1):
                z = PhiBT @ z + inner[b]
                O = OB + PhiBT @ O @ PhiB
        return O, z

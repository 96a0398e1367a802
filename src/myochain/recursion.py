"""Fast, stable propagation of the exactly discretised muscle for long records.

The discrete-time matrix of the stiff muscle flushes its fast modes to exactly zero, so
its eigenvector matrix is singular and a modal recursion is wrong by orders of magnitude
(the documentation's numerical notes). A Schur-coordinate recursion is stable but mixes states of very
different size, which costs digits on the small ones. This module keeps the plain
recursion ``x[k+1] = A x[k] + w[k]`` in the original coordinates and vectorises it by
blocks, recursively:

1. cut the record into ``nb`` blocks of ``L`` samples and advance the zero-start
   responses ``P`` of all blocks together (``L`` products over ``nb`` rows);
2. the block-start states obey the same kind of recursion, ``s[b+1] = A^L s[b] +
   P[L, b]``, with ``nb`` steps: solve it by the same method one level up;
3. combine, ``x[bL + j] = A^j s[b] + P[j, b]``, in one matrix product.

Only products of powers of ``A`` with states occur, as in the plain loop, so the rounding
is that of the plain loop (about 1e-14 relative on the paper's model), while the Python
overhead is a few hundred array operations per chunk of 8192 samples. Arrays are
time-major so that every product runs in BLAS.

The first-order hold ``x[k+1] = Ad x[k] + Bd0 u[k] + Bd1 u[k+1]`` is reduced to a
zero-order form by the change of variable ``xi[k] = x[k] - Bd1 u[k]``:
``xi[k+1] = Ad xi[k] + (Bd0 + Ad Bd1) u[k]`` and ``y = C xi + (D + C Bd1) u``.
"""

from __future__ import annotations

import contextlib

import numpy as np

from ._blas import single_thread_blas
from .discretization import Discretization

__all__ = ["BlockPropagator", "propagate_loop"]

#: Samples up to which a run leaves the BLAS threads as they are: its products are too
#: small for a threaded BLAS to split, and setting the limit costs about 40 us, as much
#: as such a run (the windows after the gaps of a record with values missing all over it
#: are runs of a few samples).
_SHORT = 256


class _Level:
    """Powers ``A^0 .. A^L`` of one level's matrix, in row-vector (transposed) form."""

    def __init__(self, A: np.ndarray, L: int) -> None:
        n = A.shape[0]
        Phi = np.empty((L + 1, n, n))
        Phi[0] = np.eye(n)
        for j in range(L):
            Phi[j + 1] = A @ Phi[j]
        self.L = L
        self.AT = np.ascontiguousarray(A.T)
        self.PhiT = np.ascontiguousarray(Phi.transpose(0, 2, 1))  # (A^j)^T
        # [ (A^0)^T (A^1)^T ... (A^(L-1))^T ] side by side: s @ stack = [A^j s]_j
        self.PhiT_stack = np.ascontiguousarray(Phi[:L].transpose(2, 0, 1).reshape(n, L * n))
        self.A_L = Phi[L]


class BlockPropagator:
    """Propagate the exactly discretised system by recursive blocks and evaluate outputs.

    Parameters
    ----------
    disc : Discretization
        Exact discrete-time matrices (:func:`myochain.discretization.discretize`).
    block : int
        Block length ``L`` at every level.
    chunk : int
        Samples processed together, so that the work arrays stay in cache.
    """

    def __init__(self, disc: Discretization, block: int = 16, chunk: int = 8192) -> None:
        if block < 2 or chunk < block:
            raise ValueError(f"need block >= 2 and chunk >= block, got {block}, {chunk}")
        self.disc = disc
        self.L = int(block)
        self.chunk = int(chunk)
        Ad = disc.Ad
        self._levels = [_Level(Ad, self.L)]
        size = self.chunk
        while size > self.L:  # levels needed for a chunk
            self._levels.append(_Level(self._levels[-1].A_L, self.L))
            size = -(-size // self.L)
        self._Bf = disc.Bd0 + Ad @ disc.Bd1 if disc.hold == "foh" else disc.Bd0

    def _chain(self, level: int, x0: np.ndarray, W: np.ndarray) -> np.ndarray:
        """Rows ``x[0..K]`` of ``x[k+1] = A_level x[k] + W[k]`` (W is K x n)."""
        lv = self._levels[level]
        K, n = W.shape
        L = lv.L
        if K <= L or level + 1 >= len(self._levels):
            X = np.empty((K + 1, n))
            X[0] = x0
            for k in range(K):
                np.matmul(X[k], lv.AT, out=X[k + 1])
                X[k + 1] += W[k]
            return X
        nb = -(-K // L)
        if K == nb * L and W.flags.c_contiguous:
            W3 = W.reshape(nb, L, n)  # W3[b, j] = W[b L + j], a view
        else:
            W3 = np.zeros((nb * L, n))
            W3[:K] = W
            W3 = W3.reshape(nb, L, n)
        P = np.empty((L + 1, nb, n))
        P[0] = 0.0
        for j in range(L):
            np.matmul(P[j], lv.AT, out=P[j + 1])
            P[j + 1] += W3[:, j]
        S = self._chain(level + 1, x0, P[L])  # block-start states, (nb + 1, n)
        X = np.empty((nb * L + 1, n))
        Xb = X[: nb * L].reshape(nb, L, n)  # a view: rows b L + j
        np.matmul(S[:nb], lv.PhiT_stack, out=Xb.reshape(nb, L * n))
        Xb += P[:L].transpose(1, 0, 2)
        X[nb * L] = S[nb]
        return X[: K + 1]

    def run(
        self,
        x0: np.ndarray,
        U: np.ndarray,
        *,
        C: np.ndarray | None = None,
        D: np.ndarray | None = None,
        out: np.ndarray | None = None,
        final: bool = False,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Outputs ``y[k] = C x[k] + D u[k]`` for ``k = 0..N-1`` (the states by default).

        Parameters
        ----------
        x0 : numpy.ndarray, shape (n,)
            Initial state ``x[0]``.
        U : numpy.ndarray, shape (m, N)
            Input samples.
        C, D : numpy.ndarray, optional
            Output matrices (p x n and p x m); the states (``C = I``, ``D = 0``) by
            default, written without a product.
        out : numpy.ndarray, shape (p, N), optional
            Where to write the outputs (any memory layout, e.g. rows of a larger array).
        final : bool
            Also return the state ``x[N]`` after the last sample (zero-order hold only).

        Returns
        -------
        numpy.ndarray, shape (p, N)
            ``out`` if given, else a Fortran-ordered array (time-major in memory); with
            ``final``, the tuple of it and ``x[N]`` (n,).
        """
        disc = self.disc
        n = disc.Ad.shape[0]
        m, N = U.shape
        states = C is None and D is None
        if C is None:
            C = np.eye(n)
        if D is None:
            D = np.zeros((C.shape[0], m))
        p = C.shape[0]
        if out is None:
            out_tm = np.empty((N, p))  # time-major
        else:
            if out.shape != (p, N):
                raise ValueError(f"out must have shape {(p, N)}, got {out.shape}")
            out_tm = out.T
        foh = disc.hold == "foh"
        Dx = D + C @ disc.Bd1 if foh else D
        CDT = None if states else np.ascontiguousarray(np.hstack([C, Dx]).T)  # (n + m, p)
        DT = np.ascontiguousarray(Dx.T) if foh else None  # states: x = xi + Bd1 u
        if final and foh:
            raise ValueError("final=True needs a zero-order hold")
        with single_thread_blas() if N > _SHORT else contextlib.nullcontext():
            last = self._run(x0, U, CDT, DT, out_tm)
        if final:
            return out_tm.T, disc.Ad @ last + self._Bf @ U[:, N - 1]
        return out_tm.T

    def _run(
        self,
        x0: np.ndarray,
        U: np.ndarray,
        CDT: np.ndarray | None,
        BxT: np.ndarray | None,
        out: np.ndarray,
    ) -> np.ndarray:
        """Fill ``out`` (N x p): ``[xi, u] @ CDT``, or the states ``xi (+ u @ BxT)``;
        returns the (shifted) state at the last sample."""
        disc = self.disc
        N = U.shape[1]
        foh = disc.hold == "foh"
        BfT = np.ascontiguousarray(self._Bf.T)
        xi = np.asarray(x0, dtype=float) - (disc.Bd1 @ U[:, 0] if foh else 0.0)
        k0 = 0
        while True:
            steps = min(self.chunk, N - 1 - k0)  # transitions in this chunk
            if steps <= 0:
                last = out[k0 : k0 + 1]
                self._emit(xi[None], U[:, k0 : k0 + 1].T, CDT, BxT, last)
                return xi
            Uc = U[:, k0 : k0 + steps].T
            X = self._chain(0, xi, Uc @ BfT)  # rows k0 .. k0+steps
            self._emit(X[:steps], Uc, CDT, BxT, out[k0 : k0 + steps])
            xi = X[steps].copy()
            k0 += steps

    @staticmethod
    def _emit(
        X: np.ndarray,
        Uc: np.ndarray,
        CDT: np.ndarray | None,
        BxT: np.ndarray | None,
        oc: np.ndarray,
    ) -> None:
        """Outputs of one chunk from the (shifted) states ``X`` and inputs ``Uc``, time-major."""
        if CDT is None:  # the states themselves
            if BxT is None:
                oc[...] = X
            else:
                oc[...] = X + Uc @ BxT
            return
        n = X.shape[1]
        if oc.flags.c_contiguous:
            np.matmul(X, CDT[:n], out=oc)
            oc += Uc @ CDT[n:]
        else:
            oc[...] = X @ CDT[:n] + Uc @ CDT[n:]


def propagate_loop(disc: Discretization, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Reference propagation by a plain loop over samples (slow; for checks).

    Parameters
    ----------
    disc : Discretization
        Exact discrete-time matrices.
    x0 : numpy.ndarray, shape (n,)
        Initial state.
    U : numpy.ndarray, shape (m, N)
        Input samples.

    Returns
    -------
    numpy.ndarray, shape (n, N)
        The states.
    """
    n = disc.Ad.shape[0]
    N = U.shape[1]
    W = disc.forcing(U)
    X = np.empty((n, N))
    X[:, 0] = x0
    for k in range(N - 1):
        X[:, k + 1] = disc.Ad @ X[:, k] + W[:, k]
    return X

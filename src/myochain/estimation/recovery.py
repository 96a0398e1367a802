"""The filter after a gap in closed form: the deviation from the steady state.

When the filter leaves a gap its covariance is ``P_ss + D0`` instead of the steady
``P_ss``. The exact time-varying filter from there equals the steady-state filter started
from the same mean plus a correction (the augmented, or diffuse, filter of de Jong 1991):
the steady filter's innovations are ``e~_j = Gamma_j delta + nu_j`` with
``Gamma_j = H Phi^j``, ``Phi = F (I - K H)``, ``nu`` white of covariance ``S`` and an
initial error ``delta ~ N(0, D0)``. With ``O_j = sum_{i<j} Gamma_i' S^-1 Gamma_i`` and
``s_j = sum_{i<j} Gamma_i' S^-1 e~_i``, ``M_j = (I + D0 O_j)^-1 D0``:

* predicted mean ``x_j = x~_j + Phi^j M_j s_j``, covariance ``P_ss + Phi^j M_j Phi^j'``;
* innovation ``e_j = e~_j - Gamma_j M_j s_j``, covariance ``S + Gamma_j M_j Gamma_j'``.

For the likelihood alone the window needs only sums: over ``T`` samples it is the steady
one of ``e~`` with ``sum e~' S^-1 e~`` reduced by ``s_T' M_T s_T`` and ``sum log det S``
increased by ``log det(I + D0 O_T)`` (the augmented likelihood).

A gap leaves a deviation ``D0`` that is positive semidefinite and, in floating point, of
low rank: with ``D0 = Z Z'`` (:func:`factor`), ``M_j = Z C_j Z'`` with
``C_j = (I + Z' O_j Z)^-1``, an ``r x r`` inverse of a matrix whose eigenvalues are at
least 1 (:class:`Plan`).

Everything is a batched product over the samples of the window, not a loop. The window ends at the first sample whose innovation
covariance equals the steady one to :data:`TOLERANCE` (whitened): from there the filter
continues with the steady gains from the exact mean.

A window's matrices depend on the model and on ``D0`` only, not on the data: runs of the
same model over the same gaps (a detection and its refinement, a filter and its
smoother) share them through a small cache (at most :data:`PLAN_CACHE_SIZE` plans and
:data:`PLAN_CACHE_BYTES` in all, the least recently used dropped first; keyed on the
exact bytes of the model and ``D0``).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .steady import cholesky_inverse

__all__ = [
    "TOLERANCE",
    "CHUNK",
    "PLAN_CACHE_SIZE",
    "PLAN_CACHE_BYTES",
    "RANK_TOLERANCE",
    "Plan",
    "Recovery",
    "factor",
    "spd_inverse",
    "powers",
    "row_powers",
]

#: Largest entry of ``L^-1 (S_j - S) L^-T`` (``S = L L'``) at which the window ends.
TOLERANCE = 1e-13
#: Samples processed together.
CHUNK = 256
#: Eigenvalues of a deviation, scaled to the variances it was formed from, below this are
#: rounding (:func:`factor`).
RANK_TOLERANCE = 1e-14
#: Window plans kept for runs of the same model over the same gaps.
PLAN_CACHE_SIZE = 8
#: Bytes the kept plans may take in all (their per-sample arrays).
PLAN_CACHE_BYTES = 64 * 2**20

_plans: OrderedDict[tuple, Plan] = OrderedDict()
_plans_lock = threading.Lock()


def powers(A: np.ndarray, count: int) -> np.ndarray:
    """Powers ``A^j`` for ``j`` from 0 to ``count - 1`` as a stack (count, n, n), by blocks of 16 products.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
    count : int

    Returns
    -------
    numpy.ndarray, shape (count, n, n)
    """
    n = A.shape[0]
    B = min(16, count)
    out = np.empty((count, n, n))
    out[0] = np.eye(n)
    for j in range(1, B):
        out[j] = out[j - 1] @ A
    done = B
    while done < count:  # A^(done + j) = A^j A^done
        m = min(done, count - done)
        out[done : done + m] = out[:m] @ (out[done - 1] @ A)
        done += m
    return out


def row_powers(
    R: np.ndarray,
    A: np.ndarray,
    count: int,
    left: bool = True,
    squares: list[np.ndarray] | None = None,
) -> np.ndarray:
    """Products ``R A^j`` (or ``A^j R`` with ``left=False``) for ``j`` from 0 to ``count - 1``, by doubling.

    ``2 log2(count)`` products: the stack filled so far, as one ``(filled r, n)`` matrix,
    is multiplied by ``A^filled``, which is then squared (one matrix product each, not a
    batch of small ones). ``A^j R`` is the transpose of ``R' (A')^j``.

    Parameters
    ----------
    R : numpy.ndarray, shape (r, n) (or (n, r) with ``left=False``)
    A : numpy.ndarray, shape (n, n)
    count : int
    left : bool
        ``R`` on the left of the powers.
    squares : list of numpy.ndarray, optional
        ``A^(2^i)`` for ``i = 0, 1, ..`` where already known (a doubling table); the
        squares beyond them are formed here.

    Returns
    -------
    numpy.ndarray, shape (count, r, n) (or (count, n, r), a transposed view, with
    ``left=False``)
    """
    if not left:
        sq = None if squares is None else [S.T for S in squares]
        return np.swapaxes(row_powers(np.ascontiguousarray(R.T), A.T, count, squares=sq), 1, 2)
    r, n = R.shape
    out = np.empty((count, r, n))
    out[0] = R
    flat = out.reshape(count * r, n)
    cur = A
    filled, i = 1, 0
    while filled < count:
        m = min(filled, count - filled)
        np.matmul(flat[: m * r], cur, out=flat[filled * r : (filled + m) * r])
        filled += m
        i += 1
        if filled < count:
            cur = squares[i] if squares is not None and i < len(squares) else cur @ cur
    return out


@dataclass
class Plan:
    """The data-independent part of one window: where it ends and its matrices.

    The correction is kept in the factored form ``M_j = Z C_j Z'``: with ``D0 = Z Z'``
    of rank ``r`` (positive semidefinite, as after a gap), ``C_j = (I + Z' O_j Z)^-1``
    is ``r x r`` and symmetric positive definite (eigenvalues in (0, 1]); otherwise
    ``Z = I`` and ``C_j = M_j``.

    Attributes
    ----------
    T : int
        Samples in the window (the steady state holds from sample ``T`` on, when
        ``converged``).
    converged : bool
        Whether the covariance is back at the steady state at sample ``T``.
    Z : numpy.ndarray, shape (n, r)
        The factor of ``D0``.
    GZ : numpy.ndarray, shape (T, p, r)
        ``H Phi^j Z`` (whitened, ``L^-1 H Phi^j`` with ``Z = I``, for the
        likelihood-only plans of :meth:`Recovery.plan_sums`).
    PZ, C : numpy.ndarray
        Per sample ``Phi^j Z`` (T, n, r) and ``C_j`` (T, r, r).
    Sj, Sji, logdet : numpy.ndarray
        Per sample ``S_j`` (T, p, p), ``S_j^-1`` (T, p, p) and ``log det S_j`` (T,)
        (empty for the likelihood-only plans).
    O : numpy.ndarray, shape (n, n)
        ``O_T`` (likelihood-only plans; empty otherwise).
    C_end, PZ_end : numpy.ndarray
        ``C_T`` (r, r) and ``Phi^T Z`` (n, r).
    window_gains : tuple of numpy.ndarray, or None
        Per sample predicted covariance ``Pp`` (T, n, n), gain ``Pp H' S_j^-1`` (T, n, p)
        and filtered covariance (T, n, n), once :meth:`Recovery.gains` has formed them.
    """

    T: int
    converged: bool
    Z: np.ndarray
    GZ: np.ndarray
    PZ: np.ndarray
    C: np.ndarray
    Sj: np.ndarray
    Sji: np.ndarray
    logdet: np.ndarray
    O: np.ndarray
    C_end: np.ndarray
    PZ_end: np.ndarray
    window_gains: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def nbytes(self) -> int:
        """Bytes of the per-sample arrays (with the covariances, once formed)."""
        arrays = (self.GZ, self.PZ, self.C, self.Sj, self.Sji, *(self.window_gains or ()))
        return sum(a.nbytes for a in arrays)

    @property
    def D_end(self) -> np.ndarray:
        """Deviation of the predicted covariance from the steady one at sample ``T``."""
        D = self.PZ_end @ self.C_end @ self.PZ_end.T
        return 0.5 * (D + D.T)


def spd_inverse(B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses and log-determinants of a stack of symmetric positive definite matrices.

    numpy's batched ``inv`` solves against the identity, at 4-20 microseconds per small
    matrix; here one batched Cholesky factor and the inverse of the triangular factors
    by substitution, vectorised over the stack (``r`` steps for ``r x r`` matrices).

    Parameters
    ----------
    B : numpy.ndarray, shape (T, r, r)

    Returns
    -------
    inverse : numpy.ndarray, shape (T, r, r)
    logdet : numpy.ndarray, shape (T,)

    Raises
    ------
    numpy.linalg.LinAlgError
        If a matrix is not positive definite.
    """
    L = np.linalg.cholesky(B)
    T, r, _ = L.shape
    diag = L[:, np.arange(r), np.arange(r)]
    d = 1.0 / diag
    X = np.zeros_like(L)  # L^-1, lower triangular, row by row
    for i in range(r):
        X[:, i, i] = d[:, i]
        if i:
            X[:, i, :i] = -np.einsum("tk,tkj->tj", L[:, i, :i], X[:, :i, :i]) * d[:, i, None]
    return np.swapaxes(X, 1, 2) @ X, 2.0 * np.log(diag).sum(axis=1)


def factor(D0: np.ndarray, P: np.ndarray) -> np.ndarray | None:
    """``Z`` with ``D0 = Z Z'`` to rounding (``n x r``), or None if ``D0`` is indefinite.

    ``D0`` is the difference of two covariances, ``P + D0`` and ``P``, so its entries are
    known to the rounding of those, not to their own: the eigenvalues of ``D0`` scaled by
    the diagonal of ``P + D0`` below :data:`RANK_TOLERANCE` are rounding, and their
    directions are left out. A deviation left by a gap is positive semidefinite and, in
    floating point, of low rank (a 50 ms gap in one marker of the joint model: 7-9 of its
    14 or 18 states).

    Parameters
    ----------
    D0 : numpy.ndarray, shape (n, n)
        The deviation.
    P : numpy.ndarray, shape (n, n)
        The steady covariance it deviates from.

    Returns
    -------
    numpy.ndarray, shape (n, r), or None
    """
    D = 0.5 * (D0 + D0.T)
    v = np.diag(P) + np.diag(D)
    pos = v > 0.0
    if not pos.any() or np.any(D[~pos] != 0.0):
        return None
    s = np.zeros_like(v)
    s[pos] = 1.0 / np.sqrt(v[pos])
    w, U = np.linalg.eigh(s[:, None] * D * s[None, :])
    if w[0] < -RANK_TOLERANCE:
        return None
    keep = w > RANK_TOLERANCE
    root = np.zeros_like(v)
    root[pos] = np.sqrt(v[pos])
    return root[:, None] * U[:, keep] * np.sqrt(w[keep])


class Recovery:
    """Closed-form filter over a fully observed stretch that starts off the steady state.

    Parameters
    ----------
    F, H : numpy.ndarray
        Model matrices (balanced).
    P, K, S : numpy.ndarray
        Steady predicted covariance, gain and innovation covariance.
    base : numpy.ndarray, optional
        ``Phi^0 .. Phi^CHUNK`` (:func:`powers`), if already computed.
    lazy : bool
        Compute those powers only when :meth:`plan` needs them.
    Li : numpy.ndarray, optional
        ``L^-1`` of ``S = L L'``, if already computed (:func:`.steady.cholesky_inverse`).
    """

    @property
    def base(self) -> np.ndarray:
        """``Phi^0 .. Phi^CHUNK``."""
        if self._base is None:
            self._base = powers(self.Phi, CHUNK + 1)
        return self._base

    def __init__(
        self,
        F: np.ndarray,
        H: np.ndarray,
        P: np.ndarray,
        K: np.ndarray,
        S: np.ndarray,
        base: np.ndarray | None = None,
        lazy: bool = False,
        Li: np.ndarray | None = None,
    ) -> None:
        n = F.shape[0]
        self.H, self.P, self.S = H, P, S
        self.Phi = F @ (np.eye(n) - K @ H)
        self._base = base
        if base is None and not lazy:
            self._base = powers(self.Phi, CHUNK + 1)
        self.Li = cholesky_inverse(S)[0] if Li is None else Li  # S^-1 = Li' Li
        self.Si = self.Li.T @ self.Li
        self._key = (F.tobytes(), H.tobytes(), P.tobytes(), K.tobytes(), S.tobytes(), F.shape)

    def _converged(self, Sj: np.ndarray) -> np.ndarray:
        W = self.Li @ (Sj - self.S) @ self.Li.T
        return np.abs(W).reshape(W.shape[0], -1).max(axis=1) <= TOLERANCE

    def plan(self, D0: np.ndarray, limit: int) -> Plan:
        """Find where the window starting with deviation ``D0`` ends (at most ``limit``).

        The same model, ``D0`` and ``limit`` give the same plan: it is kept for the next
        run (module notes); treat its arrays as read-only.

        Parameters
        ----------
        D0 : numpy.ndarray, shape (n, n)
            Deviation of the predicted covariance from the steady one at the start.
        limit : int
            Samples available (the fully observed stretch).

        Returns
        -------
        Plan
        """
        key = (self._key, np.ascontiguousarray(D0).tobytes(), int(limit))
        with _plans_lock:
            plan = _plans.get(key)
            if plan is not None:
                _plans.move_to_end(key)
                return plan
        plan = self._plan(D0, limit)
        if 3 * plan.nbytes <= PLAN_CACHE_BYTES:  # room for its covariances, formed later
            with _plans_lock:
                _plans[key] = plan
                while len(_plans) > PLAN_CACHE_SIZE or (
                    len(_plans) > 1 and sum(p.nbytes for p in _plans.values()) > PLAN_CACHE_BYTES
                ):
                    _plans.popitem(last=False)
        return plan

    def gains(self, plan: Plan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-sample predicted covariance ``Pp`` (T, n, n), gain ``Pp H' S_j^-1``
        (T, n, p) and filtered covariance (T, n, n) of a window, formed once per plan.

        Parameters
        ----------
        plan : Plan
            From :meth:`plan`.

        Returns
        -------
        tuple of numpy.ndarray
        """
        if plan.window_gains is None:
            PZ, Sj = plan.PZ, plan.Sj
            Pp = self.P + PZ @ plan.C @ np.swapaxes(PZ, 1, 2)
            Pp = 0.5 * (Pp + np.swapaxes(Pp, 1, 2))
            Kj = np.swapaxes(self.H @ Pp, 1, 2) @ plan.Sji
            Pf = Pp - Kj @ Sj @ np.swapaxes(Kj, 1, 2)
            plan.window_gains = (Pp, Kj, 0.5 * (Pf + np.swapaxes(Pf, 1, 2)))
        return plan.window_gains

    def _plan(self, D0: np.ndarray, limit: int) -> Plan:
        n = D0.shape[0]
        Z = factor(D0, self.P)
        low_rank = Z is not None
        if not low_rank:  # indefinite (a start from a prior below the steady one)
            Z = np.eye(n)
        r = Z.shape[1]
        I_n, I_r = np.eye(n), np.eye(r)
        B = I_r.copy() if low_rank else np.zeros((n, n))  # I + Z' O_T Z, or O_T
        jZ = Z  # Phi^T Z
        T = 0
        gzs, pzs, cs, sjs = [], [], [], []
        while T < limit:
            L = min(CHUNK, limit - T)
            PZ = self.base[:L] @ jZ
            GZ = self.H @ PZ
            A = np.swapaxes(GZ, 1, 2) @ (self.Si @ GZ)
            Bj = np.empty((L + 1, r, r))  # B at samples T .. T + L
            Bj[0] = B
            np.cumsum(A, axis=0, out=Bj[1:])
            Bj[1:] += B
            if low_rank:  # C_j = (I + Z' O_j Z)^-1
                Cj = spd_inverse(Bj)[0]
            else:  # M_j = (I + D0 O_j)^-1 D0, with B = O_j
                Cj = np.linalg.solve(I_n + D0 @ Bj, np.broadcast_to(D0, (L + 1, n, n)))
            C = Cj[:L]
            Sj = self.S + GZ @ C @ np.swapaxes(GZ, 1, 2)
            conv = self._converged(Sj)
            stop = int(np.argmax(conv)) if conv.any() else L
            gzs.append(GZ[:stop])
            pzs.append(PZ[:stop])
            cs.append(C[:stop])
            sjs.append(Sj[:stop])
            T += stop
            if stop < L:
                return self._finish(T, True, Z, gzs, pzs, cs, sjs, Cj[stop], PZ[stop])
            B = Bj[L]
            jZ = self.base[L] @ jZ
        return self._finish(T, False, Z, gzs, pzs, cs, sjs, Cj[L], jZ)

    def _finish(
        self,
        T: int,
        converged: bool,
        Z: np.ndarray,
        gzs: list[np.ndarray],
        pzs: list[np.ndarray],
        cs: list[np.ndarray],
        sjs: list[np.ndarray],
        C_end: np.ndarray,
        PZ_end: np.ndarray,
    ) -> Plan:
        cat = np.concatenate
        Sj = cat(sjs)
        Sji, logdet = spd_inverse(Sj)
        empty = np.empty((0, 0))
        return Plan(
            T, converged, Z, cat(gzs), cat(pzs), cat(cs), Sj, Sji, logdet, empty, C_end, PZ_end
        )

    def sums(self, plan: Plan, et: np.ndarray) -> np.ndarray:
        """Per-sample ``Z' s_j`` (exclusive prefix sums, (T + 1, r)) of
        ``Z' Gamma_j' S^-1 e~_j``.

        Parameters
        ----------
        plan : Plan
        et : numpy.ndarray, shape (p, T)
            Innovations of the steady filter over the window.

        Returns
        -------
        numpy.ndarray, shape (T + 1, r)
        """
        b = np.einsum("tpr,pt->tr", self.Si @ plan.GZ, et)
        out = np.zeros((plan.T + 1, b.shape[1]))
        np.cumsum(b, axis=0, out=out[1:])
        return out

    def plan_sums(self, D0: np.ndarray, limit: int, tolerance: float = TOLERANCE) -> Plan:
        """:meth:`plan` for the likelihood only: the sums ``O_T`` by doubling the window.

        The window is tried at 256, 512, 1024, ... samples (at most ``limit``) and ends at
        the first length where the covariance is back at the steady state.

        Parameters
        ----------
        D0 : numpy.ndarray, shape (n, n)
            Deviation at the start.
        limit : int
            Samples available.
        tolerance : float
            Largest entry of the whitened deviation of the innovation covariance left.

        Returns
        -------
        Plan
            With ``Z = I``: ``GZ`` holds the whitened ``L^-1 H Phi^j`` (``S = L L'``),
            ``C_end`` is ``M_T``; no other per-sample arrays (empty).
        """
        n = D0.shape[0]
        I = np.eye(n)
        LH = self.Li @ self.H
        Gw = np.empty((max(1, limit), LH.shape[0], n))
        T = min(limit, CHUNK)
        Gw[:T] = row_powers(LH, self.Phi, T)
        flat = Gw[:T].reshape(-1, n)
        O = flat.T @ flat
        cur = np.linalg.matrix_power(self.Phi, T)  # Phi^T
        while True:
            M_end = np.linalg.solve(I + D0 @ O, D0)
            V = LH @ cur
            converged = bool(np.abs(V @ M_end @ V.T).max() <= tolerance)
            if converged or T >= limit:
                break
            m = min(T, limit - T)
            np.matmul(Gw[:m], cur, out=Gw[T : T + m])
            flat = Gw[T : T + m].reshape(-1, n)
            O = O + flat.T @ flat
            cur = (cur @ cur) if m == T else np.linalg.matrix_power(self.Phi, m) @ cur
            T += m
        e3, e2 = np.empty((0, n, n)), np.empty((0, LH.shape[0], LH.shape[0]))
        return Plan(T, converged, np.eye(n), Gw[:T], e3, e3, e2, e2, np.empty(0), O, M_end, cur)

    def total(self, plan: Plan, ew: np.ndarray) -> np.ndarray:
        """``s_T``, the sum of ``Gamma_j' S^-1 e~_j`` over the window of :meth:`plan_sums`.

        Parameters
        ----------
        plan : Plan
            From :meth:`plan_sums` (whitened ``GZ``).
        ew : numpy.ndarray, shape (p, T)
            Whitened steady innovations ``L^-1 e~`` over the window.

        Returns
        -------
        numpy.ndarray, shape (n,)
        """
        T, p, n = plan.GZ.shape
        return plan.GZ.reshape(T * p, n).T @ ew.T.reshape(T * p)

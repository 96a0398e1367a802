"""Kalman filter and RTS smoother: steady-state gains wherever the covariance allows.

The covariances of a linear-Gaussian filter do not depend on the data, only on which
measurements are missing. On every stretch where the filter's covariance is the steady
state (:mod:`.steady`) the filter and the smoother are linear time-invariant recursions,
run by :class:`myochain.recursion.BlockPropagator` (the plain loop's rounding,
vectorised): the fast path. The exact time-varying recursion runs only where the
covariance differs from the steady one:

* at the start, when the prior covariance is not the steady one (a sample-by-sample loop
  until the covariance agrees with the steady state to :data:`START_TOLERANCE`);
* inside a gap (any sample with a missing measurement row: one marker of five, or all):
  the loop, with the missing rows dropped from the update (for runs that keep only the
  innovations and the likelihood, a tight form of it that also carries on across gaps
  closer than :data:`_LOOP_HANDOVER` samples: dropouts everywhere);
* after a gap, until the innovation covariance is back at the steady one to rounding: the
  closed form of :mod:`.recovery` (batched products; the same numbers as the loop);
* before a gap and at the end of the record, the smoother's covariance (its gain is the
  steady one there, so its means stay on the fast path).

:func:`exact_smoother` runs the loop on every sample: the reference, and the path for a
process covariance that changes from interval to interval.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from .._blas import single_thread_blas
from ..discretization import Discretization
from ..errors import ParameterError
from ..recursion import BlockPropagator
from .missing import MAX_ENTRIES, MAX_WORK, Cluster, GapFit
from .model import LinearGaussianModel
from .recovery import Recovery, row_powers
from .result import DecayWindow, StateEstimate, Window
from .steady import (
    PINV_RCOND,
    SteadyState,
    cholesky_inverse,
    joseph_update,
    smoother_gain,
    steady_state,
)

__all__ = [
    "Measurements",
    "kalman_filter",
    "rts_smoother",
    "smooth",
    "exact_smoother",
    "perturbation_response",
    "START_TOLERANCE",
]

#: A start covariance within this relative distance (per entry, against the product of
#: the steady standard deviations) of the steady state is set to it.
START_TOLERANCE = 1e-12
#: The exact start loop hands over to the closed form of :mod:`.recovery` once the
#: covariance is within this many steady-state scales of the steady covariance (the
#: diffuse part of the prior is gone: what is left decays like the recovery after a gap).
START_HANDOVER = 1.0
_LOG2PI = float(np.log(2 * np.pi))
#: Samples per block of the smoothed covariance's transient in closed form.
_TRANSIENT_BLOCK = 256
#: Samples per chunk of :func:`perturbation_response`'s time-varying products.
_RESPONSE_CHUNK = 1024


def _close(P: np.ndarray, P_ref: np.ndarray, scale: np.ndarray) -> bool:
    if abs(P[0, 0] - P_ref[0, 0]) > START_TOLERANCE * scale[0, 0]:
        return False  # a cheap test that fails during transients
    return bool(np.all(np.abs(P - P_ref) <= START_TOLERANCE * scale))


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in ``mask``."""
    d = np.diff(np.concatenate([[False], mask, [False]]).astype(np.int8))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


#: Likelihood runs: across gaps closer than this many samples the exact filter stays in
#: :meth:`_Forward.close_gaps`'s tight loop; a longer complete stretch goes back to the
#: closed form after a gap (:meth:`_Forward.recover`), whose set-up costs about as much as
#: this many samples of the loop.
_LOOP_HANDOVER = 16
#: The tight loop symmetrises the predicted covariance every this many samples (the
#: asymmetry the short-form update leaves is at rounding level; the factorisation reads
#: one triangle).
_SYMMETRISE = 16
#: Samples of the tight loop whose likelihood terms are held before they are summed.
_LOOP_BLOCK = 4096

#: Samples of a steady stretch filtered at once (:meth:`_Forward.steady_stretch`); shorter
#: records are one piece.
_STRETCH_PIECE = 262144


class Measurements:
    """Measurements prepared once for many filter runs of one record.

    The pattern of the missing values (which samples have a gap, which values are
    missing) and the filled copy the steady pass runs over (:mod:`.missing`) depend on the
    data only; a fit that filters the same record hundreds of times (maximum likelihood)
    prepares them once and hands this object to :func:`kalman_filter` as ``Y``.

    Parameters
    ----------
    Y : array_like, shape (p, N)
        Measurements; NaN marks a missing value (any subset of rows at any sample). A
        single row may be given as shape (N,). Copied.

    Attributes
    ----------
    Y : numpy.ndarray, shape (p, N)
        The measurements (read-only).
    observed : numpy.ndarray of bool, shape (p, N)
        Which values are there.
    """

    def __init__(self, Y: object) -> None:
        Y = np.array(Y, dtype=float)
        if Y.ndim == 1:
            Y = Y[None, :]
        if Y.ndim != 2:
            raise ParameterError(
                f"Y must have shape (p, N) (measurements x samples), got {Y.shape}"
            )
        if np.isinf(Y).any():
            raise ParameterError("Y must not contain infinities (NaN marks a missing value)")
        if Y.shape[1] < 1:
            raise ParameterError("Y must have at least one sample")
        Y.setflags(write=False)
        self.Y = Y
        obs = ~np.isnan(Y)
        obs.setflags(write=False)
        self.observed = obs
        #: Samples with every row observed.
        self.full = obs.all(axis=0)
        filled = Y.T.copy()  # time-major, as the propagator reads it
        _fill(filled, obs)
        #: The measurements with each missing value filled, time-major (N, p).
        self.filled = filled
        self.full_idx = np.flatnonzero(self.full)
        self.nonfull = np.flatnonzero(~self.full)
        #: Start and end (exclusive) of each run of samples with a missing value.
        self.gap_starts, self.gap_ends = _runs(~self.full)
        #: ``(sample, row)`` of every missing value, by sample.
        self.missing = np.argwhere(~obs.T)
        self._clusters: dict[tuple[int, int], tuple[list[Cluster], int]] = {}
        self._patterns: tuple[np.ndarray, list[np.ndarray], np.ndarray] | None = None

    def patterns(self) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
        """Which rows each sample observes, and where the gaps end for the tight loop.

        Returns
        -------
        tuple
            ``(pattern, rows, resume)``: the index into ``rows`` of each sample's pattern
            (N,), the observed rows of each pattern, and for each sample the first sample
            from it on that begins :data:`_LOOP_HANDOVER` complete samples (N when none
            does), where :meth:`_Forward.close_gaps` hands over.
        """
        if self._patterns is None:
            obs = self.observed
            p, N = obs.shape
            code = (obs.astype(np.int64) << np.arange(p)[:, None]).sum(axis=0)
            keys, pattern = np.unique(code, return_inverse=True)
            rows = [np.flatnonzero((int(c) >> np.arange(p)) & 1) for c in keys]
            # complete samples ahead: distance to the next sample with a missing value
            nxt = np.full(N + 1, N)
            nxt[self.nonfull] = self.nonfull
            nxt = np.minimum.accumulate(nxt[::-1])[::-1][:N]
            starts = np.full(N + 1, N)
            long = np.flatnonzero(nxt - np.arange(N) >= _LOOP_HANDOVER)
            starts[long] = long
            resume = np.minimum.accumulate(starts[::-1])[::-1][:N]
            self._patterns = (pattern.astype(np.intp), rows, resume)
        return self._patterns

    def clusters(self, k0: int, horizon: int) -> tuple[list[Cluster], int]:
        """The gaps from sample ``k0`` on, grouped into clusters closer than ``horizon``
        samples (the reach of a shift's signature, :attr:`.missing.GapFit.horizon`), up
        to the first cluster too costly to regress, and the sample where that one starts
        (N when none is). Kept for the next run with the same horizon.

        Parameters
        ----------
        k0 : int
            First sample.
        horizon : int
            Samples after which a signature has decayed.

        Returns
        -------
        tuple
            ``([Cluster, ...], sample)``.
        """
        key = (k0, horizon)
        if key not in self._clusters:
            self._clusters[key] = self._group(k0, horizon)
        return self._clusters[key]

    def _group(self, k0: int, horizon: int) -> tuple[list[Cluster], int]:
        starts, ends = self.gap_starts, self.gap_ends
        p, N = self.Y.shape
        i = int(np.searchsorted(ends, k0, side="right"))
        out: list[Cluster] = []
        while i < starts.size:
            g0, E = max(int(starts[i]), k0), int(ends[i])
            i += 1
            while i < starts.size and starts[i] - E < horizon:
                E = int(ends[i])
                i += 1
            sel = slice(*np.searchsorted(self.missing[:, 0], [g0, E]))
            miss = self.missing[sel]
            k, L = miss.shape[0], E - g0
            if k * L * p > MAX_ENTRIES or k * k * L * p > MAX_WORK:
                return out, g0
            out.append(Cluster(g0, E, miss))
        return out, N


def _inputs(model: LinearGaussianModel, Y: object, U: object) -> tuple[Measurements, np.ndarray]:
    p, m = model.n_outputs, model.n_inputs
    if not isinstance(Y, Measurements):
        if np.ndim(Y) == 1 and p != 1:
            raise ParameterError(
                f"Y must have shape ({p}, N) (measurements x samples), got {np.shape(Y)}"
            )
        Y = Measurements(Y)
    if Y.Y.shape[0] != p:
        raise ParameterError(
            f"Y must have shape ({p}, N) (measurements x samples), got {Y.Y.shape}"
        )
    N = Y.Y.shape[1]
    if U is None:
        U = np.zeros((m, N))
    else:
        if m == 0:
            raise ParameterError("U was given but the model has no input matrix G")
        U = np.asarray(U, dtype=float)
        if U.ndim == 1 and m == 1:
            U = U[None, :]
        if U.shape != (m, N):
            raise ParameterError(f"U must have shape ({m}, {N}) (inputs x samples), got {U.shape}")
        if not np.all(np.isfinite(U)):
            raise ParameterError("U must be finite")
    return Y, U


def _fill(YT: np.ndarray, obs: np.ndarray) -> None:
    """Replace each missing value of the time-major ``YT`` (N, p) in place by linear
    interpolation within its row (the nearest value before the first and after the last
    observed one; 0 in a row with none). Any fill is exact (:mod:`.missing`); a smooth
    one keeps the steady pass's innovations, and the shifts fitted, small."""
    if obs.all():
        return
    N = YT.shape[0]
    for i in np.flatnonzero(~obs.all(axis=1)):
        if not obs[i].any():
            YT[:, i] = 0.0
            continue
        starts, ends = _runs(~obs[i])
        col = YT[:, i]
        for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
            lo = col[a - 1] if a > 0 else col[b]
            hi = col[b] if b < N else lo
            col[a:b] = lo + (hi - lo) * (np.arange(1, b - a + 1) / (b - a + 1))


class _Forward:
    """One forward pass in balanced coordinates (see the module notes)."""

    def __init__(
        self,
        b: LinearGaussianModel,
        ss: SteadyState,
        data: Measurements,
        U: np.ndarray,
        *,
        keep_predicted: bool,
        keep_filtered: bool,
        whiten: bool,
        count_from: int,
        likelihood_only: bool,
        covariances: bool = True,
    ) -> None:
        self.b, self.ss = b, ss
        self.data = data
        Y = data.Y
        self.Y, self.U = Y, U
        n, p, m = b.n_states, b.n_outputs, b.n_inputs
        N = Y.shape[1]
        self.n, self.p, self.m, self.N = n, p, m, N
        self.G = b.G if b.G is not None else np.zeros((n, 0))
        self.obs = data.observed
        self.full = data.full
        self.count_from = count_from
        self.likelihood_only = likelihood_only
        #: keep the per-sample covariances of the windows
        self.keep_cov = covariances and not likelihood_only
        self.xp = np.empty((n, N)) if keep_predicted else None
        self.xf = np.empty((n, N)) if keep_filtered else None
        self.e = np.full((p, N), np.nan)
        self.w = np.zeros((p, N)) if whiten else None
        self.quad = self.logdet = 0.0
        self.n_obs = 0
        self.windows: list[tuple[int, int]] = []
        self.cov_p: list[Window] = []
        self.cov_f: list[Window] = []
        #: per window: the gains (T, n, p) and the innovation precisions (T, p, p), zero
        #: on the missing rows (for the smoother)
        self.gain_k: list[Window] = []
        self.prec_s: list[Window] = []
        self._piece_p: list[np.ndarray] = []
        self._piece_f: list[np.ndarray] = []
        self._piece_k: list[np.ndarray] = []
        self._piece_s: list[np.ndarray] = []
        self._piece_start = -1
        self._patterns: dict[bytes, tuple] = {}
        self.Li, self.logdetS = cholesky_inverse(ss.S)  # S^-1 = Li' Li
        self.Si = self.Li.T @ self.Li
        UYT = np.empty((N, m + p))  # time-major: contiguous chunks for the propagator
        UYT[:, :m] = U.T
        UYT[:, m:] = data.filled
        self.UY = UYT.T
        K, F, H = ss.K, b.F, b.H
        IKH = np.eye(n) - K @ H
        self.prop = BlockPropagator(
            Discretization(1.0, "zoh", F @ IKH, np.hstack([self.G, F @ K]), np.zeros((n, m + p)))
        )
        self.C = np.vstack([-H, np.eye(n)])
        self.D = np.vstack([np.hstack([np.zeros((p, m)), np.eye(p)]), np.zeros((n, m + p))])
        self.recovery: Recovery | None = None
        self.gapfit: GapFit | None = None
        self.FT = np.ascontiguousarray(F.T)
        self._I = np.eye(n)
        self._GU: np.ndarray | None = None
        self._plans: list[tuple] | None = None
        #: Only the innovations and the likelihood (whitened or not) are kept: gaps go
        #: through :meth:`close_gaps`.
        self.lean = not self.keep_cov and self.xp is None and self.xf is None

    # -- window bookkeeping ------------------------------------------------------------
    def _open(self, k: int) -> None:
        if self._piece_start < 0:
            self._piece_start = k

    def _close_window(self, k: int) -> None:
        if self._piece_start < 0:
            return
        a = self._piece_start
        self.windows.append((a, k))
        if self.keep_cov:
            cat = np.concatenate
            self.cov_p.append(Window(a, k, cat(self._piece_p)))
            self.cov_f.append(Window(a, k, cat(self._piece_f)))
            self.gain_k.append(Window(a, k, cat(self._piece_k)))
            self.prec_s.append(Window(a, k, cat(self._piece_s)))
        self._piece_p, self._piece_f, self._piece_k, self._piece_s = [], [], [], []
        self._piece_start = -1

    # -- the pieces --------------------------------------------------------------------
    def _lti(
        self, k0: int, k1: int, x: np.ndarray, need_x: bool, final: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Steady filter on [k0, k1) from the predicted mean x: innovations, predicted
        means (when ``need_x``) and the next predicted mean (when ``final``)."""
        rows = self.p + (self.n if need_x else 0)
        C, D = self.C[:rows], self.D[:rows]
        if final:
            out, x_next = self.prop.run(x, self.UY[:, k0:k1], C=C, D=D, final=True)
        else:
            out, x_next = self.prop.run(x, self.UY[:, k0:k1], C=C, D=D), None
        return out[: self.p], (out[self.p :] if need_x else None), x_next

    def _count(self, k0: int, k1: int, e: np.ndarray, we: np.ndarray) -> None:
        """Add the steady-gain samples [k0, k1) to the likelihood sums."""
        c0 = max(k0, self.count_from)
        if c0 < k1:
            self.quad += float(np.einsum("ik,ik->", e[:, c0 - k0 :], we[:, c0 - k0 :]))
            self.logdet += (k1 - c0) * self.logdetS
            self.n_obs += (k1 - c0) * self.p

    def steady_stretch(self, k0: int, k1: int, x: np.ndarray, last: bool) -> np.ndarray | None:
        """Steady filter on [k0, k1) from the predicted mean x; next predicted mean.

        In pieces of :data:`_STRETCH_PIECE` samples: the propagator's outputs (innovations
        and predicted means, 19 rows for the muscle's joint model) exist for one piece at
        a time, not for the whole stretch."""
        for c0 in range(k0, k1, _STRETCH_PIECE):
            c1 = min(k1, c0 + _STRETCH_PIECE)
            x = self._steady_piece(c0, c1, x, last and c1 == k1)
        return x

    def _steady_piece(self, k0: int, k1: int, x: np.ndarray, last: bool) -> np.ndarray | None:
        """One piece of :meth:`steady_stretch`."""
        need_x = self.xp is not None or self.xf is not None
        e, xp, x_next = self._lti(k0, k1, x, need_x, final=not last)
        self.e[:, k0:k1] = e
        if self.w is not None:  # S^-1 e straight into the whitened innovations
            we = self.w[:, k0:k1]
            np.matmul(self.Si, e, out=we)
        else:
            we = self.Si @ e
        self._count(k0, k1, e, we)
        if xp is not None:
            if self.xp is not None:
                self.xp[:, k0:k1] = xp
            if self.xf is not None:  # xp + K e, formed in place (no (n, N) temporaries)
                xf = self.xf[:, k0:k1]
                np.matmul(self.ss.K, e, out=xf)
                xf += xp
        return x_next

    def loop_step(
        self, k: int, x: np.ndarray, P: np.ndarray, joseph: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """One exact time-varying step at sample k; next predicted mean and covariance.

        The update drops the missing rows; it is in Joseph form for a start that has to
        settle onto the (polished) steady state, in the short form ``P - K H P`` in gaps.
        """
        b = self.b
        self._open(k)
        if self.xp is not None:
            self.xp[:, k] = x
        ok = self.obs[:, k]
        Pp = P
        if self.keep_cov:
            Kpad = np.zeros((self.n, self.p))
            Spad = np.zeros((self.p, self.p))
            self._piece_k.append(Kpad[None])
            self._piece_s.append(Spad[None])
        if ok.any():
            key = ok.tobytes()
            if key not in self._patterns:
                idx = np.flatnonzero(ok)
                Hk = b.H[idx]
                block = np.ix_(idx, idx)
                self._patterns[key] = (idx, Hk, np.ascontiguousarray(Hk.T), b.R[block], block)
            idx, Hk, HkT, Rk, block = self._patterns[key]
            if idx.size == 1:  # one measurement: scalars, no linear algebra calls
                h, r = Hk[0], float(Rk[0, 0])
                Ph = P @ h
                S = float(h @ Ph) + r
                K = Ph / S
                if joseph:
                    IKH = self._I - np.outer(K, h)
                    P = IKH @ P @ IKH.T + (r * K)[:, None] * K[None, :]
                else:
                    P = P - K[:, None] * Ph[None, :]
                e = float(self.Y[idx[0], k] - h @ x)
                x = x + K * e
                self.e[idx[0], k] = e
                if self.keep_cov:
                    Kpad[:, idx[0]] = K
                    Spad[idx[0], idx[0]] = 1.0 / S
                if self.w is not None:
                    self.w[idx[0], k] = e / S
                if k >= self.count_from:
                    self.quad += e * e / S
                    self.logdet += float(np.log(S))
                    self.n_obs += 1
            else:
                if joseph:
                    P, K, S = joseph_update(P, Hk, Rk)
                    Li, logdetS = cholesky_inverse(S)  # S^-1 = Li' Li
                    Si = Li.T @ Li
                else:
                    HP = Hk @ P
                    S = HP @ HkT + Rk
                    Li, logdetS = cholesky_inverse(S)
                    Si = Li.T @ Li
                    K = HP.T @ Si
                    P = P - K @ HP
                e = self.Y[idx, k] - Hk @ x
                x = x + K @ e
                self.e[idx, k] = e
                if self.keep_cov:
                    Kpad[:, idx] = K
                    Spad[block] = Si
                we = Si @ e
                if self.w is not None:
                    self.w[idx, k] = we
                if k >= self.count_from:
                    self.quad += float(e @ we)
                    self.logdet += logdetS
                    self.n_obs += idx.size
        if self.xf is not None:
            self.xf[:, k] = x
        if self.keep_cov:
            self._piece_p.append(Pp[None])
            self._piece_f.append(P[None])
        x = b.F @ x + self.G @ self.U[:, k]
        P = b.F @ P @ self.FT + b.Q
        return x, 0.5 * (P + P.T)

    def close_gaps(
        self, k0: int, x: np.ndarray, P: np.ndarray
    ) -> tuple[int, np.ndarray, np.ndarray]:
        """The exact time-varying filter from sample ``k0`` (a gap; predicted mean ``x``
        and covariance ``P``) until a complete stretch of at least
        :data:`_LOOP_HANDOVER` samples begins, or the record ends; returns that sample and
        the predicted mean and covariance there. For runs that keep only the innovations
        (whitened or not) and the likelihood (:attr:`lean`).

        The recursion of :meth:`loop_step` (update ``P - K H P`` without the missing
        rows), with the per-sample work cut to the products these runs need and the
        likelihood summed at the end: on records with missing values everywhere
        (dropouts) the gaps are too close for the closed form between them to pay.
        """
        b = self.b
        F, FT, Q = b.F, self.FT, b.Q
        pattern, rows, resume = self.data.patterns()
        if self._plans is None:  # per pattern: H, H' and R of the observed rows
            self._plans = [
                (idx, b.H[idx], np.ascontiguousarray(b.H[idx].T), b.R[np.ix_(idx, idx)])
                for idx in rows
            ]
            if self.m:
                self._GU = self.G @ self.U  # the inputs' effect on the state, every sample
        plans, GU = self._plans, self._GU
        Y, e_out, w_out = self.Y, self.e, self.w
        potrf, potrs = lapack.dpotrf, lapack.dpotrs
        self._open(k0)
        k, p = k0, self.p
        stop = int(resume[k0])
        # per sample: the innovation, S^-1 e and the Cholesky factor's diagonal, summed
        # into the likelihood a block at a time
        B = min(stop - k0, _LOOP_BLOCK)
        ev = np.zeros((2, B, p))
        diag = np.ones((B, p))
        j = 0
        while k < stop:
            idx, Hk, HkT, Rk = plans[pattern[k]]
            if idx.size:
                PH = P @ HkT
                c, info = potrf(Hk @ PH + Rk, lower=1, clean=0)
                if info != 0:
                    raise np.linalg.LinAlgError("innovation covariance not positive definite")
                e = Y[idx, k] - Hk @ x
                v, _ = potrs(c, e, lower=1)
                M, _ = potrs(c, PH.T, lower=1)  # S^-1 H P
                x = F @ (x + PH @ v)
                P = F @ (P - PH @ M) @ FT + Q
                e_out[idx, k] = e
                if w_out is not None:
                    w_out[idx, k] = v
                if k >= self.count_from:
                    ev[0, j, : idx.size] = e
                    ev[1, j, : idx.size] = v
                    diag[j, : idx.size] = c.diagonal()
                    self.n_obs += idx.size
            else:
                x = F @ x
                P = F @ P @ FT + Q
            if GU is not None:
                x = x + GU[:, k]
            k += 1
            j += 1
            if not k % _SYMMETRISE:
                P = 0.5 * (P + P.T)
            if j == B or k == stop:  # the block's share of the likelihood
                self.quad += float(np.einsum("ij,ij->", ev[0, :j], ev[1, :j]))
                self.logdet += 2.0 * float(np.log(diag[:j]).sum())
                ev[:] = 0.0
                diag[:] = 1.0
                j = 0
        return k, x, 0.5 * (P + P.T)

    def start_window(
        self, x: np.ndarray, P: np.ndarray, scale: np.ndarray
    ) -> tuple[int, np.ndarray, np.ndarray | None]:
        """The exact filter from a non-steady prior at sample 0 until its covariance is
        near the steady one; returns the sample reached, the predicted mean and the
        remaining covariance deviation (None: steady within :data:`START_TOLERANCE`).

        A tight loop for the common case of one fully observed measurement row (the
        kinematics of a marker); other samples go through :meth:`loop_step`. Once the
        deviation is below :data:`START_HANDOVER` steady-state scales the rest of the
        transient is left to the closed form of :meth:`recover`, as after a gap (the
        loop costs tens of microseconds a sample; the transient of a stiff or slow model
        lasts thousands of samples).
        """
        b, ss, N = self.b, self.ss, self.N
        F, FT, Q, I = b.F, self.FT, b.Q, self._I
        P_ss = ss.P
        one = self.p == 1
        h = b.H[0]
        r = float(b.R[0, 0])
        y = self.Y[0]
        obs = self.obs[0]
        keep = self.keep_cov
        xp, xf = self.xp, self.xf
        count_from = self.count_from
        self._open(0)
        k = 0
        while k < N:
            if not (one and obs[k]):
                x, P = self.loop_step(k, x, P, joseph=True)
            else:
                if xp is not None:
                    xp[:, k] = x
                Pp = P
                Ph = P @ h
                S = float(h @ Ph) + r
                K = Ph / S
                IKH = I - np.outer(K, h)
                P = IKH @ P @ IKH.T + (r * K)[:, None] * K[None, :]
                e = float(y[k] - h @ x)
                x = x + K * e
                self.e[0, k] = e
                if self.w is not None:
                    self.w[0, k] = e / S
                if k >= count_from:
                    self.quad += e * e / S
                    self.logdet += float(np.log(S))
                    self.n_obs += 1
                if xf is not None:
                    xf[:, k] = x
                if keep:
                    self._piece_p.append(Pp[None])
                    self._piece_f.append(P[None])
                    self._piece_k.append(K[None, :, None])
                    self._piece_s.append(np.full((1, 1, 1), 1.0 / S))
                x = F @ x
                if self.m:
                    x = x + self.G @ self.U[:, k]
                P = F @ P @ FT + Q
            k += 1
            if _close(P, P_ss, scale):
                break
            if k >= self.n and bool(np.all(np.abs(P - P_ss) <= START_HANDOVER * scale)):
                if k < N and self.full[k]:
                    return k, x, P - P_ss  # the window stays open for :meth:`recover`
        self._close_window(k)
        return k, x, None

    def recover(
        self, k0: int, k1: int, x: np.ndarray, D0: np.ndarray
    ) -> tuple[int, np.ndarray, np.ndarray | None]:
        """Closed-form filter on the full stretch [k0, k1) from covariance P_ss + D0.

        Returns the sample where the window ends, the predicted mean there and the
        remaining deviation (None when back at the steady state).
        """
        if self.recovery is None:
            ss = self.ss
            self.recovery = Recovery(self.b.F, self.b.H, ss.P, ss.K, ss.S, lazy=True, Li=self.Li)
        rec = self.recovery
        p = self.p
        collapsed = self.likelihood_only and k0 >= self.count_from
        plan = rec.plan_sums(D0, k1 - k0) if collapsed else rec.plan(D0, k1 - k0)
        T = plan.T
        D_end = None if plan.converged else plan.D_end
        if T == 0:
            return k0, x, D_end
        self._open(k0)
        et, xpt, xt_end = self._lti(k0, k0 + T, x, True)
        if collapsed:  # the likelihood from the sums (module notes of .recovery)
            self._count(k0, k0 + T, et, self.Si @ et)
            s_T = rec.total(plan, rec.Li @ et)
            self.logdet += float(np.linalg.slogdet(np.eye(self.n) + D0 @ plan.O)[1])
            self.quad -= float(s_T @ (plan.C_end @ s_T))
            self.windows.append((k0, k0 + T))
            return k0 + T, xt_end + plan.PZ_end @ (plan.C_end @ s_T), D_end
        s = rec.sums(plan, et)  # Z' s_j
        c = np.einsum("tij,tj->ti", plan.C, s[:T])  # C_j Z' s_j: M_j s_j = Z c_j
        xp = xpt + np.einsum("tnr,tr->nt", plan.PZ, c)
        e = et.T - np.einsum("tpr,tr->tp", plan.GZ, c)
        we = np.einsum("tpq,tq->tp", plan.Sji, e)
        if self.xf is not None or self.keep_cov:
            Pp, Kj, Pf = rec.gains(plan)  # Kj = Pp H' S_j^-1
        ks = slice(k0, k0 + T)
        self.e[:, ks] = e.T
        if self.w is not None:
            self.w[:, ks] = we.T
        if self.xp is not None:
            self.xp[:, ks] = xp
        if self.xf is not None:
            self.xf[:, ks] = xp + np.einsum("tnp,tp->nt", Kj, e)
        cnt = np.arange(k0, k0 + T) >= self.count_from
        self.quad += float(np.sum(np.einsum("tp,tp->t", e, we)[cnt]))
        self.logdet += float(np.sum(plan.logdet[cnt]))
        self.n_obs += int(cnt.sum()) * p
        if self.keep_cov:
            self._piece_p.append(Pp)
            self._piece_f.append(Pf)
            self._piece_k.append(Kj)
            self._piece_s.append(plan.Sji)
        return k0 + T, xt_end + plan.PZ_end @ (plan.C_end @ s[T]), D_end

    def shifted_stretch(self, k0: int, x: np.ndarray) -> tuple[int, np.ndarray | None]:
        """The likelihood from k0 (filter steady there, x the predicted mean) with the gaps
        as unknown shifts (:mod:`.missing`): one steady pass over the filled data, then
        one least-squares correction per cluster of gaps. Stops at the first cluster too
        costly to regress; returns that sample and the predicted mean there (the
        corrections of the clusters before it have decayed by then)."""
        ends = self.data.gap_ends
        if ends.size == 0 or ends[-1] <= k0:  # no gap left
            return self.N, self.steady_stretch(k0, self.N, x, last=True)
        if self.gapfit is None:
            self.gapfit = GapFit(self.b.F, self.b.H, self.ss.K, self.Li, limit=self.N)
        fit = self.gapfit
        clusters, k1 = self.data.clusters(k0, fit.horizon)
        if k1 == k0:
            return k0, x
        x_next = self.steady_stretch(k0, k1, x, last=k1 == self.N)
        tails = [min(k1 - cl.E, fit.horizon) for cl in clusters]
        if clusters:  # one table of the whitened responses for every cluster
            need = [max(c.E - c.g0 - 1, fit.block(J)) for c, J in zip(clusters, tails, strict=True)]
            fit.reserve(max(need))
        for cl, J in zip(clusters, tails, strict=True):
            g0, E, k = cl.g0, cl.E, cl.missing.shape[0]
            X, Xi = fit.regression(cl)
            Xf = X.reshape(k, -1)
            ew = self.Li @ self.e[:, g0 : E + J]  # whitened innovations of the filled data
            C = Xf @ Xf.T
            s = Xf @ ew[:, : E - g0].T.reshape(-1)
            if J > 0:  # the signatures after the segment
                O_J, z = fit.tail(ew[:, E - g0 :])
                C += Xi.T @ O_J @ Xi
                s -= Xi.T @ z
            # C = Lc Lc': s' C^-1 s = |Lc^-1 s|^2 (LAPACK directly: one small factor)
            Lc, info = lapack.dpotrf(C, lower=1, clean=0)
            if info != 0:
                raise np.linalg.LinAlgError("the gap's shift regression is singular")
            u, info = lapack.dtrtrs(Lc, s, lower=1)
            self.quad -= float(u @ u)
            self.logdet += 2.0 * float(np.log(Lc.diagonal()).sum())
            self.n_obs -= k
            self.e[:, g0 : E + J] = np.nan  # those of the filled data, not the record's
            self.windows.append((g0, E + J))
        return k1, x_next

    def run(self, x: np.ndarray, P: np.ndarray | None) -> None:
        ss, N = self.ss, self.N
        k = 0
        D: np.ndarray | None = None  # deviation from the steady covariance, None = steady
        start = P is not None
        if start:
            d = np.sqrt(np.abs(np.diag(ss.P)))
            scale = np.outer(d, d)
            if _close(P, ss.P, scale):
                start = False
        data = self.data
        nonfull, full_idx = data.nonfull, data.full_idx
        if start:  # sample by sample from a prior far from the steady state
            k, x, D = self.start_window(x, P, scale)
        while k < N:
            if D is None and self.likelihood_only and k >= self.count_from:
                # likelihood only, steady: on in one pass, gaps as shifts
                k1, x_next = self.shifted_stretch(k, x)
                if k1 > k:
                    k = k1
                    if x_next is not None:
                        x = x_next
                    continue
            if not self.full[k] and self.lean:  # gaps: the tight loop
                P = ss.P if D is None else ss.P + D
                k, x, P = self.close_gaps(k, x, P)
                D = P - ss.P
                continue
            if not self.full[k]:  # a gap: the loop through it
                i = np.searchsorted(full_idx, k)
                j = int(full_idx[i]) if i < full_idx.size else N
                P = ss.P if D is None else ss.P + D
                for kk in range(k, j):
                    x, P = self.loop_step(kk, x, P)
                k = j
                D = P - ss.P
                continue
            i = np.searchsorted(nonfull, k)
            j = int(nonfull[i]) if i < nonfull.size else N
            if D is not None:  # after a gap: closed form until the steady state
                k, x, D = self.recover(k, j, x, D)
                if D is None:
                    self._close_window(k)
                continue
            x = self.steady_stretch(k, j, x, last=j == N)
            k = j
        self._close_window(N)


def _prepare(
    model: LinearGaussianModel,
    x0: object,
    P0: object,
    steady: SteadyState | None,
    smoother: bool,
) -> tuple[LinearGaussianModel, SteadyState, np.ndarray, np.ndarray | None, np.ndarray]:
    n = model.n_states
    s = np.ones(n) if model.scale is None else model.scale
    b = model.balanced()
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise ParameterError(f"x0 must be {n} finite values, got shape {x.shape}")
    P = None
    if P0 is not None:
        P = np.asarray(P0, dtype=float)
        if P.shape != (n, n) or not np.all(np.isfinite(P)):
            raise ParameterError(f"P0 must be a finite ({n}, {n}) matrix, got shape {P.shape}")
        P = P / np.outer(s, s)
    if steady is None:
        ss = steady_state(b, smoother=smoother, polish=P is not None)
    else:
        ss = steady.scaled(1.0 / s)
        if smoother and ss.J is None:
            ss = steady_state(b, smoother=True, polish=P is not None)
    return b, ss, x / s, P, s


def kalman_filter(
    model: LinearGaussianModel,
    Y: object,
    U: object = None,
    *,
    x0: object = None,
    P0: object = None,
    steady: SteadyState | None = None,
    keep: tuple[str, ...] = ("filtered",),
    whiten: bool = False,
    count_from: int = 0,
    likelihood_only: bool = False,
    covariances: bool = True,
    filtered: bool = True,
) -> StateEstimate:
    """Kalman filter over a record, steady-state gains wherever the covariance allows.

    Parameters
    ----------
    model : LinearGaussianModel
        The model.
    Y : array_like, shape (p, N), or Measurements
        Measurements; NaN marks a missing value (any subset of rows at any sample).
        :class:`Measurements` prepared once save their preparation in repeated runs.
    U : array_like, shape (m, N), optional
        Known inputs (zero when omitted).
    x0 : array_like, shape (n,), optional
        Prior mean of the state at the first sample (zero when omitted).
    P0 : array_like, shape (n, n), optional
        Prior covariance at the first sample; the steady-state predicted covariance when
        omitted (then the filter is steady from the first sample).
    steady : SteadyState, optional
        The model's steady state, if already solved.
    keep : tuple of {"predicted", "filtered"}
        Means to keep (the smoother needs "filtered").
    whiten : bool
        Also keep ``S_k^-1 e_k`` (:attr:`StateEstimate.whitened`).
    count_from : int
        Samples before this index are left out of the likelihood.
    likelihood_only : bool
        Only the likelihood, the innovations and the means asked for are needed: from
        where the filter is steady, the gaps enter the likelihood as unknown shifts of
        the missing values (:mod:`.missing`: one steady pass over the filled data and a
        least-squares correction per cluster of gaps), and the innovations of the
        gaps' windows are NaN (cheaper; for maximum likelihood).
    covariances : bool
        Keep the per-sample covariances of the windows where the gain is not the steady
        one (the smoother and :func:`perturbation_response` need them); without them a
        run with gaps that needs only its innovations is about half as costly there.
    filtered : bool
        With "filtered" kept, also return them in the model's units
        (:attr:`~StateEstimate.filtered`); False keeps them for :func:`rts_smoother` only
        and saves that copy (on 1e6 samples and 14 states, 112 MB).

    Returns
    -------
    StateEstimate
        Without smoothed means.
    """
    for name in keep:
        if name not in ("predicted", "filtered"):
            raise ParameterError(f"keep entries must be 'predicted' or 'filtered', got {name!r}")
    Y, U = _inputs(model, Y, U)
    b, ss, x, P, s = _prepare(model, x0, P0, steady, smoother=False)
    fwd = _Forward(
        b,
        ss,
        Y,
        U,
        keep_predicted="predicted" in keep,
        keep_filtered="filtered" in keep,
        whiten=whiten,
        count_from=int(count_from),
        likelihood_only=likelihood_only,
        covariances=covariances,
    )
    with single_thread_blas():
        fwd.run(x, P)
    ll = -0.5 * (fwd.logdet + fwd.quad + fwd.n_obs * _LOG2PI)
    sc = None if model.scale is None else s
    cov = {}
    if fwd.keep_cov:
        cov = {"predicted": fwd.cov_p, "filtered": fwd.cov_f, "gain": fwd.gain_k}
        cov["precision"] = fwd.prec_s
    return StateEstimate(
        predicted=None if fwd.xp is None else fwd.xp * s[:, None],
        filtered=None if fwd.xf is None or not filtered else fwd.xf * s[:, None],
        smoothed=None,
        innovations=fwd.e,
        whitened=fwd.w,
        loglik=float(ll),
        quad=fwd.quad,
        logdet=fwd.logdet,
        n_obs=fwd.n_obs,
        steady=ss.scaled(s) if sc is not None else ss,
        windows=fwd.windows,
        _scale=sc,
        _steady_b=ss,
        _cov=cov,
        _context={"model": b, "U": U, "xf_b": fwd.xf, "likelihood_only": likelihood_only},
    )


def perturbation_response(
    estimate: StateEstimate, k0: object, dX: object, stop: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Innovations of a filter run when its predicted state at ``k0`` is moved by ``dX``.

    The filter is linear in its data: moving the predicted mean at sample ``k0`` by a
    column of ``dX`` changes the innovations from ``k0`` on by ``-H_k x_k``, with
    ``x_k0 = dX``, ``x_k+1 = F (I - K_k H_k) x_k`` and the run's own gains ``K_k`` (its
    missing values, its time-varying windows). Only the covariances of the run are used:
    one pass for all the columns, and for all the starts when ``k0`` lists several,
    instead of a filter run per column.

    Parameters
    ----------
    estimate : StateEstimate
        A run of :func:`kalman_filter` (or :func:`smooth`) that kept its covariances
        (``likelihood_only=False``).
    k0 : int or sequence of int
        Sample where the perturbation enters the predicted state; with several, each
        column of ``dX`` enters at each of them (one response per start).
    dX : array_like, shape (n,) or (n, B)
        Perturbations (state units), one per column.
    stop : int, optional
        First sample not computed. When omitted, the response runs until the
        perturbation has decayed below ``1e-13`` of its largest value (or to the end of
        the record): the rest is zero to rounding. The decay is checked every
        :data:`_RESPONSE_CHUNK` samples where the gain varies (a record with values
        missing all over it), every :data:`_TRANSIENT_BLOCK` on the steady gain.

    Returns
    -------
    innovations, whitened : numpy.ndarray, shape (B, p, L), or (len(k0), B, p, L)
        The change of the innovations (measurement units) and of the whitened
        innovations ``S_k^-1 e_k`` at samples ``k0 .. k0 + L - 1``; zero on the missing
        measurements. With several starts, on one time axis from the first of them
        (zero before each start).
    """
    if "predicted" not in estimate._cov:
        raise ParameterError("estimate must come from a run that kept its covariances")
    b = estimate._context["model"]
    ss = estimate._steady_b
    N = estimate.n_samples
    several = np.ndim(k0) > 0
    try:
        starts = np.atleast_1d(np.asarray(k0)).astype(np.intp, casting="safe")
    except TypeError:
        raise ParameterError(f"k0 must be one or more sample indices, got {k0!r}") from None
    if starts.ndim != 1 or starts.size == 0:
        raise ParameterError(f"k0 must be one or more sample indices, got {k0!r}")
    first = int(starts.min())
    end = N if stop is None else int(stop)
    if not (0 <= first and int(starts.max()) < end <= N):
        raise ParameterError(f"k0 and stop must satisfy 0 <= k0 < stop <= {N}, got {k0}, {stop}")
    X0 = np.asarray(dX, dtype=float)
    X0 = X0[:, None] if X0.ndim == 1 else X0
    if X0.ndim != 2 or X0.shape[0] != b.n_states or not np.all(np.isfinite(X0)):
        raise ParameterError(f"dX must be finite with shape ({b.n_states}, B), got {np.shape(dX)}")
    s = np.ones(b.n_states) if estimate._scale is None else estimate._scale
    X0 = X0 / s[:, None]  # balanced coordinates
    n, p = b.n_states, b.n_outputs
    B, S_ = X0.shape[1], starts.size
    H = b.H
    obs = ~np.isnan(estimate.innovations)
    # the samples where the gain is not the steady one: in a window or with a value missing
    windows = [w for w in estimate._cov["predicted"] if w.stop > first and w.start < end]
    varying = ~obs[:, first:end].all(axis=0)
    for win in windows:
        varying[max(win.start, first) - first : min(win.stop, end) - first] = True
    last = int(np.flatnonzero(varying)[-1]) + 1 if varying.any() else 0
    # per sample one product [-H_k; -S_k^-1 H_k; F (I - K_k H_k)] x_k (missing rows zero)
    steady_op = np.vstack([-H, -np.linalg.solve(ss.S, H), b.F @ (np.eye(n) - ss.K @ H)])

    def chunk_ops(c0: int, c1: int) -> np.ndarray:
        """The products of samples ``first + c0 .. first + c1 - 1`` (``c1 <= last``),
        made a chunk at a time: a response that decays stops early, and a record with
        missing values everywhere (the gain varies to its end) needs no array of its
        length."""
        cov = np.broadcast_to(ss.P, (c1 - c0, n, n)).copy()
        for win in windows:
            lo, hi = max(win.start, first + c0), min(win.stop, first + c1)
            if hi > lo:
                cov[lo - first - c0 : hi - first - c0] = win.cov[lo - win.start : hi - win.start]
        ops = np.broadcast_to(steady_op, (c1 - c0, 2 * p + n, n)).copy()
        vary, ob = varying[c0:c1], obs[:, first + c0 : first + c1]
        for key in {ob[:, j].tobytes() for j in np.flatnonzero(vary)}:
            ok = np.frombuffer(key, dtype=bool)
            js = np.flatnonzero(vary & (ob == ok[:, None]).all(axis=0))
            idx = np.flatnonzero(ok)
            Hk = H[idx]
            HP = Hk @ cov[js]  # (T, p_k, n)
            S = HP @ Hk.T + b.R[np.ix_(idx, idx)]
            SiH = np.linalg.solve(S, np.broadcast_to(Hk, S.shape[:1] + Hk.shape))
            ops[js, :p] = 0.0
            ops[js, p : 2 * p] = 0.0
            ops[js[:, None], idx[None, :]] = -Hk
            ops[js[:, None], p + idx[None, :]] = -SiH
            ops[js, 2 * p :] = b.F @ (np.eye(n) - np.swapaxes(HP, 1, 2) @ SiH)
        return ops

    # the columns of each start enter at their sample: S_ blocks of B columns, zero before
    X = np.zeros((n, S_ * B))
    enter = {}
    for i, k in enumerate((starts - first).tolist()):
        enter.setdefault(k, []).append(i)
    peak = np.tile(np.abs(X0).max(axis=0), S_)  # per column
    # sample by sample while the gain varies or a start is still to enter
    loop = min(max(last, int(starts.max()) - first + 1), end - first)
    entered = int(starts.max()) - first + 1  # all columns in from here
    out: list[np.ndarray] = []  # (samples, 2 p, S_ B) blocks
    j, decayed = 0, False
    while j < loop:
        c1 = min(j + _RESPONSE_CHUNK, loop)
        ops = chunk_ops(j, min(c1, last)) if j < last else None
        head = np.empty((c1 - j, 2 * p, S_ * B))
        for jj in range(j, c1):  # the run's own gains, sample by sample
            for i in enter.get(jj, ()):
                X[:, i * B : (i + 1) * B] = X0
            Z = (ops[jj - j] if jj < last else steady_op) @ X
            head[jj - j] = Z[: 2 * p]
            X = Z[2 * p :]
        out.append(head)
        j = c1
        if stop is None and entered <= j < loop:  # each decayed below 1e-13 of its peak
            size = np.abs(X).max(axis=0)
            if np.all(size <= 1e-13 * np.maximum(peak, size)):
                decayed = True
                break
    # the steady gain from here on: blocks of outputs C Phi^m X at once
    if not decayed and j < end - first:
        m_out = steady_op[: 2 * p]
        Phi = steady_op[2 * p :]
        block = min(_TRANSIENT_BLOCK, end - first - j)
        table = row_powers(m_out, Phi, block).reshape(block * 2 * p, n)
        Phi_block = np.linalg.matrix_power(Phi, block)
        while j < end - first:
            if stop is None:  # each decayed below 1e-13 of its largest value: zero from here
                size = np.abs(X).max(axis=0)
                peak = np.maximum(peak, size)
                if np.all(size <= 1e-13 * peak):
                    break
            m = min(block, end - first - j)
            out.append((table[: m * 2 * p] @ X).reshape(m, 2 * p, S_ * B))
            j += m
            if j < end - first:
                X = Phi_block @ X
    Z = np.concatenate(out).transpose(2, 1, 0)  # (S_ B, 2 p, L)
    if several:
        Z = Z.reshape(S_, B, 2 * p, -1)
        return Z[:, :, :p], Z[:, :, p:]
    return Z[:, :p], Z[:, p:]


#: Samples per block of :func:`_backward_lti`'s inputs (stacked one block at a time).
_BACKWARD_BLOCK = 65536


def _backward_lti(
    J: np.ndarray,
    Bc: np.ndarray,
    xs: np.ndarray,
    a: int,
    top: int,
    xf: np.ndarray,
    U: np.ndarray,
) -> None:
    """``xs[k] = J xs[k+1] + Bc [xf[k]; u[k]]`` backwards for ``k = top - 1 .. a`` from
    ``xs[top]``, written into ``xs`` in place.

    The forward recursion runs on time-reversed views (reversed time ``s``:
    ``x~[s] = xs[top - s]``), block by block from the end, each block's inputs stacked
    alone: on a record of 1e6 samples no reversed copy of the result and no stacked copy
    of the inputs, some 400 MB that would be touched once."""
    prop = BlockPropagator(Discretization(1.0, "zoh", J, Bc, np.zeros_like(Bc)))
    for b1 in range(top, a, -_BACKWARD_BLOCK):
        b0 = max(a, b1 - _BACKWARD_BLOCK)
        W = np.vstack([xf[:, b0:b1], U[:, b0:b1]])[:, ::-1]
        # x~[0 ..] (x~[0] = xs[b1] itself) into xs[b1 .. b0 + 1], the final state into xs[b0]
        out = xs[:, b0 + 1 : b1 + 1][:, ::-1]
        _, xs[:, b0] = prop.run(xs[:, b1].copy(), W, out=out, final=True)


def rts_smoother(estimate: StateEstimate, *, covariances: bool = False) -> StateEstimate:
    """RTS smoother over a filter run of :func:`kalman_filter` (with "filtered" kept).

    Parameters
    ----------
    estimate : StateEstimate
        The filter run.
    covariances : bool
        Also compute the per-sample smoothed covariances where they differ from the
        steady one (for :meth:`StateEstimate.variances` and friends); the smoothed means
        never need them.

    Returns
    -------
    StateEstimate
        The same run with :attr:`~StateEstimate.smoothed` set.
    """
    ctx = estimate._context
    xf = ctx.get("xf_b")
    if xf is None or ctx.get("likelihood_only"):
        raise ParameterError("the smoother needs a filter run that kept the filtered means")
    if "filtered" not in estimate._cov:
        raise ParameterError("the smoother needs a filter run that kept its covariances")
    b: LinearGaussianModel = ctx["model"]
    U = ctx["U"]
    ss = estimate._steady_b
    if ss.J is None:
        full = steady_state(b, smoother=True)
        ss = SteadyState(ss.P, ss.K, ss.S, ss.Pf, full.J, full.Ps)
    F, n, N = b.F, b.n_states, xf.shape[1]
    G = b.G if b.G is not None else np.zeros((n, 0))
    J = ss.J
    Bc = np.hstack([np.eye(n) - J @ F, -J @ G])
    xs = np.empty((n, N))
    xs[:, N - 1] = xf[:, N - 1]
    wins = estimate._cov["filtered"]
    gains = {w.start: w for w in estimate._cov["gain"]}
    precs = {w.start: w for w in estimate._cov["precision"]}
    H, HT = b.H, b.H.T
    E = estimate.innovations
    P_pinv = None  # of the steady predicted covariance, for the adjoint at a window's end
    bounds = [(w.start, w.stop, w) for w in wins]
    # intervals from the end: steady [stop_i, start_{i+1}) and windows
    intervals = []
    prev = N
    for a, z, w in reversed(bounds):
        if z < prev:
            intervals.append((z, prev, None))
        intervals.append((a, z, w))
        prev = a
    if prev > 0:
        intervals.append((0, prev, None))
    smoothed_cov: list[Window] = []
    Ps_next = None  # smoothed covariance at the sample after the current interval
    Ps_steady = True
    if covariances:
        last = [w for w in wins if w.stop == N]
        Ps_next = last[0].cov[-1] if last else ss.Pf
        Ps_steady = False
    with single_thread_blas():
        for a, z, w in intervals:
            top = min(z, N - 1)  # samples a .. top-1 get the recursion (N - 1 is xf)
            if w is None:
                if top > a:
                    _backward_lti(J, Bc, xs, a, top, xf, U)
                if covariances and not Ps_steady:
                    if z == N:  # the last sample: the filtered covariance
                        smoothed_cov.append(Window(N - 1, N, ss.Pf[None]))
                    Ps_steady, piece = _steady_transient(ss, J, Ps_next, a, top)
                    if piece is not None:
                        smoothed_cov.append(piece)
                        Ps_next = piece.at(0)
                    if Ps_steady:
                        Ps_next = ss.Ps
                continue
            # Inside a window, the smoother in its adjoint form (de Jong 1989): with ``r_k``
            # such that ``xs_k+1 = xp_k+1 + Pp_k+1 r_k``, ``xs_k = xf_k + Pf_k F' r_k`` and
            # ``r_k-1 = H' S_k^-1 e_k + (I - K_k H)' F' r_k`` (and ``N_k`` likewise for
            # the covariances): no inverse of the predicted covariances, which are
            # singular along the muscle's flushed fast modes.
            Pf, Kw, Sw = w.cov, gains[a].cov, precs[a].cov
            Ew = np.nan_to_num(E[:, a:z])  # zero where a marker is missing
            Hw = HT @ np.einsum("tpq,qt->pt", Sw, Ew)  # H' S_k^-1 e_k (n, T)
            FPf = F @ Pf  # xs_k = xf_k + (F Pf_k)' r_k
            Lt = np.swapaxes(F @ (np.eye(n) - Kw @ H), 1, 2)  # (F (I - K_k H))'
            r = np.zeros(n)
            Nk = np.zeros((n, n))
            if z < N:  # the sample after the window is steady: Pp = P there
                if P_pinv is None:
                    P_pinv = np.linalg.pinv(ss.P, rcond=PINV_RCOND, hermitian=True)
                r = P_pinv @ (xs[:, z] - F @ xf[:, z - 1] - G @ U[:, z - 1])
                if covariances:
                    Nk = P_pinv @ (ss.P - Ps_next) @ P_pinv
            if covariances:
                Ps = np.empty_like(Pf)
                HSH = HT @ Sw @ H
                for k in range(z - 1, a - 1, -1):
                    i = k - a
                    xs[:, k] = xf[:, k] + FPf[i].T @ r
                    r = Hw[:, i] + Lt[i] @ r
                    Ps[i] = Pf[i] - FPf[i].T @ Nk @ FPf[i]
                    Nk = HSH[i] + Lt[i] @ Nk @ Lt[i].T
                Ps = 0.5 * (Ps + np.swapaxes(Ps, 1, 2))
            else:
                for k in range(z - 1, a - 1, -1):
                    i = k - a
                    xs[:, k] = xf[:, k] + FPf[i].T @ r
                    r = Hw[:, i] + Lt[i] @ r
            if covariances:
                smoothed_cov.append(Window(a, z, Ps))
                Ps_next = Ps[0]
                Ps_steady = False
    s = estimate._scale
    out = StateEstimate(**{f: getattr(estimate, f) for f in estimate.__dataclass_fields__})
    if s is not None:
        xs *= s[:, None]
    out.smoothed = xs
    out._steady_b = ss
    out.steady = ss if s is None else ss.scaled(s)
    out._cov = dict(estimate._cov)
    if covariances:
        out._cov["smoothed"] = sorted(smoothed_cov, key=lambda v: v.start)
    return out


def _steady_transient(
    ss: SteadyState, J: np.ndarray, Ps_next: np.ndarray, a: int, top: int
) -> tuple[bool, Window | None]:
    """Smoothed covariance on a steady stretch [a, top] backwards from Ps_next at top.

    It differs from ``ss.Ps`` only until it has converged (``Ps_k = Pf + J (Ps_k+1 - P)
    J'``); returns whether it reached the steady value and the window of the others.
    The recursion runs in blocks of :data:`_TRANSIENT_BLOCK` samples in closed form: with
    ``D_k = Ps_k - ss.Ps`` and ``e`` the residual of ``ss.Ps`` in the recursion, ``D_k+m =
    J^m D_k J'^m + sum_{i<m} J^i e J'^i`` (a force component with an intensity near zero
    has a transient over the whole record). Only each block's last deviation is formed
    (the next block starts from it), and the window is kept as blocks
    (:class:`~.result.DecayWindow`): O(n^3) per block, not per sample, and no
    (N, n, n) array.
    """
    d = np.sqrt(np.abs(np.diag(ss.Ps)))
    tol = START_TOLERANCE * np.outer(d, d)
    n = top - a
    B = min(_TRANSIENT_BLOCK, max(n, 1))
    e = ss.Pf + J @ (ss.Ps - ss.P) @ J.T - ss.Ps
    Jp = np.empty((B, *J.shape))  # J^(m+1)
    Em = np.empty((B, *J.shape))  # sum_{i<=m} J^i e J'^i
    Jp[0], Em[0] = J, e
    for m in range(1, B):
        Jp[m] = J @ Jp[m - 1]
        Em[m] = e + J @ Em[m - 1] @ J.T
    blocks = []  # (lo, hi, D) from the end backwards (the recursion runs backwards)
    D = Ps_next - ss.Ps
    done = 0
    reached = False
    while done < n:
        b = min(B, n - done)
        end = Jp[b - 1] @ D @ Jp[b - 1].T + Em[b - 1]
        end = 0.5 * (end + end.T)
        if np.all(np.abs(end) <= tol):  # back at the steady value by the block's end:
            # the first sample that is (a block whose end is not stays whole, even if an
            # entry dips below the tolerance inside it and grows again)
            Dm = Jp[:b] @ D @ Jp[:b].transpose(0, 2, 1) + Em[:b]
            Dm = 0.5 * (Dm + Dm.transpose(0, 2, 1))
            b = int(np.argmax(np.all(np.abs(Dm) <= tol, axis=(1, 2))))
            reached = True
        if b:
            blocks.append((top - done - b, top - done, D))
        done += b
        if reached:
            break
        D = end
    if done == 0:
        return reached, None
    # kept as blocks (:class:`~.result.DecayWindow`): the variances of any combination
    # come from them without an (N, n, n) array
    return reached, DecayWindow(ss.Ps, Jp, Em, blocks[::-1])


def smooth(
    model: LinearGaussianModel,
    Y: object,
    U: object = None,
    *,
    covariances: bool = False,
    filtered: bool = True,
    **options: object,
) -> StateEstimate:
    """Kalman filter and RTS smoother of a record: :func:`kalman_filter`, then
    :func:`rts_smoother`.

    Parameters
    ----------
    model, Y, U : LinearGaussianModel, array_like, array_like
        The model, the measurements (p, N; NaN = missing) and the inputs (m, N), as for
        :func:`kalman_filter`.
    covariances : bool
        Also the per-sample smoothed covariances off the steady state.
    filtered : bool
        Return the filtered means too (the smoother reads them in any case); False leaves
        :attr:`~StateEstimate.filtered` None and saves their copy in the model's units
        (on a record of 1e6 samples and 14 states, 112 MB).
    **options
        ``x0``, ``P0``, ``steady``, ``keep`` (the filtered means are always kept unless
        ``filtered`` is False) and ``whiten`` of :func:`kalman_filter`.

    Returns
    -------
    StateEstimate
    """
    keep = tuple(sorted(set(options.pop("keep", ())) | {"filtered"}))
    est = kalman_filter(model, Y, U, keep=keep, filtered=filtered, **options)
    return rts_smoother(est, covariances=covariances)


def exact_smoother(
    model: LinearGaussianModel,
    Y: object,
    U: object = None,
    *,
    x0: object = None,
    P0: object = None,
    Q: object = None,
) -> StateEstimate:
    """Time-varying Kalman filter and RTS smoother in a plain loop over every sample.

    The reference for the fast path (tens of microseconds per sample); missing
    measurement rows are dropped from the update.

    Parameters
    ----------
    model : LinearGaussianModel
        The model.
    Y : array_like, shape (p, N)
        Measurements (NaN = missing).
    U : array_like, shape (m, N), optional
        Known inputs.
    x0, P0 : array_like, optional
        Prior mean and covariance (zero and the steady-state covariance by default).
    Q : array_like, shape (N - 1, n, n), optional
        A process covariance per interval (``model.Q`` on every interval by default).

    Returns
    -------
    StateEstimate
        Every sample in one window: all covariances kept.
    """
    data, U = _inputs(model, Y, U)
    Y = data.Y
    n, p, N = model.n_states, model.n_outputs, Y.shape[1]
    s = np.ones(n) if model.scale is None else model.scale
    b = model.balanced()
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float) / s
    if P0 is None:
        ss = steady_state(b, smoother=True)
        P = ss.P.copy()
    else:
        P = np.asarray(P0, dtype=float) / np.outer(s, s)
        ss = steady_state(b, smoother=True, polish=True)
    Qs = None
    if Q is not None:
        Qs = np.asarray(Q, dtype=float)
        if Qs.shape != (N - 1, n, n):
            raise ParameterError(f"Q must have shape ({N - 1}, {n}, {n}), got {Qs.shape}")
        Qs = Qs / np.outer(s, s)
    G = b.G if b.G is not None else np.zeros((n, 0))
    xp, xf = np.empty((n, N)), np.empty((n, N))
    Pp, Pf = np.empty((N, n, n)), np.empty((N, n, n))
    e = np.full((p, N), np.nan)
    w = np.zeros((p, N))
    quad = logdet = 0.0
    n_obs = 0
    for k in range(N):
        xp[:, k], Pp[k] = x, P
        ok = ~np.isnan(Y[:, k])
        if ok.any():
            Hk = b.H[ok]
            P, K, S = joseph_update(P, Hk, b.R[np.ix_(ok, ok)])
            ek = Y[ok, k] - Hk @ x
            x = x + K @ ek
            e[ok, k] = ek
            w[ok, k] = np.linalg.solve(S, ek)
            quad += float(ek @ w[ok, k])
            logdet += float(np.linalg.slogdet(S)[1])
            n_obs += int(ok.sum())
        xf[:, k], Pf[k] = x, P
        if k < N - 1:
            x = b.F @ x + G @ U[:, k]
            P = b.F @ P @ b.F.T + (b.Q if Qs is None else Qs[k])
            P = 0.5 * (P + P.T)
    xs, Ps = xf.copy(), Pf.copy()
    for k in range(N - 2, -1, -1):
        Jk = smoother_gain(Pf[k], b.F, Pp[k + 1])
        xs[:, k] = xf[:, k] + Jk @ (xs[:, k + 1] - xp[:, k + 1])
        Pk = Pf[k] + Jk @ (Ps[k + 1] - Pp[k + 1]) @ Jk.T
        Ps[k] = 0.5 * (Pk + Pk.T)
    sc = None if model.scale is None else s
    return StateEstimate(
        predicted=xp * s[:, None],
        filtered=xf * s[:, None],
        smoothed=xs * s[:, None],
        innovations=e,
        whitened=w,
        loglik=float(-0.5 * (logdet + quad + n_obs * _LOG2PI)),
        quad=quad,
        logdet=logdet,
        n_obs=n_obs,
        steady=ss if sc is None else ss.scaled(s),
        windows=[(0, N)],
        _scale=sc,
        _steady_b=ss,
        _cov={
            "predicted": [Window(0, N, Pp)],
            "filtered": [Window(0, N, Pf)],
            "smoothed": [Window(0, N, Ps)],
        },
    )

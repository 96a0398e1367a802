"""Steps in the force components: generalised-likelihood-ratio detection (Willsky & Jones 1976).

A step ``nu`` in the components ``theta`` completed at sample ``k`` (``theta[k] =
theta[k-1] + nu``) leaves the innovations of the steady-state filter a signature
``Gamma_j nu`` at ``k + j``, ``Gamma_j = H (F (I - K H))^j Ej``. With the whitened
innovations ``w = S^-1 e``, ``d(k) = sum_j Gamma_j' w[k + j]`` (an FFT correlation, O(N
log N)) and ``C(k) = sum_j Gamma_j' S^-1 Gamma_j`` give the least-squares size ``nu = C^-1
d`` and the statistic ``d' C^-1 d`` (chi^2 with 4 degrees of freedom without a step).

Detection is greedy (largest statistic first), which fixes each step's time at the
maximum of its statistic; when noise moves that maximum by a sample or two, the rest of
the step looks like a second, smaller step a few samples away. So a step found within
:data:`TIME_WINDOW` samples of another is kept only if the pair beats a single step at a
free time in their window by the detection threshold (the generalised likelihood ratio
of two steps against one); otherwise the two are one step at that time.

Besides the sizes, the detector reports what it knows about each step
(:class:`Step`): the covariance ``C^-1`` of its size given its time, and the posterior of
its time over the neighbouring samples, from the same statistic (the log-likelihood ratio
of a step at ``tau`` is half the statistic there, profiled over the size). A force that
steps between two samples cannot be timed better than the motion allows: near a stiff
tendon the markers move by a fraction of their noise in the first milliseconds after a
step, and its time is uncertain by several samples.

**Steps along element forces** (``directions``, :func:`step_directions`, what the joint
estimator uses). A step in a muscle is the change of one element force, or of one active
part's force at both its ends: in the nodal forces one of the seven directions of
:data:`STEP_DIRECTIONS` (f1, f2, f3 or f4 alone; P1, P2 or P3 balanced). Along a direction
``u`` the size is one number, its statistic ``(u' d)^2 / (u' C u)`` is chi^2 with one
degree of freedom and the threshold is Bonferroni over the samples and the directions. A
free step of four components fits the noise of the three components it does not have;
where one force is weakly observable (f4 next to the stiff origin tendon) those
components take the share of a neighbouring step, which is then missed (on records of
six unbalanced element forces, worst nodal NRMSE 21-30 % with free steps, 6-13 % along
directions on the same records). A step of several element forces at once is a step
along several directions at one sample (each further part whose gain exceeds the
threshold is taken with it, less a part whose statistic peaks at another time: that is
the share of a step there, left to be found there). After the greedy pass each step is taken back in turn and put again where it fits
best given the others, its direction is chosen with its neighbours fitted jointly (both
of the two best when the data cannot tell them apart, :data:`AMBIGUOUS`), and steps the
others now leave above the threshold are added, until nothing moves
(:data:`REFINE_PASSES`). Two steps closer than :data:`TIME_WINDOW` are one step along both
their directions at one time unless the pair beats that by the threshold; two steps of
one direction each, different ones, stay two (a step of a weakly observable force is
timed to several samples, and one time for both would take that spread out of its band).

The initial state of the force components is found the same way: an offset of the prior
mean at sample 0 leaves the signature ``H (F (I - K H))^j E`` in the innovations, and its
generalised least-squares fit is the estimate under a diffuse prior (:func:`start_offset`).
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.fft
import scipy.linalg
import scipy.signal
import scipy.stats

from ..estimation import SteadyState
from ..estimation.recovery import row_powers
from .augmented import N_F, AugmentedModel
from .nodal import BALANCED_MAP

__all__ = [
    "GAP_MARGIN",
    "Step",
    "detect_jumps",
    "detect_steps",
    "detection_level",
    "detection_threshold",
    "size_covariance",
    "start_offset",
    "signatures",
    "STEP_DIRECTIONS",
    "STEP_DIRECTION_NAMES",
    "step_directions",
    "step_kind",
]

#: Longest step signature used by the detector, samples (bounds its cost per step).
MAX_SIGNATURE = 2000
#: Samples on each side of a detected step over which the posterior of its time is kept.
TIME_WINDOW = 25
#: Steps found closer than this (samples) are one step, at the larger one's time.
MIN_SEPARATION = 3
#: The hypothesis of a free step (all four components) in the detector's bookkeeping.
FREE = -1
#: Most passes of the refinement of steps along directions (:func:`detect_steps`).
REFINE_PASSES = 4
#: A step whose size would move by less than this (its statistic, about a tenth of its
#: sd) when refitted at the same time and directions is left as it is.
SETTLED = 0.01
#: Two directions of one step whose joint statistics differ by less than this (a
#: likelihood ratio below e^3, 20 to 1) are both kept: the data cannot tell them apart.
AMBIGUOUS = 6.0
#: Neighbours on each side fitted jointly with a step when its direction is chosen.
DIRECTION_NEIGHBOURS = 8
#: Most steps whose sizes :func:`size_covariance` treats jointly; in a longer chain of
#: steps (each within a signature of the next) each size's covariance is the one given
#: the others.
MAX_JOINT = 64
#: Largest product of a signature's length and a span of missing values that the
#: detector convolves directly (beyond it by FFT: four convolutions of 2000 by 2000
#: samples take 2.8 ms directly and 1.2 ms by FFT, equal to 6e-16 of their largest).
_DIRECT_CONVOLUTION = 2**16
#: Samples on each side of a gap within which the detector takes one step (the steady
#: signatures do not hold there: the rest of a mismatched one is not a new step).
GAP_MARGIN = 50
#: Relative difference under which two directions' gains in the forward selection are
#: equal (rounding): the first of them, in the order of STEP_DIRECTIONS, is taken.
TIE = 1e-9


@dataclass(frozen=True)
class Step:
    """A step detected in the force components.

    Attributes
    ----------
    sample : int
        First sample with the new value.
    size : numpy.ndarray, shape (4,)
        Size per component (N).
    cov : numpy.ndarray, shape (4, 4)
        Covariance of the size given the time (N^2).
    offsets : numpy.ndarray of int
        Candidate times of the step relative to ``sample`` (samples).
    weights : numpy.ndarray
        Their posterior probabilities (sum 1).
    directions : numpy.ndarray, shape (4, m)
        The directions in the components the size lies along (columns; the size is their
        combination): one step direction of :func:`step_directions`, several when steps
        along different directions coincide, the identity for a free step.
    """

    sample: int
    size: np.ndarray
    cov: np.ndarray
    offsets: np.ndarray
    weights: np.ndarray
    directions: np.ndarray = field(default_factory=lambda: np.eye(N_F))

    @property
    def time_sd(self) -> float:
        """Standard deviation of the step's time, in samples."""
        m = float(self.weights @ self.offsets)
        return float(np.sqrt(max(float(self.weights @ self.offsets**2) - m * m, 0.0)))


def signatures(
    model: AugmentedModel,
    ss: SteadyState,
    n_max: int,
    E: np.ndarray | None = None,
    each: bool = False,
) -> np.ndarray:
    """Innovation signatures ``Gamma_j = H (F (I - K H))^j E`` of a unit offset (L, 5, m).

    Parameters
    ----------
    model : AugmentedModel
        The model.
    ss : SteadyState
        Its steady-state filter.
    n_max : int
        Longest signature (samples).
    E : numpy.ndarray, shape (n, m), optional
        Where the offset enters (default: the step directions ``model.Ej``).
    each : bool
        Cut each column where its own rest carries less than 1e-4 of its information
        (zeros after), instead of all where their summed information does: an offset of
        the whole state mixes columns that decay within a few samples with a force whose
        intensity is near its floor, which barely decays over the record.

    Returns
    -------
    numpy.ndarray, shape (L, 5, m)
        Cut where the rest carries less than 1e-4 of the information ``sum Gamma' S^-1
        Gamma``, and at :data:`MAX_SIGNATURE`.
    """
    Phi = model.F @ (np.eye(model.n_states) - ss.K @ model.H)
    M = (model.Ej if E is None else E).copy()
    H = model.H
    p, m = H.shape[0], M.shape[1]
    # beyond MAX_SIGNATURE the signature is cut anyway: a force component whose
    # intensity is near zero has one that barely decays, over the whole record. Blocks
    # of lags at once (H Phi^i for i < 256, then Phi^256 M), cut at the first lag after
    # the fifth that is below 1e-6 of the largest so far.
    count = min(n_max, MAX_SIGNATURE)
    block = min(256, count)
    table = row_powers(H, Phi, block).reshape(block * p, -1)
    Phi_block = np.linalg.matrix_power(Phi, block)
    parts, done = [], 0
    first = np.zeros(m if each else 1)
    while done < count:
        b = min(block, count - done)
        g = (table[: b * p] @ M).reshape(b, p, m)
        # the largest entry per lag (per column with ``each``: all must be small)
        size = np.abs(g).max(axis=1) if each else np.abs(g).reshape(b, -1).max(axis=1)[:, None]
        running = np.maximum.accumulate(np.maximum(size, first), axis=0)
        small = np.all(size < 1e-6 * running, axis=1)
        cut = np.flatnonzero((np.arange(done, done + b) >= 4) & small)
        if cut.size:
            parts.append(g[: cut[0] + 1])
            break
        parts.append(g)
        first = running[-1]
        done += b
        M = Phi_block @ M
    Gam = np.concatenate(parts)
    # keep the part that carries all but 1e-4 of the signature's information
    if each:
        energy = np.einsum("jci,cd,jdi->ij", Gam, np.linalg.inv(ss.S), Gam)
        tail = np.cumsum(energy[:, ::-1], axis=1)[:, ::-1]
        Ls = [int(np.searchsorted(-t, -1e-4 * t[0], side="right")) for t in tail]
        for i, Li in enumerate(Ls):
            Gam[max(Li, 5) :, :, i] = 0.0
        L = max(Ls)
    else:
        energy = np.einsum("jci,cd,jdi->j", Gam, np.linalg.inv(ss.S), Gam)
        tail = np.cumsum(energy[::-1])[::-1]
        L = int(np.searchsorted(-tail, -1e-4 * tail[0], side="right"))
    return Gam[: min(max(L, 5), MAX_SIGNATURE)]


def _correlate(W: np.ndarray, Gam: np.ndarray) -> np.ndarray:
    """``d[i, k] = sum_j sum_c Gam[j, c, i] W[c, k + j]`` with W zero beyond its end (FFT).

    One transform of the whole record when it is short; else overlap-save in blocks of
    about eight signature lengths (on 1e6 samples with a signature of 1317 lags: 1.03 ->
    0.14 s, the same values to 8e-16 of the largest).
    """
    p, N = W.shape
    L, _, m = Gam.shape
    nfft = scipy.fft.next_fast_len(max(8 * L, 1024), real=True)
    if nfft >= N + L - 1:  # the whole record in one transform
        nfft = scipy.fft.next_fast_len(N + L - 1, real=True)
        Wf = scipy.fft.rfft(W, nfft, axis=1)
        Gf = scipy.fft.rfft(Gam[::-1].transpose(1, 2, 0), nfft, axis=2)  # (p, 4, nfft)
        return scipy.fft.irfft(np.einsum("cf,cif->if", Wf, Gf), nfft, axis=1)[:, L - 1 : L - 1 + N]
    Gf = scipy.fft.rfft(Gam[::-1].transpose(1, 2, 0), nfft, axis=2)
    step = nfft - L + 1  # the outputs of one block
    out = np.empty((m, N))
    for k0 in range(0, N, step):  # (the transform pads the last blocks with zeros)
        seg = scipy.fft.rfft(W[:, k0 : k0 + nfft], nfft, axis=1)
        y = scipy.fft.irfft(np.einsum("cf,cif->if", seg, Gf), nfft, axis=1)
        n = min(step, N - k0)
        out[:, k0 : k0 + n] = y[:, L - 1 : L - 1 + n]
    return out


def _observed_precision(S: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """``S^-1`` of the rows ``ok`` observed, zero on the missing ones (p, p)."""
    Mi = np.zeros(S.shape)
    if ok.any():
        Mi[np.ix_(ok, ok)] = np.linalg.inv(S[np.ix_(ok, ok)])
    return Mi


def _observed_information(
    Gam: np.ndarray, GS: np.ndarray, ss: SteadyState, observed: np.ndarray | None, N: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The information ``C(k)`` of a step at each sample, exact where its signature is cut
    by the end of the record or meets a missing marker.

    Returns ``(Ccum, special, pos, C_sp, Cinv_sp, gap_t)``: cumulative information over
    the signature, the samples with their own ``C(k)``, their index into ``C_sp`` (that
    information) and ``Cinv_sp`` (its pseudo-inverse) and the samples with a missing
    marker. ``GS`` is ``S^-1 Gamma_j``.
    """
    L, p, m = Gam.shape
    Si = np.linalg.inv(ss.S)
    Ccum = np.concatenate(
        [np.zeros((1, m, m)), np.cumsum(np.einsum("jci,jck->jik", Gam, GS), axis=0)]
    )
    special = np.zeros(N, dtype=bool)
    special[max(0, N - L) :] = True
    gap_t = np.empty(0, dtype=np.intp)
    if observed is not None and not np.all(observed):
        gap_t = np.flatnonzero(~np.all(observed, axis=0))
        for tau in gap_t:
            special[max(0, tau - L + 1) : tau + 1] = True
    sp = np.flatnonzero(special)
    pos = np.full(N, -1, dtype=np.intp)
    pos[sp] = np.arange(sp.size)
    C_sp = Ccum[np.minimum(L, N - sp)].copy()
    # the information the missing rows would have given, per lag: over a run [a, b) of
    # samples with the same rows missing, a step at k loses the lags a - k .. b - 1 - k
    # of it, a difference of its prefix sums over the lags
    psi: dict[bytes, np.ndarray] = {}
    if gap_t.size:
        keys = [observed[:, tau].tobytes() for tau in gap_t.tolist()]
        cuts = [0] + [
            i
            for i in range(1, gap_t.size)
            if gap_t[i] != gap_t[i - 1] + 1 or keys[i] != keys[i - 1]
        ]
        for c0, c1 in zip(cuts, [*cuts[1:], gap_t.size], strict=True):
            key = keys[c0]
            if key not in psi:
                M = _observed_precision(ss.S, observed[:, gap_t[c0]])
                lost = np.swapaxes(Gam, 1, 2) @ ((Si - M) @ Gam)
                psi[key] = np.concatenate([np.zeros((1, m, m)), np.cumsum(lost, axis=0)])
            a, b = int(gap_t[c0]), int(gap_t[c1 - 1]) + 1
            ks = np.arange(max(0, a - L + 1), b)
            C_sp[pos[ks]] -= psi[key][np.minimum(b - ks, L)] - psi[key][np.maximum(a - ks, 0)]
    return Ccum, special, pos, C_sp, np.linalg.pinv(C_sp, hermitian=True), gap_t


def start_offset(
    model: AugmentedModel,
    ss: SteadyState,
    whitened: np.ndarray,
    observed: np.ndarray | None = None,
    E: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares offset of the prior mean at sample 0, and its covariance.

    Parameters
    ----------
    model, ss : AugmentedModel, SteadyState
        The filter whose innovations are given (run from the prior mean to correct).
    whitened : numpy.ndarray, shape (5, N)
        Its whitened innovations (zero where a marker is missing).
    observed : numpy.ndarray of bool, shape (5, N), optional
        Which marker samples were measured.
    E : numpy.ndarray, shape (n_states, m), optional
        The directions of the offset (columns); default the force states
        (``model.chain``), e.g. the identity for the whole state.

    Returns
    -------
    delta : numpy.ndarray, shape (m,)
        Offset along ``E`` (the force states: ``theta`` and ``theta'`` in N and N/s).
    cov : numpy.ndarray, shape (m, m)
        Its covariance (pseudo-inverse of the information).
    """
    N = whitened.shape[1]
    Gam = signatures(model, ss, N, model.chain if E is None else E)
    L = min(Gam.shape[0], N)
    Gam = Gam[:L]
    Si = np.linalg.inv(ss.S)
    W = whitened[:, :L]
    d = np.einsum("jci,cj->i", Gam, W)
    C = np.einsum("jci,cd,jdk->ik", Gam, Si, Gam)
    if observed is not None:  # the samples with a missing marker: their rows' information
        for j in np.flatnonzero(~np.all(observed[:, :L], axis=0)):
            ok = observed[:, j]
            C -= Gam[j].T @ Si @ Gam[j]
            if ok.any():
                C += Gam[j, ok].T @ np.linalg.solve(ss.S[np.ix_(ok, ok)], Gam[j, ok])
    cov = np.linalg.pinv(C, hermitian=True)
    return cov @ d, cov


def size_covariance(
    model: AugmentedModel,
    ss: SteadyState,
    samples: list[int],
    observed: np.ndarray | None,
    N: int,
    bases: list[np.ndarray] | None = None,
) -> list[tuple[list[int], np.ndarray]]:
    """Covariance of the steps' sizes given their times, jointly, at the filter ``ss``.

    The sizes are the generalised least-squares fit of the steps' signatures to the
    innovations, so their covariance is the inverse of the information matrix whose
    blocks are ``C(k_a)`` (:func:`_observed_information`: cut at the end of the record,
    without the missing markers' rows) and, for two steps ``m = k_b - k_a`` samples apart,
    ``sum_i Gamma_{i+m}' S^-1 Gamma_i`` (the overlap of their signatures; the missing
    rows are not taken out of it). Steps more than a signature apart share no
    information: the steps are split where that happens, and a chain longer than
    :data:`MAX_JOINT` steps gets, per step, the covariance given the others.

    Parameters
    ----------
    model, ss : AugmentedModel, SteadyState
        The model and the steady-state filter (the one the estimate is smoothed with).
    samples : list of int
        The steps' times, increasing.
    observed : numpy.ndarray of bool, shape (5, N), optional
        Which marker samples were measured (all when None).
    N : int
        Samples in the record.
    bases : list of numpy.ndarray, optional
        The directions ``B_a`` (4, m_a) each size lies along (:attr:`Step.directions`);
        the fit is then of the coefficients ``c_a`` of ``size_a = B_a c_a``, its
        information ``B_a' I_ab B_b``. Free sizes (the identity) when None.

    Returns
    -------
    list of (list of int, numpy.ndarray)
        Groups of steps (indices into ``samples``) and their joint covariance
        ``(4 m, 4 m)`` (N^2), in time order.
    """
    if not samples:
        return []
    if bases is None:
        bases = [np.eye(N_F)] * len(samples)
    Gam = signatures(model, ss, N)
    L = Gam.shape[0]
    GS = np.einsum("cd,jdk->jck", np.linalg.inv(ss.S), Gam)
    Ccum, special, pos, C_sp, _, _ = _observed_information(Gam, GS, ss, observed, N)
    shared: dict[bytes, np.ndarray] = {}

    def inner(B: np.ndarray) -> np.ndarray:
        """The covariance of a step along ``B`` not near an end (shared by all such)."""
        key = B.tobytes()
        if key not in shared:
            shared[key] = _inverse_along(Ccum[L], B)
        return shared[key]

    ks = [int(k) for k in samples]
    cuts = [0] + [i for i in range(1, len(ks)) if ks[i] - ks[i - 1] >= L] + [len(ks)]
    out = []
    for c0, c1 in zip(cuts[:-1], cuts[1:], strict=True):
        group = list(range(c0, c1))
        if len(group) > MAX_JOINT:  # each given the others
            for i in group:
                if special[ks[i]]:
                    out.append(([i], _inverse_along(C_sp[pos[ks[i]]], bases[i])))
                else:  # one array per set of directions (the bands key their terms on it)
                    out.append(([i], inner(bases[i])))
            continue
        n = len(group)
        info = np.zeros((N_F * n, N_F * n))
        for a, ia in enumerate(group):
            info[N_F * a : N_F * (a + 1), N_F * a : N_F * (a + 1)] = _own(
                Ccum, special, pos, C_sp, ks[ia], L
            )
            for b in range(a + 1, n):
                m = ks[group[b]] - ks[ia]
                top = min(L - m, N - ks[group[b]])
                if top <= 0:
                    break
                cross = np.einsum("jci,jck->ik", Gam[m : m + top], GS[:top])
                info[N_F * a : N_F * (a + 1), N_F * b : N_F * (b + 1)] = cross
                info[N_F * b : N_F * (b + 1), N_F * a : N_F * (a + 1)] = cross.T
        Bg = scipy.linalg.block_diag(*[bases[i] for i in group])  # (4 n, sum m_a)
        cov = _inverse_along(info, Bg)
        out.append((group, cov))
    return out


def _inverse_along(C: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``B (B' C B)^+ B'``: with ``C`` the information of free sizes, the covariance of
    sizes that lie along the columns of ``B`` (and, times the scores, their fit)."""
    return B @ np.linalg.pinv(B.T @ C @ B, hermitian=True) @ B.T


def _own(
    Ccum: np.ndarray, special: np.ndarray, pos: np.ndarray, C_sp: np.ndarray, k: int, L: int
) -> np.ndarray:
    """The information ``C(k)`` of one step (4, 4)."""
    return C_sp[pos[k]] if special[k] else Ccum[L]


def _merge(
    found: dict[int, np.ndarray], dirs: dict[int, set[int]], sep: int
) -> tuple[dict[int, np.ndarray], dict[int, set[int]]]:
    """Steps within ``sep`` samples of each other as one: the sizes summed and the
    directions joined, at the time of the larger (a step between samples is found at
    both; its time posterior covers it)."""
    out: dict[int, np.ndarray] = {}
    out_dirs: dict[int, set[int]] = {}
    last = None
    for k in sorted(found):
        nu = np.asarray(found[k], float)
        if last is not None and k - last <= sep:
            keep = last if np.linalg.norm(out[last]) >= np.linalg.norm(nu) else k
            total = out.pop(last) + nu
            joined = out_dirs.pop(last) | dirs.get(k, set())
            out[keep], out_dirs[keep] = total, joined
            last = keep
        else:
            out[k], out_dirs[k] = nu, set(dirs.get(k, set()))
            last = k
    return out, out_dirs


def detection_level(alpha: float, N: int, n_directions: int | None = None) -> float:
    """The tail probability a step's statistic must fall below in a record of ``N``
    samples: ``alpha / (H (N - 1))``, Bonferroni over the ``N - 1`` candidate samples and
    the ``H`` hypotheses at each (one free step, or one per direction when
    ``n_directions`` are given), a family-wise false-alarm probability ``alpha`` per
    record.

    Parameters
    ----------
    alpha : float
        Family-wise false-alarm probability over the record.
    N : int
        Samples in the record.
    n_directions : int, optional
        Number of step directions (free steps when None).

    Returns
    -------
    float
    """
    H = 1 if n_directions is None else n_directions
    return alpha / (H * max(N - 1, 1))


def detection_threshold(alpha: float, N: int, n_directions: int | None = None) -> float:
    """The statistic a step must exceed in a record of ``N`` samples: the quantile at
    :func:`detection_level` of chi^2 with 4 degrees of freedom for a free step, with 1
    along one direction.

    Parameters
    ----------
    alpha, N, n_directions : float, int, int or None
        As for :func:`detection_level`.

    Returns
    -------
    float
    """
    df = N_F if n_directions is None else 1
    return float(scipy.stats.chi2.isf(detection_level(alpha, N, n_directions), df=df))


#: Nodal directions of a step: one element force (f1, f2, f3 or f4 alone: P11, P12 or
#: P21, P22 or P31, P32) or one active part's balanced force (P1, P2, P3 of eq. 5).
STEP_DIRECTIONS = np.hstack([np.eye(N_F), BALANCED_MAP])
STEP_DIRECTIONS.setflags(write=False)
#: What steps along each of :data:`STEP_DIRECTIONS`.
STEP_DIRECTION_NAMES = ("f1", "f2", "f3", "f4", "P1", "P2", "P3")


def step_kind(step: Step, T: np.ndarray) -> str:
    """What a step changes: the names of its directions joined by ``+`` (``"f4"``,
    ``"P2+P3"``), or ``"free"`` for a step of all four components.

    Parameters
    ----------
    step : Step
        The step.
    T : numpy.ndarray, shape (4, 4)
        The model's basis (nodal forces ``f = T theta``).

    Returns
    -------
    str
    """
    D = T @ step.directions
    if D.shape[1] >= N_F:
        return "free"
    unit = STEP_DIRECTIONS / np.linalg.norm(STEP_DIRECTIONS, axis=0)
    match = np.abs(unit.T @ (D / np.linalg.norm(D, axis=0)))  # |cos| of each pair
    return "+".join(STEP_DIRECTION_NAMES[int(i)] for i in np.argmax(match, axis=0))


def step_directions(model: AugmentedModel) -> np.ndarray:
    """The step directions :data:`STEP_DIRECTIONS` in the model's components (unit columns).

    Parameters
    ----------
    model : AugmentedModel
        The model (its basis ``T``).

    Returns
    -------
    numpy.ndarray, shape (4, 7)
    """
    U = np.linalg.solve(model.T, STEP_DIRECTIONS)
    return U / np.linalg.norm(U, axis=0)


def detect_steps(
    model: AugmentedModel,
    ss: SteadyState,
    whitened: np.ndarray,
    alpha: float,
    observed: np.ndarray | None = None,
    directions: np.ndarray | None = None,
) -> list[Step]:
    """Generalised-likelihood-ratio detection of steps, with their uncertainty.

    Steps are taken greedily, largest statistic first; each one is removed from the
    innovations and the statistic updated around it (through the signature's
    autocorrelation ``R(m)``, or by correlating the innovations again near the end of
    the record and near a missing marker), until no statistic exceeds the threshold.
    Two steps closer than :data:`TIME_WINDOW` are kept only if they beat one step at a
    free time (with the pair's own information near the end and near gaps). Then, with
    every other step removed, the statistic of each step over the neighbouring samples
    gives the posterior of its time.

    Parameters
    ----------
    model, ss : AugmentedModel, SteadyState
        The filter whose innovations are given.
    whitened : numpy.ndarray, shape (5, N)
        The filter's whitened innovations ``S_k^-1 e_k`` (1/m; zero where a marker is
        missing), e.g. :attr:`myochain.estimation.StateEstimate.whitened`.
    alpha : float
        Family-wise false-alarm probability over the record (Bonferroni over samples).
    observed : numpy.ndarray of bool, shape (5, N), optional
        Which marker samples were measured (all when omitted). A missing one carries no
        innovation: it is left out of the statistic's information ``C(k)`` (with the
        steady innovation covariance of the rows observed there) and of the removal of a
        step's signature.
    directions : numpy.ndarray, shape (4, m), optional
        Steps along these directions of the components only (columns, e.g.
        :func:`step_directions`): the statistic at each sample is the largest over the
        directions of ``(u' d)^2 / (u' C u)`` (chi^2 with one degree of freedom), the
        threshold is Bonferroni-corrected over the samples and the directions, and steps
        along several directions at one sample are found one after the other. Free steps
        (4 degrees of freedom) when None.

    Returns
    -------
    list of Step
        In time order.
    """
    p, N = whitened.shape
    Gam = signatures(model, ss, N)
    L = Gam.shape[0]
    Si = np.linalg.inv(ss.S)
    W = np.array(whitened, dtype=float)
    d = _correlate(W, Gam)
    GS = np.einsum("cd,jdk->jck", Si, Gam)  # S^-1 Gamma_j
    GS_rows = GS.reshape(L * p, N_F)  # the same, one row per (lag, marker): one product

    def signature(first: int, stop: int, size: np.ndarray) -> np.ndarray:
        """Whitened innovations (p, stop - first) of a step ``size`` at its lags
        ``first .. stop - 1``."""
        return (GS_rows[first * p : stop * p] @ size).reshape(stop - first, p).T

    Ccum, special, pos, C_sp, Cinv_sp, gap_t = _observed_information(Gam, GS, ss, observed, N)
    # R[m] = sum_{j < L - m} Gamma_j^T S^-1 Gamma_{j+m}, by FFT over j
    nfft = scipy.fft.next_fast_len(2 * L, real=True)
    Ga = scipy.fft.rfft(Gam, nfft, axis=0)
    Gb = scipy.fft.rfft(GS, nfft, axis=0)
    R = scipy.fft.irfft(np.einsum("fci,fck->fik", Ga.conj(), Gb), nfft, axis=0)[:L]
    R_rows = np.ascontiguousarray(R).reshape(L * N_F, N_F)  # R(m) u as one product
    RT_rows = np.ascontiguousarray(np.swapaxes(R, 1, 2)).reshape(L * N_F, N_F)  # R(m)' u
    Cinv_full = np.linalg.pinv(Ccum[L], hermitian=True)
    missing = None if observed is None else ~np.asarray(observed, dtype=bool)
    gap_mark = np.zeros(N + 1, dtype=np.intp)
    gap_mark[gap_t + 1] = 1
    gap_count = np.cumsum(gap_mark)  # gap samples before each index
    # the samples within GAP_MARGIN of a gap sample (a table: the test runs per step)
    by_gap = np.zeros(N, dtype=bool)
    if gap_t.size:
        edge = np.zeros(N + 1, dtype=np.intp)
        np.add.at(edge, np.maximum(gap_t - GAP_MARGIN, 0), 1)
        np.add.at(edge, np.minimum(gap_t + GAP_MARGIN + 1, N), -1)
        by_gap = np.cumsum(edge[:N]) > 0

    def cinv(k: int) -> np.ndarray:
        return Cinv_sp[pos[k]] if special[k] else Cinv_full

    def info(k: int) -> np.ndarray:
        """The information ``C(k)`` of a step at k (4, 4)."""
        return _own(Ccum, special, pos, C_sp, k, L)

    U = None if directions is None else np.asarray(directions, dtype=float)
    if U is not None:  # u' C(k) u per direction: every sample's, and the special ones'
        uCu_full = np.einsum("im,ij,jm->m", U, Ccum[L], U)
        uCu_sp = np.einsum("im,kij,jm->km", U, C_sp, U)
        tiny = 1e-12 * float(uCu_full.max())
        # 1 / (u' C u), zero where a direction carries no information
        inv_full = np.where(uCu_full > tiny, 1.0 / np.maximum(uCu_full, tiny), 0.0)[:, None]
        inv_sp = np.where(uCu_sp > tiny, 1.0 / np.maximum(uCu_sp, tiny), 0.0)
        UT = np.ascontiguousarray(U.T)
        UT_scaled = UT * np.sqrt(inv_full)

    def along(dd: np.ndarray, lo: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The statistic of a step along each direction (m, n), ``u' d`` and
        ``1 / (u' C u)`` there (zero where the direction carries no information)."""
        proj = UT @ dd
        ks = np.flatnonzero(special[lo : lo + dd.shape[1]])
        if not ks.size:
            return proj * proj * inv_full, proj, inv_full
        inv = np.repeat(inv_full, dd.shape[1], axis=1)
        inv[:, ks] = inv_sp[pos[lo + ks]].T
        return proj * proj * inv, proj, inv

    def free_statistic(dd: np.ndarray, lo: int) -> np.ndarray:
        """``d' C(k)^-1 d`` for the columns ``dd`` of samples ``lo, lo + 1, ..``."""
        out = np.sum(dd * (Cinv_full @ dd), axis=0)
        ks = np.flatnonzero(special[lo : lo + dd.shape[1]])
        if ks.size:
            out[ks] = np.einsum("ik,kij,jk->k", dd[:, ks], Cinv_sp[pos[lo + ks]], dd[:, ks])
        return out

    def statistic_of(dd: np.ndarray, lo: int) -> np.ndarray:
        """The statistic of a step at each column of ``dd``: ``d' C(k)^-1 d`` for a free
        step, the largest ``(u' d)^2 / (u' C(k) u)`` over the directions."""
        if U is None:
            return free_statistic(dd, lo)
        if special[lo : lo + dd.shape[1]].any():
            return along(dd, lo)[0].max(axis=0)
        x = UT_scaled @ dd  # (u' d)^2 / (u' C u) with the scale inside the directions
        return np.multiply(x, x, out=x).max(axis=0)

    def size_at(k: int, dk: np.ndarray, more: bool = False) -> tuple[np.ndarray, set[int]]:
        """The least-squares step at k from ``d(k)``, and its directions: free, or along
        the direction of the largest statistic (with ``more``, then each further direction
        whose gain in the statistic exceeds the threshold: a step of several element
        forces at once)."""
        if U is None:
            return cinv(k) @ dk, {FREE}
        if special[k]:
            first = along(dk[:, None], k)[0][:, 0]
        else:  # (along's statistic away from the ends and gaps, without its checks)
            proj = UT @ dk[:, None]
            first = (proj * proj * inv_full)[:, 0]
        chosen = {int(np.argmax(first))}
        while more and len(chosen) < N_F:
            # the gain of each further direction given the chosen ones (Schur complement):
            # (u' r)^2 / (u' (C - C P C) u), r = d - C P d, P the chosen ones' projector
            Ck, P, ok, den, idx = schur(k, frozenset(chosen))
            r = dk - Ck @ (P @ dk)
            gain = np.where(ok, (UT @ r) ** 2 / den, 0.0)
            gain[idx] = 0.0
            # the first of the directions whose gain equals the largest up to rounding
            # (after f1, the balanced P1 adds what f2 adds): the names do not depend on it
            j = int(np.flatnonzero(gain >= gain.max() * (1.0 - TIE))[0])
            if gain[j] <= threshold:
                break
            chosen.add(j)
        return projector(k, basis_of(chosen)) @ dk, chosen

    schurs: dict[tuple[int, frozenset[int]], tuple] = {}

    def schur(k: int, chosen: frozenset[int]) -> tuple:
        """``C(k)``, the projector ``P`` of the directions ``chosen``, which directions carry
        information given them, the Schur denominators ``u' (C(k) - C(k) P C(k)) u`` per
        direction (at least ``tiny``) and the chosen ones' indices (one tuple per set away
        from the ends and gaps)."""
        key = (k if special[k] else -1, chosen)
        if key not in schurs:
            Ck = info(k)
            P = projector(k, basis_of(set(chosen)))
            den = np.einsum("mi,ij,mj->m", UT, Ck - Ck @ P @ Ck, UT)
            schurs[key] = Ck, P, den > tiny, np.maximum(den, tiny), sorted(chosen)
        return schurs[key]

    bases: dict[frozenset[int], np.ndarray] = {}

    def basis_of(ds: set[int]) -> np.ndarray:
        """The directions (4, m) of a set of them (the identity for a free step, or when
        they span all four components)."""
        key = frozenset(ds)
        if key not in bases:
            full = U is None or FREE in ds or len(ds) >= N_F
            bases[key] = np.eye(N_F) if full else U[:, sorted(ds)]
        return bases[key]

    def basis(k: int) -> np.ndarray:
        """The directions (4, m_k) of the step found at k."""
        return basis_of(dirs[k])

    projectors: dict[tuple[int, bytes], np.ndarray] = {}

    def projector(k: int | None, B: np.ndarray) -> np.ndarray:
        """``B (B' C(k) B)^+ B'`` (4, 4): times ``d(k)`` the least-squares step at k along
        the directions ``B``, and that step's covariance given its time (one array per
        set of directions away from the ends and gaps, ``k`` None: the bands key their
        terms on it; near the ends and gaps one per sample and set, made once: the
        tests of a window near a gap ask for the same ones many times)."""
        if k is not None and special[k]:
            return special_projectors(np.array([k]), B)[0]
        key = (-1, B.tobytes())
        if key not in projectors:
            projectors[key] = _inverse_along(Ccum[L], B)
        return projectors[key]

    def special_projectors(ks: np.ndarray, B: np.ndarray) -> np.ndarray:
        """:func:`projector` of the special samples ``ks`` (m, 4, 4), those not made yet
        in one stacked pseudo-inverse."""
        key = B.tobytes()
        new = [k for k in ks.tolist() if (k, key) not in projectors]
        if new:
            C = C_sp[pos[new]]
            made = B @ np.linalg.pinv(B.T @ C @ B, hermitian=True) @ B.T
            projectors.update(zip(((k, key) for k in new), made, strict=True))
        return np.stack([projectors[(k, key)] for k in ks.tolist()])

    def statistic_in(dd: np.ndarray, lo: int, B: np.ndarray) -> np.ndarray:
        """``d' B (B' C(k) B)^+ B' d`` for the columns ``dd``: a step along ``B``."""
        out = np.sum(dd * (projector(None, B) @ dd), axis=0)
        sp = np.flatnonzero(special[lo : lo + dd.shape[1]])
        if sp.size:
            ds = dd[:, sp]
            out[sp] = np.einsum("ik,kij,jk->k", ds, special_projectors(lo + sp, B), ds)
        return out

    def statistic(lo: int, hi: int) -> np.ndarray:
        return statistic_of(d[:, lo:hi], lo)

    def step_effect(k: int, nu: np.ndarray, lo: int, hi: int) -> np.ndarray:
        """What a step nu at k adds to d on [lo, hi) (signature inside the record): (4, n),
        or (4, n, m) for m steps ``nu`` (4, m) at k."""
        more = nu.shape[1:]
        out = np.zeros((N_F, hi - lo, *more))
        a, e = max(lo, k), min(hi, k + L)  # the signature ends at its cut, L lags
        if a < e:
            ahead = R_rows[(a - k) * N_F : (e - k) * N_F] @ nu
            out[:, a - lo : e - lo] = ahead.reshape(-1, N_F, *more).swapaxes(0, 1)
        b0, b = max(lo, k - L + 1), min(hi, k)  # before k: lags k - j = 1 .. L - 1
        if b0 < b:  # sample j reads R(k - j)' nu: the lags k - b0 .. k - b + 1, reversed
            back = RT_rows[(k - b + 1) * N_F : (k - b0 + 1) * N_F] @ nu
            out[:, b0 - lo : b - lo] = back.reshape(-1, N_F, *more)[::-1].swapaxes(0, 1)
        return out

    def take_out(k: int, nu: np.ndarray) -> None:
        """``d`` less what a step nu at k adds to it, in place (signature inside the
        record; less what it would have given at missing values, which carry none)."""
        lo, hi = max(1, k - L + 1), min(N, k + L)
        if gap_count[min(N, hi + L - 1)] != gap_count[lo]:
            d[:, lo:hi] -= step_effect(k, nu, lo, hi) - missing_effect([(k, nu)], lo, hi)
            return
        a, e = k, hi
        d[:, a:e] -= (R_rows[: (e - k) * N_F] @ nu).reshape(-1, N_F).T
        if lo < k:  # before k: sample j reads R(k - j)' nu
            d[:, lo:k] -= (RT_rows[N_F : (k - lo + 1) * N_F] @ nu).reshape(-1, N_F)[::-1].T

    # W is read again only near the end of the record, where steps are not inside (their
    # correlations are recomputed): within 3 L of the end (a step's reach, its
    # neighbours' and the time window); before that its updates are skipped
    w_read = max(0, N - 3 * L - 4 * TIME_WINDOW)

    def unsign(k: int, nu: np.ndarray) -> None:
        """``W`` less the whitened signature of a step nu at k, where it is read."""
        a, e = max(k, w_read), min(N, k + L)
        if a < e:
            W[:, a:e] -= signature(a - k, e - k, nu)
            if missing is not None:
                W[:, a:e][missing[:, a:e]] = 0.0

    if missing is not None:  # the missing values in time order: (sample, row)
        miss_t, miss_c = np.nonzero(missing.T)
    else:
        miss_t = miss_c = np.empty(0, dtype=np.intp)

    def missing_effect(sized: list[tuple[int, np.ndarray]], lo: int, hi: int) -> np.ndarray:
        """What the signatures of the steps ``sized`` (sample, size) would have added to d on
        [lo, hi) at the missing values, which carry none: subtracted from
        :func:`step_effect` it gives the correlation of the masked signatures exactly,
        by one short convolution per marker with missing values instead of a
        correlation of the whole segment."""
        out = np.zeros((N_F, hi - lo))
        i0, i1 = np.searchsorted(miss_t, [lo, min(N, hi + L - 1)])
        if i0 == i1:
            return out
        t, c = miss_t[i0:i1], miss_c[i0:i1]
        v = np.zeros(t.size)  # the whitened signatures at the missing values
        for k, nu in sized:
            lag = t - k
            ok = (lag >= 0) & (lag < L)
            if ok.any():
                v[ok] += GS[lag[ok], c[ok]] @ nu
        for row in np.unique(c):  # per marker: its values against its signature rows
            sel = c == row
            tr, vr = t[sel], v[sel]
            t0, span = int(tr[0]), int(tr[-1]) - int(tr[0]) + 1
            dense = np.zeros(span)
            dense[tr - t0] = vr
            # sum_a dense[a] Gam[t0 + a - j] for j = t1 (= t0 + span - 1) down to t0 - L + 1
            if span * L <= _DIRECT_CONVOLUTION:
                conv = np.stack([np.convolve(Gam[:, row, i], dense[::-1]) for i in range(N_F)])
            else:  # (values missing over much of a signature: by FFT, the four at once)
                conv = scipy.signal.fftconvolve(Gam[:, row].T, dense[None, ::-1], axes=1)
            conv = conv[:, ::-1]
            j0 = t0 - L + 1  # the first sample conv covers
            a0, a1 = max(lo, j0), min(hi, t0 + span)
            if a0 < a1:
                out[:, a0 - lo : a1 - lo] += conv[:, a0 - j0 : a1 - j0]
        return out

    def inside(k: int) -> bool:
        """Whether a step at k has all L lags of its signature inside the record."""
        return k + L <= N

    def restored(ks: list[int], lo: int, hi: int) -> np.ndarray:
        """``d`` on [lo, hi) with the found steps at ``ks`` added back: through ``R``,
        less what their signatures would have given at missing values, where the
        signatures are inside the record; else by correlating the innovations with those
        steps' signatures restored (masked where a marker is missing)."""
        top = min(N, hi + L - 1)
        if all(inside(k) for k in ks):
            out = d[:, lo:hi] + sum(step_effect(k, found[k], lo, hi) for k in ks)
            if gap_count[top] != gap_count[lo]:
                out -= missing_effect([(k, found[k]) for k in ks], lo, hi)
            return out
        Wk = W[:, lo:top].copy()
        for k in ks:
            a, e = max(lo, k), min(top, k + L)
            Wk[:, a - lo : e - lo] += signature(a - k, e - k, found[k])
        if missing is not None:
            Wk[missing[:, lo:top]] = 0.0
        return _correlate(Wk, Gam)[:, : hi - lo]

    precisions: dict[bytes, np.ndarray] = {}  # per pattern of observed rows

    pairs: dict[tuple[int, int], np.ndarray] = {}

    def pair_information(a: int, b: int) -> np.ndarray:
        """Information (8, 8) of steps at a and b jointly: from ``Ccum`` and ``R`` where
        both signatures are inside the record, less what the missing rows would have
        given at the samples of a gap; else summed over their observed samples. Made
        once per pair (the pair tests and the direction fits ask for the same ones; near
        the end and the gaps each costs a sum over two signatures)."""
        if (a, b) not in pairs:
            pairs[(a, b)] = _pair_information(a, b)
        return pairs[(a, b)]

    def _pair_information(a: int, b: int) -> np.ndarray:
        m = b - a
        if b + L <= N:
            info = np.block([[Ccum[L], R[m].T], [R[m], Ccum[L]]])
            if not (special[a] or special[b]):
                return info
            i0, i1 = np.searchsorted(gap_t, [a, a + L + m])
            js = gap_t[i0:i1] - a  # lags of the samples with a missing row
            G2 = np.zeros((js.size, p, 2 * N_F))
            in_a = js < L
            G2[in_a, :, :N_F] = Gam[js[in_a]]
            jb = js - m
            in_b = (jb >= 0) & (jb < L)
            G2[in_b, :, N_F:] = Gam[jb[in_b]]
            seen = ~missing[:, a + js]
            for key in {seen[:, j].tobytes() for j in range(js.size)}:
                ok = np.frombuffer(key, dtype=bool)
                if key not in precisions:
                    precisions[key] = _observed_precision(ss.S, ok)
                sel = (seen == ok[:, None]).all(axis=0)
                lost = (precisions[key] - Si) @ G2[sel]  # minus the missing rows' share
                info += np.tensordot(G2[sel], lost, axes=([0, 1], [0, 1]))
            return info
        e = min(N, a + L + m)
        G2 = np.zeros((e - a, p, 2 * N_F))
        G2[: min(L, e - a), :, :N_F] = Gam[: min(L, e - a)]
        G2[m : m + min(L, e - b), :, N_F:] = Gam[: min(L, e - b)]
        # (sums over the samples as one product each: the signatures span up to 2 L)
        WG = np.tensordot(G2, Si, axes=([1], [1])).transpose(0, 2, 1)  # S^-1 G2_j
        if missing is not None:
            js = np.flatnonzero(missing[:, a:e].any(axis=0))
            seen = ~missing[:, a + js]  # observed rows, one column per such sample
            for key in {seen[:, j].tobytes() for j in range(js.size)}:
                ok = np.frombuffer(key, dtype=bool)
                if key not in precisions:
                    precisions[key] = _observed_precision(ss.S, ok)
                sel = js[(seen == ok[:, None]).all(axis=0)]
                WG[sel] = precisions[key] @ G2[sel]  # zero on the missing rows
        return np.tensordot(G2, WG, axes=([0, 1], [0, 1]))

    threshold = detection_threshold(alpha, N, None if U is None else U.shape[1])
    found: dict[int, np.ndarray] = {}
    dirs: dict[int, set[int]] = {}
    touched: list[int] = []  # samples of the steps changed in a pass of the refinement
    B = 1024
    nblocks = -(-N // B)

    def size_along(k: int, dk: np.ndarray, ds: set[int]) -> np.ndarray:
        """The least-squares step at k along the directions ``ds`` from ``d(k)``."""
        return projector(k, basis_of(ds)) @ dk

    # R(o) after a step and R(-o)' before it, for the offsets -TIME_WINDOW .. TIME_WINDOW
    # (zero from the signature's length on)
    R_pad = np.zeros((TIME_WINDOW + 1, N_F, N_F))
    R_pad[: min(L, TIME_WINDOW + 1)] = R[: min(L, TIME_WINDOW + 1)]
    R_win = np.concatenate([np.swapaxes(R_pad[:0:-1], 1, 2), R_pad])
    own_kernels: dict[frozenset[int], np.ndarray] = {}

    def own_kernel(ds: frozenset[int]) -> np.ndarray:
        """``u_j' R(o) P_(ds - j)`` (len(ds), 2 TIME_WINDOW + 1, 4) for each direction j of
        ``ds`` (sorted): times ``d(k)``, what the step at k along the other directions adds
        to j's correlation at offset o (steps away from the ends and gaps)."""
        if ds not in own_kernels:
            js = sorted(ds)
            Po = np.stack([projector(None, basis_of(set(ds) - {j})) for j in js])
            own_kernels[ds] = np.einsum("ji,oik,jkl->jol", UT[js], R_win, Po)
        return own_kernels[ds]

    def own_time(k: int, ds: set[int], dk: np.ndarray, lo: int) -> set[int]:
        """Of the directions ``ds`` of a step at k, those whose statistic, the others
        fitted at k, peaks within :data:`MIN_SEPARATION` of k in the window ``dk`` (from
        ``lo``): a direction that peaks elsewhere is a share of a step at that time."""
        js = sorted(ds)
        # the step at k along the other directions, for each direction j: its effect on
        # the window, and j's statistic with it removed
        stat_k, proj, inv = along(dk, lo)
        if not special[k] and lo == k - TIME_WINDOW and dk.shape[1] == 2 * TIME_WINDOW + 1:
            # the whole window: u_j' R(t - k) P_(ds - j) d(k), one array per set
            rest = proj[js] - own_kernel(frozenset(ds)) @ dk[:, k - lo]
        else:
            others = np.stack([size_along(k, dk[:, k - lo], ds - {j}) for j in js], axis=1)
            effect = step_effect(k, others, lo, lo + dk.shape[1])  # (4, n, len(js))
            rest = proj[js] - np.einsum("ji,inj->jn", UT[js], effect)
        peaks = lo + np.argmax(rest * rest * inv[js], axis=1)
        keep = {j for j, peak in zip(js, peaks, strict=True) if abs(peak - k) <= MIN_SEPARATION}
        return keep or {max(ds, key=lambda j: stat_k[j, k - lo])}

    # the statistic of a step at each sample with the found ones removed, kept up to date
    # by every change (held at zero at the first sample, which belongs to the prior, and
    # near a gap with a step: one step per gap), and its maxima per block of B samples
    stat = np.zeros(N)
    bmax = np.full(nblocks, -np.inf)

    def hold(k: int) -> None:
        """The statistic held at zero near the gap next to a step at k (if any): the rest
        of its signature there is no new step (until a step nearby changes it again)."""
        if not by_gap[k]:
            return
        close = gap_t[np.abs(gap_t - k) <= GAP_MARGIN]
        g0, g1 = max(0, int(close[0]) - GAP_MARGIN), min(N, int(close[-1]) + GAP_MARGIN + 1)
        stat[g0:g1] = 0.0
        for bb in range(g0 // B, (g1 - 1) // B + 1):
            bmax[bb] = stat[bb * B : (bb + 1) * B].max()

    def refresh(lo: int, hi: int) -> None:
        """The statistic and the block maxima on [lo, hi) again."""
        lo, hi = max(0, lo), min(N, hi)
        stat[lo:hi] = statistic(lo, hi)
        stat[0] = 0.0
        for bb in range(lo // B, (hi - 1) // B + 1):
            bmax[bb] = stat[bb * B : (bb + 1) * B].max()

    def add_steps() -> int:
        """Take steps greedily, largest statistic first, while one exceeds the threshold
        (one per gap: the statistic near a gap with a step is held at zero); the number
        taken (their samples appended to ``touched``)."""
        for k in found:
            hold(k)
        taken = 0
        for _ in range(max(1, N // 20)):  # at most one step per 20 samples
            b = int(np.argmax(bmax))
            if bmax[b] <= threshold:
                break
            taken += 1
            k = b * B + int(np.argmax(stat[b * B : (b + 1) * B]))
            touched.append(k)
            nu, new_dirs = size_at(k, d[:, k], more=True)
            if len(new_dirs) > 1:  # of those, the directions whose statistic peaks at k
                lo_w, hi_w = max(1, k - TIME_WINDOW), min(N, k + TIME_WINDOW + 1)
                new_dirs = own_time(k, new_dirs, d[:, lo_w:hi_w], lo_w)
                nu = size_along(k, d[:, k], new_dirs)
            if U is not None and by_gap[k]:
                # the one step next to a gap is free: no second direction is taken there
                nu, new_dirs = cinv(k) @ d[:, k], {FREE}
            elif k in found and U is not None and not new_dirs <= dirs[k]:
                # another direction at a step's sample: the size refitted along all of
                # its directions (d(k) with the step put back is d(k) + C(k) size)
                Ck = info(k)
                full = d[:, k] + Ck @ found[k]
                nu = projector(k, basis_of(dirs[k] | new_dirs)) @ full - found[k]
            found[k] = found.get(k, 0.0) + nu
            dirs[k] = dirs.get(k, set()) | new_dirs
            lo, hi = max(1, k - L + 1), min(N, k + L)
            unsign(k, nu)  # remove the step's signature
            if inside(k):  # the signature inside the record: through R, less the gaps
                take_out(k, nu)
            else:  # near the end: correlate the corrected innovations again
                seg = _correlate(W[:, lo : min(N, hi + L - 1)], Gam)
                d[:, lo:hi] = seg[:, : hi - lo]
            refresh(lo, hi)
            hold(k)
            if U is None:  # (along directions, another one may step at k too)
                stat[k] = 0.0
                bb = k // B
                bmax[bb] = stat[bb * B : (bb + 1) * B].max()
        return taken

    def replace(olds: tuple[int, ...], tau: int, nu: np.ndarray, tau_dirs: set[int]) -> None:
        """The steps at ``olds`` taken back and one step ``nu`` along ``tau_dirs`` put at
        ``tau`` instead: the innovations ``W``, their correlation ``d`` and the steps."""
        lo, hi = max(1, min(*olds, tau) - L + 1), min(N, max(*olds, tau) + L)
        top = min(N, hi + L - 1)
        exact = all(inside(k) for k in (*olds, tau))
        for k, size in (*((k, found.pop(k)) for k in olds), (tau, -nu)):
            unsign(k, -size)
            if exact:
                klo, khi = max(1, k - L + 1), min(N, k + L)
                d[:, klo:khi] += step_effect(k, size, klo, khi)
                d[:, klo:khi] -= missing_effect([(k, size)], klo, khi)
        if not exact:
            d[:, lo:hi] = _correlate(W[:, lo:top], Gam)[:, : hi - lo]
        for k in olds:
            dirs.pop(k, None)
        found[tau] = found.get(tau, 0.0) + nu  # (tau may be another step's time)
        dirs[tau] = dirs.get(tau, set()) | tau_dirs
        refresh(lo, hi)

    for a0 in range(0, N, 65536):  # (in blocks: the directions' products, 7 rows by N)
        refresh(a0, a0 + 65536)
    add_steps()
    found, dirs = _merge(found, dirs, MIN_SEPARATION)

    def unresolved(a: int, b: int) -> tuple[float, int, tuple[np.ndarray, set[int]]] | None:
        """Two steps at a < b against one at a free time in their window: the excess of
        the pair's statistic over the best single step's, that time, and that step's
        size and directions (None when the pair is not tested)."""
        m = b - a
        if m > TIME_WINDOW or m >= L:
            return None
        lo, hi = max(1, a - TIME_WINDOW), min(N, b + TIME_WINDOW + 1)
        dk = restored([a, b], lo, hi)
        Ba, Bb = basis(a), basis(b)
        B2 = np.zeros((2 * N_F, Ba.shape[1] + Bb.shape[1]))
        B2[:N_F, : Ba.shape[1]], B2[N_F:, Ba.shape[1] :] = Ba, Bb
        G = B2.T @ pair_information(a, b) @ B2
        dd = B2.T @ np.concatenate([dk[:, a - lo], dk[:, b - lo]])
        pair = float(dd @ np.linalg.pinv(G, hermitian=True) @ dd)
        if U is None:  # a free step against the pair: four more parameters
            s1 = free_statistic(dk, lo)
            i = int(np.argmax(s1))
            return pair - float(s1[i]), lo + i, (cinv(lo + i) @ dk[:, i], {FREE})
        # along directions: one step along both steps' directions at one time against
        # the pair (a step of several parts at once, one part timed later by the noise;
        # or one step split by the noise); the pair has one parameter more, the second
        # time. Two steps of one direction each, different ones, are two events: a
        # weakly observable force's step is timed to several samples, and one time for
        # both would take that spread out of its band.
        if len(dirs[a]) == len(dirs[b]) == 1 and dirs[a] != dirs[b]:
            return None
        union = dirs[a] | dirs[b]
        Bu = basis_of(union)
        s1 = statistic_in(dk, lo, Bu)
        i = int(np.argmax(s1))
        one = {FREE} if Bu.shape[1] == N_F else set(union)
        return pair - float(s1[i]), lo + i, (projector(lo + i, Bu) @ dk[:, i], one)

    def joint_system(S: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """The information ``A`` (4 n, 4 n) of free steps at ``S`` (increasing) jointly and
        their scores ``b`` (4 n), the other steps held."""
        lo, hi = S[0], S[-1] + 1
        dk = restored(S, lo, hi)
        n = len(S)
        A = np.zeros((N_F * n, N_F * n))
        for a, ka in enumerate(S):
            A[N_F * a : N_F * (a + 1), N_F * a : N_F * (a + 1)] = info(ka)
            for c in range(a + 1, n):
                if S[c] - ka >= L:
                    break
                X = pair_information(ka, S[c])[:N_F, N_F:]
                A[N_F * a : N_F * (a + 1), N_F * c : N_F * (c + 1)] = X
                A[N_F * c : N_F * (c + 1), N_F * a : N_F * (a + 1)] = X.T
        return A, dk[:, np.asarray(S) - lo].T.reshape(-1)

    def best_direction(
        A: np.ndarray, b: np.ndarray, S: list[int], k: int
    ) -> tuple[set[int], np.ndarray]:
        """The direction of the step at k (in ``S``) with the largest joint statistic of
        the steps of :func:`joint_system`, the others along their directions (and the
        second one too when its statistic is within :data:`AMBIGUOUS` of the first's:
        the step then lies in their span), and the sizes (len(S), 4) of that joint fit. One fit of the others; each direction adds
        one column, its gain ``(v_j - x' w)^2 / (M_jj - x' M_oo^+ x)`` (the Schur
        complement)."""
        at = S.index(k)
        blocks = [U if j == k else basis(j) for j in S]
        Bs = scipy.linalg.block_diag(*blocks)
        M, v = Bs.T @ A @ Bs, Bs.T @ b
        edges = np.cumsum([0] + [B.shape[1] for B in blocks])
        cand = np.arange(edges[at], edges[at + 1])
        o = np.setdiff1d(np.arange(M.shape[0]), cand)
        Mi = np.linalg.pinv(M[np.ix_(o, o)], hermitian=True)
        w = Mi @ v[o]
        X = M[np.ix_(o, cand)]  # (others, directions)
        g = M[cand, cand] - np.einsum("oj,op,pj->j", X, Mi, X)
        r = v[cand] - X.T @ w
        gain = np.where(g > 1e-12 * np.abs(M[cand, cand]).max(), r * r / np.maximum(g, 1e-300), 0.0)
        order = np.argsort(gain)[::-1]
        picks = [int(order[0])]
        if gain[order[1]] >= gain[order[0]] - AMBIGUOUS:  # the data cannot tell the two
            picks.append(int(order[1]))
        sel = np.concatenate([o, cand[picks]])
        coef = np.zeros(M.shape[0])
        coef[sel] = np.linalg.pinv(M[np.ix_(sel, sel)], hermitian=True) @ v[sel]
        return set(picks), (Bs @ coef).reshape(len(S), N_F)

    def settled(k: int, nu: np.ndarray) -> bool:
        """Whether the step at k would move by less than :data:`SETTLED` (its statistic)
        if its size were ``nu``."""
        change = nu - found[k]
        return float(change @ info(k) @ change) < SETTLED

    def choose_directions(visit: Callable[[int], bool]) -> int:
        """Each step's direction (of those ``visit`` accepts) chosen with its neighbours'
        sizes fitted jointly (those within a signature, at most
        :data:`DIRECTION_NEIGHBOURS` either side): the direction of the largest joint
        statistic, and the sizes of that joint fit; the number of steps whose direction
        changed (the samples of the steps changed appended to ``touched``)."""
        changed = 0
        order = sorted(found)  # (a step is refitted at its own sample: the times stay)
        for i, k in enumerate(order):
            if len(dirs[k]) != 1 or FREE in dirs[k] or by_gap[k]:
                continue
            if not visit(k):
                continue
            S = [
                j
                for j in order[max(0, i - DIRECTION_NEIGHBOURS) : i + DIRECTION_NEIGHBOURS + 1]
                if abs(j - k) < L and not by_gap[j]
            ]
            picks, sizes = best_direction(*joint_system(S), S, k)
            if picks != dirs[k]:
                changed += 1
                dirs[k] = picks
            for j, size in zip(S, sizes, strict=True):
                if j == k or not settled(j, size):
                    replace((j,), j, size, set(dirs[j]))
                    touched.append(j)
        return changed

    if U is not None:
        # Greedy detection fits each step given those found before it; a step found early
        # takes a share of a weaker neighbour's (a step of f3 alone looks like one of P3
        # while the f4 step next to it is still in the innovations). So each step is
        # taken back in turn and put again where it fits best given all the others (its
        # time within TIME_WINDOW, its direction), and steps the others now leave above
        # the threshold are added, until nothing moves.
        # After the first pass only the steps within a signature of a change are visited.
        marks: list[int] | None = None

        def visit(k: int) -> bool:
            if marks is None:
                return True
            i = bisect.bisect_left(marks, k - L)
            return i < len(marks) and marks[i] < k + L

        for _ in range(REFINE_PASSES):
            moved = 0
            touched.clear()
            for k in sorted(found):
                if k not in found or by_gap[k]:
                    continue  # (the steady signatures do not hold next to a gap)
                if not visit(k):
                    continue
                lo, hi = max(1, k - TIME_WINDOW), min(N, k + TIME_WINDOW + 1)
                dk = restored([k], lo, hi)
                if len(dirs[k]) == 1:  # the best time and direction
                    i = int(np.argmax(statistic_of(dk, lo)))
                    nu, nd = size_at(lo + i, dk[:, i])
                else:  # the best time along its directions, less those that peak elsewhere
                    i = int(np.argmax(statistic_in(dk, lo, basis(k))))
                    nu = size_along(lo + i, dk[:, i], dirs[k])
                    if lo + i == k and settled(k, nu):
                        continue  # (its size would move by about a tenth of its sd)
                    nd = own_time(lo + i, dirs[k], dk, lo)
                    nu = size_along(lo + i, dk[:, i], nd)
                tau = lo + i
                if tau == k and nd == dirs[k] and settled(k, nu):
                    continue  # (its size would move by about a tenth of its sd)
                moved += tau != k or nd != dirs[k]
                replace((k,), tau, nu, nd)
                touched.extend((k, tau))
            moved += add_steps()
            found, dirs = _merge(found, dirs, MIN_SEPARATION)
            moved += choose_directions(visit)
            if not moved:
                break
            marks = sorted(touched)
    # a step found next to another, within the time window, is a second step only if the
    # pair beats one step at a free time by the threshold (greedy detection fixes the
    # first step's time at its maximum, and a second one then takes up the rest)
    # A test reads d and W on [a - TIME_WINDOW, b + TIME_WINDOW + L) and the two sizes;
    # one resolution changes them on [min(a, tau) - L, max(b, tau) + 2 L): the tests of
    # the pairs outside are kept from the round before.
    # Only the pairs whose reach meets the changed stretch are tested again, found by
    # bisection in the sorted step times (a record of 1e6 samples has thousands of steps).
    Single = tuple[float, int, tuple[np.ndarray, set[int]]]
    Test = tuple[Single | None, int, int]
    tested: dict[tuple[int, int], Test] = {}
    candidates: dict[tuple[int, int], Single] = {}  # below threshold
    ks = sorted(found)

    def pairs_near(lo_t: int, hi_t: int) -> range:
        """Indices i of the pairs (ks[i], ks[i + 1]) whose reach may meet [lo_t, hi_t)."""
        i0 = bisect.bisect_left(ks, lo_t - TIME_WINDOW - L) - 1
        i1 = bisect.bisect_right(ks, hi_t + TIME_WINDOW) + 1
        return range(max(0, i0), min(len(ks) - 1, i1))

    def retest(where: range, changed: tuple[int, int] | None, gone: set[int]) -> None:
        """Test the pairs ``where`` again unless their test is kept: its reach outside the
        changed stretch and neither step of the pair gone."""
        for i in where:
            a, b = ks[i], ks[i + 1]
            v = tested.get((a, b))
            if v is not None and changed is not None:
                outside = v[2] <= changed[0] or v[1] >= changed[1]
                if not outside or a in gone or b in gone:
                    v = None
            if v is None:
                reach = (max(0, a - TIME_WINDOW), min(N, b + TIME_WINDOW + L))
                v = tested[(a, b)] = (unresolved(a, b), *reach)
            if v[0] is not None and v[0][0] < threshold:
                candidates[(a, b)] = v[0]

    retest(range(len(ks) - 1), None, set())
    while candidates:  # the most ambiguous pair first (the earlier one on a tie)
        (a, b), (_, tau, (nu, tau_dirs)) = min(candidates.items(), key=lambda c: (c[1][0], c[0][0]))
        changed = (min(a, tau) - L, max(b, tau) + 2 * L)
        for i in pairs_near(*changed):
            candidates.pop((ks[i], ks[i + 1]), None)
        for k in (a, b):
            del ks[bisect.bisect_left(ks, k)]
        if tau not in found or tau in (a, b):
            bisect.insort(ks, tau)
        replace((a, b), tau, nu, tau_dirs)
        retest(pairs_near(*changed), changed, {a, b})

    # the posterior of each step's time: its statistic at the neighbouring samples, every
    # other step removed; for the steps whose window lies away from the ends and gaps,
    # all at once through R(m)
    ks = sorted(found)
    offsets = np.arange(-TIME_WINDOW, TIME_WINDOW + 1)
    bulk = np.array(
        [
            TIME_WINDOW < k < N - L - TIME_WINDOW
            and not special[k - TIME_WINDOW : k + TIME_WINDOW + 1].any()
            and gap_count[min(N, k + TIME_WINDOW + L)] == gap_count[k - TIME_WINDOW]
            for k in ks
        ],
        dtype=bool,
    )
    posterior: dict[int, np.ndarray] = {}
    if bulk.any():
        kb = np.asarray(ks)[bulk]
        sizes = np.stack([found[k] for k in kb])
        dk_all = np.swapaxes(d[:, kb[:, None] + offsets], 0, 1)  # (n, 4, window)
        dk_all += np.einsum("oij,nj->nio", R_win, sizes)
        groups: dict[frozenset[int], list[int]] = {}  # the steps per set of directions
        for i, k in enumerate(kb.tolist()):
            groups.setdefault(frozenset(dirs[k]), []).append(i)
        for ds, sel in groups.items():
            Bk = basis_of(set(ds))
            M = Cinv_full if Bk.shape[1] == N_F else projector(None, Bk)
            s_all = np.einsum("nio,ij,njo->no", dk_all[sel], M, dk_all[sel])
            posterior.update(zip(kb[sel].tolist(), s_all, strict=True))
    steps = []
    for k in ks:
        lo, hi = max(1, k - TIME_WINDOW), min(N, k + TIME_WINDOW + 1)
        Bk = basis(k)
        if k in posterior:
            s = posterior[k]
        else:
            dk = restored([k], lo, hi)
            s = free_statistic(dk, lo) if Bk.shape[1] == N_F else statistic_in(dk, lo, Bk)
        if by_gap[k]:  # the steady signatures do not hold there: the time as found
            s = np.where(np.arange(lo, hi) == k, 0.0, -np.inf)
        w = np.exp(0.5 * (s - s.max()))
        keep = w >= 1e-4 * w.sum()
        w = w[keep] / w[keep].sum()
        cov = cinv(k) if Bk.shape[1] == N_F else projector(k, Bk)
        steps.append(Step(k, np.asarray(found[k], float), cov, np.arange(lo, hi)[keep] - k, w, Bk))
    return steps


def detect_jumps(
    model: AugmentedModel,
    ss: SteadyState,
    whitened: np.ndarray,
    alpha: float,
    observed: np.ndarray | None = None,
) -> list[tuple[int, np.ndarray]]:
    """Generalised-likelihood-ratio detection of steps in the force components.

    The steps of :func:`detect_steps` without their uncertainty.

    Parameters
    ----------
    model, ss : AugmentedModel, SteadyState
        The filter whose innovations are given.
    whitened : numpy.ndarray, shape (5, N)
        The filter's whitened innovations (zero where a marker is missing).
    alpha : float
        Family-wise false-alarm probability over the record.
    observed : numpy.ndarray of bool, shape (5, N), optional
        Which marker samples were measured (all when omitted).

    Returns
    -------
    list of (int, numpy.ndarray)
        Sample index at which each step is complete and its size per component (N),
        in time order.
    """
    return [(s.sample, s.size) for s in detect_steps(model, ss, whitened, alpha, observed)]

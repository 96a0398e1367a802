"""Steps the detector did not take, and their share of the force bands.

The detector (:mod:`myochain.forces.steps`) takes a step where its statistic passes the
threshold and none elsewhere; the estimate and its band are then conditional on that set
of steps. Where the data leave a step likely without passing the threshold, the band
conditional on "no step" is too narrow there: a step of 3 N ten samples after the start of a record is
absorbed by the fitted start (the data of those samples barely tell a step from a start in
motion), and the estimate reads the later level from the first sample on, 2.9 N off with an
sd of 0.09 N.

For each sample ``k`` and step direction ``u`` the statistic of a step there, with the
detected steps taken out of the innovations, is ``g = (u' d_k)^2 / c`` with ``c = u' C(k)
u`` its information (:func:`~.steps.detect_steps`). Within the start's window the start is
fitted again with the step, as the estimate fits it (:func:`~.steps.start_offset`, on
:data:`START_WINDOW` signature lengths): a unit step moves it by ``z = -O_t^+ b_t(k)``,
with ``O_t`` the start's information and ``b_t(k) = sum_j G_{k+j}' S^-1 Gamma_j u`` its
overlap with the step's signature (``G`` the start's signature, its columns cut together
as the fit cuts them). The innovations then move by the start's whole signature ``G_e``
(each column cut on its own, :func:`start_signature`) times ``z``, so that ``c = u' C(k) u
+ 2 b_e' z + z' O_e z`` and the score ``u' d_k + z' d_0`` (``d_0`` the start's own score,
zero where its fit is exact). Checked against the exact likelihood with the start fitted
again: within 0.5-2 % (information) and 2-13 % (score) on records of a step 10 ms after
the start; a common cut of the start's columns had put the information at 1478 against 12.

With a normal prior ``N(0, tau^2)`` on the size, the Bayes factor of a step there is
``(1 + rho)^-1/2 exp(g rho / (2 (1 + rho)))``, ``rho = tau^2 c``, and the size's posterior
``N(nu rho / (1 + rho), 1 / (c + 1 / tau^2))``, ``nu = u' d_k / c``. The prior scale
``tau^2`` is the mean square of the detected steps' sizes per direction (the variance of
the forces when none was detected). The prior odds of a step at a sample and direction are
the detector's threshold ``T`` read as even odds: ``log odds = log(1 + tau^2 c_inf) / 2 - T
/ 2`` (``c_inf`` the information away from the ends), so that a step the detector just
takes is as likely as not. Candidates within :data:`~.steps.TIME_WINDOW` samples of each
other are alternatives (one step at most, as for the detector), their probabilities
``odds / (1 + sum of the odds)``.

Only candidates the data speak for are kept: odds of at least :data:`ODDS_KEPT` and a size
the data determine better than its prior (``rho >= 1``). A change of a size the markers
cannot resolve (a weakly observable force, the last samples of a record) is the random
walk's, whose intensity was fitted to them: counted here too it would be counted twice,
at the prior's scale. Near missing values
the statistic's information differs from the steady one; candidates whose signature meets
a missing marker are left out, and so is the start's window when a marker is missing in it.

A kept candidate adds ``p (m^2 + v) (M R)^2`` to the variance of ``M theta`` about the
reported estimate (the detected steps and those of the likely ones the joint estimator
takes, :func:`~.joint.joint_estimate`): ``p`` its probability, ``m`` and
``v`` the posterior mean and variance of its size and ``R`` the smoother's response to a
unit step there (the start fitted again within its window; within two signature lengths
of the record's end, the smoother's own response).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.fft

from ..estimation import SteadyState
from .augmented import AugmentedModel
from .steps import TIME_WINDOW, _correlate, _observed_information, signatures

__all__ = ["LIKELY", "ODDS_KEPT", "UntakenSteps", "start_signature", "untaken_steps"]

#: The start is fitted on this many step-signature lengths of the record at most (as
#: :meth:`~.joint._Problem.correct_start` reads it).
START_WINDOW = 3
#: Smallest posterior odds of a candidate step that enters the band.
ODDS_KEPT = 1e-3
#: Probability from which a group of alternatives is reported as a likely step
#: (:meth:`UntakenSteps.likely`). On 96 records of bursts, steps, ramps, oscillations and
#: unbalanced steps the largest group reached 0.19; a step 10 ms after the start of a
#: record, and a 0.5 N step the detector left out beside a 4 N one, reached 0.99 and 1.00.
LIKELY = 0.5


@dataclass(frozen=True)
class UntakenSteps:
    """Steps the detector did not take that the data leave possible.

    Attributes
    ----------
    sample : numpy.ndarray of int, shape (K,)
        First sample with the new value.
    direction : numpy.ndarray, shape (K, 4)
        The step's direction in the force components.
    index : numpy.ndarray of int, shape (K,)
        Its column in the directions given to :func:`untaken_steps`.
    probability : numpy.ndarray, shape (K,)
        Posterior probability of a step there (alternatives within
        :data:`~.steps.TIME_WINDOW` samples share one).
    size, size_var : numpy.ndarray, shape (K,)
        Posterior mean (N) and variance (N^2) of its size along ``direction``.
    passes : numpy.ndarray of bool, shape (K,)
        Whether its statistic passes the detector's threshold.
    start : numpy.ndarray, shape (K, n_states)
        Change of the fitted start per unit size (zero beyond the start's signature).
    """

    sample: np.ndarray
    direction: np.ndarray
    index: np.ndarray
    probability: np.ndarray
    size: np.ndarray
    size_var: np.ndarray
    passes: np.ndarray
    start: np.ndarray

    def __len__(self) -> int:
        return int(self.sample.size)

    def _groups(self) -> list[np.ndarray]:
        """Indices of each group of alternatives: candidates within
        :data:`~.steps.TIME_WINDOW` samples of the next, in time order."""
        if not len(self):
            return []
        order = np.argsort(self.sample, kind="stable")
        return np.split(order, np.flatnonzero(np.diff(self.sample[order]) > TIME_WINDOW) + 1)

    def likely(self) -> list[tuple[int, float]]:
        """The groups of alternatives (candidates within :data:`~.steps.TIME_WINDOW`
        samples of each other) whose probabilities sum to :data:`LIKELY` or more: the
        index of each group's most probable candidate and the group's probability, in
        time order."""
        out = []
        for g in self._groups():
            total = float(self.probability[g].sum())
            if total >= LIKELY:
                out.append((int(g[np.argmax(self.probability[g])]), total))
        return out

    def without_groups_of(self, samples: list[int]) -> UntakenSteps:
        """The candidates less the groups of alternatives (within
        :data:`~.steps.TIME_WINDOW` samples of each other) that hold any of ``samples``
        (steps since taken; the others keep their statistics)."""
        keep = np.ones(len(self), dtype=bool)
        for g in self._groups():
            if np.isin(self.sample[g], samples).any():
                keep[g] = False
        return UntakenSteps(
            **{f.name: getattr(self, f.name)[keep] for f in dataclasses.fields(self)}
        )

    @property
    def weight(self) -> np.ndarray:
        """``p (m^2 + v)``: each candidate's mean square size about no step (N^2)."""
        return self.probability * (self.size**2 + self.size_var)


def start_signature(model: AugmentedModel, ss: SteadyState, N: int) -> np.ndarray:
    """The innovations' signature of an offset of the whole state at the first sample.

    Parameters
    ----------
    model, ss : AugmentedModel, SteadyState
        The model and its steady filter.
    N : int
        Longest signature (samples).

    Returns
    -------
    numpy.ndarray, shape (L, 5, n_states)
        Each column cut where its own rest carries less than 1e-4 of its information
        (:func:`~.steps.signatures` with ``each``), zeros after.
    """
    return signatures(model, ss, N, np.eye(model.n_states), each=True)


def untaken_steps(
    model: AugmentedModel,
    ss: SteadyState,
    whitened: np.ndarray,
    threshold: float,
    directions: np.ndarray,
    scale2: float,
    observed: np.ndarray | None = None,
    detected: list[tuple[int, np.ndarray]] | None = None,
) -> UntakenSteps:
    """The candidate steps the data speak for, with the detected steps taken out.

    Parameters
    ----------
    model, ss : AugmentedModel, SteadyState
        The model and the steady filter the estimate is smoothed with.
    whitened : numpy.ndarray, shape (5, N)
        The filter's whitened innovations ``S^-1 e`` with the detected steps as inputs
        and the start fitted (zero where a marker is missing).
    threshold : float
        The detector's threshold on the statistic (:func:`~.steps.detection_threshold`).
    directions : numpy.ndarray, shape (4, H)
        The step directions in the components (:func:`~.steps.step_directions`).
    scale2 : float
        Prior variance ``tau^2`` of a step's size (N^2).
    observed : numpy.ndarray of bool, shape (5, N), optional
        Which marker samples were measured (all when None).
    detected : list of (int, numpy.ndarray), optional
        The detected steps' samples and directions (4, m) in the components. A candidate
        along one of a detected step's directions within :data:`~.steps.TIME_WINDOW`
        samples of it is that step at another time, which its time's posterior holds
        already, and is left out.

    Returns
    -------
    UntakenSteps
    """
    N = whitened.shape[1]
    D = np.asarray(directions, dtype=float)
    H = D.shape[1]
    n = model.n_states
    Gam = signatures(model, ss, N)
    L = Gam.shape[0]
    Si = np.linalg.inv(ss.S)
    GS = np.einsum("cd,jdk->jck", Si, Gam)
    Ccum, _, _, _, _, gap_t = _observed_information(Gam, GS, ss, observed, N)
    du = _correlate(whitened, Gam).T @ D  # (N, H)
    Cu = np.einsum("iu,ij,ju->u", D, Ccum[L], D)  # away from the ends
    window = min(N, START_WINDOW * L)
    G0 = start_signature(model, ss, window)
    K0 = G0.shape[0]
    tail = max(0, N - L + 1)  # from here the signatures are cut by the end of the record
    # Away from the start and the end a candidate's odds reach ODDS_KEPT only where
    # g rho / (1 + rho) >= T + 2 log(ODDS_KEPT) (the priors' terms cancel there): the
    # rest of the record is passed over without computing the others.
    rho_in = scale2 * Cu
    g_min = (threshold + 2 * np.log(ODDS_KEPT)) * (1 + rho_in) / rho_in
    rows = np.flatnonzero(np.any(du * du >= g_min * Cu, axis=1))
    rows = np.union1d(rows, np.r_[np.arange(1, window), np.arange(tail, N)])
    rows = rows[rows >= 1]  # a step at the first sample is the start
    c = np.broadcast_to(Cu, (rows.size, H)).copy()
    cut = rows >= tail
    c[cut] = np.einsum("iu,kij,ju->ku", D, Ccum[N - rows[cut]], D)
    # near a gap the information is not the steady one: the candidates whose signature
    # meets a missing marker are left out
    meets = np.zeros(N + 1)
    np.add.at(meets, np.maximum(gap_t - L + 1, 0), 1.0)
    np.add.at(meets, gap_t + 1, -1.0)
    ok = np.broadcast_to((np.cumsum(meets[:N]) == 0)[rows, None], (rows.size, H)).copy()
    # the start, fitted again with each candidate within its signature
    shift = np.zeros((0, n, H))
    if gap_t.size and gap_t[0] < window:
        ok[rows < window] = False
    else:
        # the estimate's own start fit: its signature's columns cut together, on the
        # same window (:func:`~.steps.start_offset`)
        Gt = signatures(model, ss, window, np.eye(n))
        Km = max(K0, Gt.shape[0])
        nfft = scipy.fft.next_fast_len(Km + L, real=True)
        FS = scipy.fft.rfft(GS @ D, nfft, axis=0)  # (f, p, H)

        def overlap(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """``O = sum_j G_j' S^-1 G_j`` and ``b_k = sum_j G_{k+j}' S^-1 Gamma_j`` (k <
            Km) of a start signature ``G``: the start's information and its overlap with
            a step's at ``k``, both cut by the end of the record (a correlation over the
            lags, by FFT)."""
            O = np.einsum("jci,cd,jdk->ik", G, Si, G)
            F0 = scipy.fft.rfft(G, nfft, axis=0)
            b = scipy.fft.irfft(np.einsum("fci,fcu->fiu", F0, FS.conj()), nfft, axis=0)
            return O, b[:Km]

        O_e, b_e = overlap(G0)  # the start's whole signature
        O_t, b_t = overlap(Gt)  # as the estimate's fit reads it
        # a unit step moves the estimate's start by -O_t^+ b_t, which changes the
        # innovations by G0 times that: the step's information and score with it
        shift = -np.einsum("ij,kju->kiu", np.linalg.pinv(O_t, hermitian=True), b_t)
        first = rows < Km
        bs, sh = b_e[rows[first]], shift[rows[first]]
        c[first] += 2 * np.einsum("kiu,kiu->ku", bs, sh) + np.einsum("kiu,ij,kju->ku", sh, O_e, sh)
        d0 = np.einsum("jci,cj->i", G0, whitened[:, :K0])  # the start's score
        du = du.copy()
        du[rows[first]] += np.einsum("kiu,i->ku", sh, d0)
    for k, B in detected or ():  # the detected steps at other times
        along = np.abs(D.T @ B).max(axis=1) > 1 - 1e-9  # unit columns
        near = np.abs(rows - k) <= TIME_WINDOW
        ok[np.ix_(near, along)] = False
    ok &= c > 1e-9 * Cu
    c = np.where(ok, c, 1.0)
    d = du[rows]
    g = d * d / c
    rho = scale2 * c
    ok &= rho >= 1.0
    log_odds = 0.5 * (np.log1p(scale2 * Cu) - threshold - np.log1p(rho) + g * rho / (1 + rho))
    odds = np.where(ok, np.exp(np.minimum(log_odds, 700.0)), 0.0)
    kept = odds >= ODDS_KEPT
    prob = np.zeros(odds.shape)
    hit = np.flatnonzero(kept.any(axis=1))
    if hit.size:  # alternatives: at most one step in a cluster of close candidates
        for grp in np.split(hit, np.flatnonzero(np.diff(rows[hit]) > TIME_WINDOW) + 1):
            prob[grp] = odds[grp] / (1.0 + odds[grp].sum())
    prob[~kept] = 0.0
    js, us = np.nonzero(prob)
    ks = rows[js]
    cs = c[js, us]
    start = np.zeros((ks.size, n))
    near = ks < shift.shape[0]
    start[near] = shift[ks[near], :, us[near]]
    return UntakenSteps(
        sample=ks.astype(np.intp),
        direction=D[:, us].T.copy(),
        index=us.astype(np.intp),
        probability=prob[js, us],
        size=d[js, us] / (cs + 1.0 / scale2),
        size_var=1.0 / (cs + 1.0 / scale2),
        passes=g[js, us] > threshold,
        start=start,
    )

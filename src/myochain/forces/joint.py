"""Joint input-state estimation: the muscle augmented with its nodal forces (the documentation's numerical notes, estimation from noisy markers).

The nodal forces ``f = T theta`` are states of the model of :mod:`.augmented`, with a prior
process per component and one intensity per component found by maximum likelihood;
the marker noise is white with one standard deviation, concentrated out of the
likelihood. What the estimator does, in order:

1. **Prior** (``prior="auto"``, default): a random walk (rough forces, steps) and an
   integrated random walk (smooth forces) are both fitted, and the one with the larger
   likelihood, penalised by the Bayesian information criterion (five parameters per
   step), is kept. The random walk is fitted first, with its rounds of steps (2.); the
   integrated random walk is fitted with those steps, and has rounds of its own only when
   it leads with them. A random walk given a smooth force reports bands far wider than
   its errors; an integrated random walk given steps, far narrower. Where the two come
   close (the weight ``exp(score - best score)``, normalised, of the other at least
   :data:`PRIOR_WEIGHT_CUTOFF`), both are finished and averaged with those weights, the
   bands including the spread between them: on records of force steps where the two
   tied, the integrated random walk's bands alone covered 62 % of the truth.
2. **Steps** (``jumps=True``): a random walk with one intensity must trade the noise of
   the flat parts against the lag at steps. Steps are detected by a generalised
   likelihood ratio (:mod:`myochain.forces.steps`), each along one element force or one
   part's balanced force (or several at once), and then enter the filter as known
   inputs; a round's penalised likelihood charges each step a parameter per direction
   and the log of the number of times and directions it was chosen among; the
   intensities are fitted again, and detection and fit are repeated until the detected
   times no longer change (at most four rounds): a step missed in the first round leaves
   the intensity high, which hides it.
3. **Start**: the whole initial state (markers' positions and velocities, forces) is
   corrected by generalised least squares on the innovations, a diffuse prior for all
   of it, at the intensities of each round before its detection, and again at the end.
   A prior mean of the positions from the first samples, held to the steady
   covariance, is off by their noise (a few newtons through a stiff tendon) with a
   covariance that does not say so; the intensities then grew to absorb it (figure C,
   P2: 68-102 N^2/s instead of 0.1-11, the likelihood 87-146 nats lower) and a start
   corrected only once found steps at the start that were not there.
4. **Smoother** of :mod:`myochain.estimation`: steady-state gains in O(N) on the block
   recursion, and the exact time-varying recursion only in short windows at gaps (a
   missing marker sample, NaN), so that records with gaps cost about what records
   without them cost.
5. **Bands**. The smoother's covariance is conditional on the steps as detected. The
   steps' sizes have the covariance of their joint least-squares fit at the final
   intensities (:func:`~myochain.forces.steps.size_covariance`: the detector's, at the
   larger intensities of the round before, made the bands 1.5-2 times wider than the
   errors on records of steps), which enters the force variance through the smoother's
   response to a size error (the augmented smoother of de Jong, 1991: exact given the
   times); the sizes are the detector's unless the final intensities reject them
   (they are then fitted again, on a filter run before the smoother's); each step's
   time has a posterior over the neighbouring samples
   (:class:`~myochain.forces.steps.Step`), which moves the mean and widens the
   band by the mixture over the candidate times; the start offset adds its covariance
   the same way. So the sd of every force is per sample: wide at the ends of the record,
   at steps and where the marker data are missing.

The detector reads the filter's whitened innovations (the missing rows count as zero)
with the signatures of the steady filter; inside the windows after a gap, where the
filter's gain still differs from the steady one, this is an approximation. So the
detector takes one step per gap, and the steps within 100 samples of a gap are refitted
on the exact filter, jointly; one whose exact statistic falls below the detection
threshold is the remainder of a mismatched signature and is dropped.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import scipy.linalg
import scipy.optimize
import scipy.stats

from .._validation import as_finite_array, check_choice, check_time_grid
from ..errors import IdentificationError, ParameterError, PrecisionError
from ..estimation import (
    LinearGaussianModel,
    Measurements,
    StateEstimate,
    SteadyState,
    kalman_filter,
    perturbation_response,
    smooth,
    steady_state,
)
from ..model import Muscle
from ..signals import NODAL_FORCES
from .augmented import (
    BASIS_NAMES,
    HOLDS,
    N_F,
    N_MUSCLE,
    PRIORS,
    AugmentedModel,
    Basis,
    augmented_model,
    basis_matrix,
)
from .observability import Observability, observability
from .steps import (
    GAP_MARGIN,
    STEP_DIRECTION_NAMES,
    STEP_DIRECTIONS,
    TIME_WINDOW,
    Step,
    _correlate,
    detect_jumps,
    detect_steps,
    detection_level,
    detection_threshold,
    signatures,
    size_covariance,
    start_offset,
    step_directions,
    step_kind,
)
from .untaken import START_WINDOW, UntakenSteps, start_signature, untaken_steps

__all__ = [
    "Basis",
    "BASIS_NAMES",
    "PRIORS",
    "PRIOR_CHOICES",
    "HOLD_MARGIN",
    "HOLD_GATE",
    "PRIOR_WEIGHT_CUTOFF",
    "basis_matrix",
    "AugmentedModel",
    "augmented_model",
    "JointEstimate",
    "JointOptions",
    "joint_estimate",
    "detect_jumps",
    "resmooth",
]

#: Smallest weight (:attr:`JointEstimate.prior_weights`) with which a prior that does not
#: lead is averaged with the leader: one left out shifts no mean by more than this share
#: of the two means' difference d, and leaves out at most this share of d^2 from the
#: variance (a few per cent of it for d of 5 sd).
PRIOR_WEIGHT_CUTOFF = 1e-3
#: Values of the ``prior`` option: the two priors, or ``"auto"`` (chosen by likelihood).
PRIOR_CHOICES = ("auto", *PRIORS)
#: Most rounds of step detection and refit.
MAX_ROUNDS = 4
#: Two rounds that find the same steps within this many samples have converged.
TIME_SLACK = 3
#: Starting intensities of the maximum-likelihood search, per prior.
_Q0 = {"random-walk": 1e2, "integrated-random-walk": 1e6}
#: Intensities below the starting value by this factor (log) count as zero.
_LOG_Q_RANGE = 25.0
#: Range of the common log-intensity shift searched before the simplex (below; above
#: is half of it).
_SHIFT_RANGE = 12.0
#: Likelihood evaluations of a warm-started simplex (a refit after new steps). A force
#: whose intensity the record does not support drifts towards the floor with gains of
#: about 0.01 nats per evaluation (1 nat over the last 100 of 200 measured): the budget
#: stops that crawl, not the fit.
_WARM_EVALUATIONS = 120
#: The simplex crawls towards the floor along one log-intensity when, over this many
#: iterations, that coordinate of its best point fell by at least :data:`_CRAWL_DROP`, every
#: other moved less than half as far and the likelihood rose by less than
#: :data:`_CRAWL_GAIN` nats: the floor itself is then tried (once per coordinate and fit).
_CRAWL_ITERATIONS = 8
#: ``hold="auto"`` takes ``P_ext`` as linear between samples when that gains more than this
#: many nats over holding it (both have the same parameters).
HOLD_MARGIN = 1.0
#: ... and its intensities are not fitted when, at the held fit's intensities, it is this
#: many nats less likely (a load that steps at the samples: 67-762 nats on test records).
HOLD_GATE = 20.0
_CRAWL_DROP = 1.0
_CRAWL_GAIN = 1.0
#: Fewest steps between distinct marker values that reveal a record's quantisation.
_MIN_LEVELS = 10
#: A nodal force is named by :meth:`JointEstimate.timing_warning` when its steps' time sd
#: reaches :data:`TIME_SD_LOOSE` samples and their timing alone leaves an RMS error of at
#: least this share of its range. Steps the markers show at once are timed to about a
#: sample (sd 0.8-1.4 samples on records of balanced force steps at 1 kHz with 0.02 mm
#: noise), which on a record of 500 samples still costs 4-5 % of a range one step spans;
#: f4's steps, next to the stiff origin tendon, are timed to 2.7-6.1 samples on records
#: of unbalanced element forces, 6-8 % of its range.
TIMING_SHARE = 0.05
#: Largest time sd (samples) of a force's steps below which they count as timed to a
#: sample (see :data:`TIMING_SHARE`).
TIME_SD_LOOSE = 2.0
#: Steps smaller than this share of a force's largest step are not counted as its steps
#: in :meth:`JointEstimate.step_timing` (a step along other forces moves it by rounding).
STEP_SHARE = 0.05
#: :meth:`JointEstimate.end_note` names the forces blind to a step in more than this
#: many samples at the record's end (f1-f3 are blind in the last 2-4 samples on records
#: of three muscles at 1 kHz with 0.02 mm noise, f4 in the last 12-27, for a step of the
#: record's size).
END_BLIND_SAMPLES = 5
#: Factor on the random walk's intensity for the first step detection.
_FIRST_QUIET = 0.1
#: Near steps within this span (samples) share one pass of the exact filter's response
#: in :func:`_refine_near_gaps` (one pass costs about a loop over its samples; a group
#: spans at most this, so that missing values all over a record keep its arrays short).
_RESPONSE_GROUP = 2048
#: Bytes the responses of :func:`_refine_near_gaps` may hold at once.
_RESPONSE_BYTES = 2 * 2**30


@dataclass
class JointEstimate:
    """Result of :func:`joint_estimate`.

    Attributes
    ----------
    forces : numpy.ndarray, shape (4, N)
        Smoothed nodal forces ``f1..f4`` in N (the mean over the step-time posteriors,
        and over the priors averaged: :attr:`prior_weights`).
    var : numpy.ndarray, shape (4, N)
        Their variances per sample (N^2), steps' sizes and times included (and the
        spread between the priors averaged).
    cov : numpy.ndarray, shape (4, 4)
        Steady-state smoothed covariance of the nodal forces (N^2), interior of the record
        away from steps.
    states : numpy.ndarray, shape (10, N)
        Smoothed ``x0..x4`` (m) and ``v0..v4`` (m/s).
    theta : numpy.ndarray, shape (4, N)
        Smoothed force components (names :data:`BASIS_NAMES`), N.
    basis : str
        The basis.
    prior : str
        The prior process used.
    intensity : numpy.ndarray, shape (4,)
        Its intensities per component (N^2/s for the random walk, N^2/s^3 for the
        integrated random walk).
    noise_sd : float
        Marker noise standard deviation in m.
    loglik : float
        Log-likelihood of the markers at the estimate.
    jumps : list of (float, numpy.ndarray)
        Detected steps: time (s) and size of each ``theta`` component (N).
    steps : list of Step
        The same steps with the covariance of their sizes and the posterior of their
        times.
    route : str
        ``"steady-state"`` (O(N)), or ``"steady-state, exact at gaps"`` when the record has
        missing markers (the time-varying recursion in windows around them).
    prior_scores : dict of str to float
        Penalised log-likelihood (BIC) of each prior fitted (``prior="auto"``).
    prior_weights : dict of str to float
        Weight of each prior fitted, ``exp(score - max score)`` normalised
        (``prior="auto"`` with fitted intensities; empty otherwise). Those of at least
        :data:`PRIOR_WEIGHT_CUTOFF` are averaged: :attr:`forces`, :attr:`theta`,
        :attr:`states` are their weighted means and :attr:`var` includes the spread
        between them; :attr:`prior`, its intensities, steps and innovations are the
        leading prior's.
    hold : {"zoh", "foh"}
        How ``P_ext`` was taken between samples: held, or linear.
    hold_loglik : dict of str to float
        Log-likelihood of each hold with the first prior's intensities fitted for it (at
        the held fit's intensities when linear was not fitted, or when the intensities
        are given), on the samples the intensities are fitted on (``hold="auto"`` and a
        load that is not constant; empty otherwise).
    innovations : numpy.ndarray, shape (5, N)
        Innovations of the filter (m; NaN where a marker is missing).
    innovation_cov : numpy.ndarray, shape (5, 5)
        Their steady-state covariance (m^2).
    observability : Observability or None
        Which forces the recording determines up to which frequency
        (:mod:`myochain.forces.observability`); its variance floors are included in
        :attr:`var` and :meth:`variance`.
    dt : float or None
        Sampling interval of the record (s).
    end_blind : numpy.ndarray, shape (4,)
        Per nodal force, the samples at the record's end in which a step as large as
        :attr:`end_step` would go undetected at least half the time (:meth:`end_reach`).
    end_step : numpy.ndarray, shape (4,)
        The step size those spans are for (N): the larger of the force's range and the
        largest detected step.
    """

    forces: np.ndarray
    var: np.ndarray
    cov: np.ndarray
    states: np.ndarray
    theta: np.ndarray
    basis: str
    prior: str
    intensity: np.ndarray
    noise_sd: float
    loglik: float
    jumps: list[tuple[float, np.ndarray]] = field(default_factory=list)
    steps: list[Step] = field(default_factory=list)
    route: str = "steady-state"
    prior_scores: dict[str, float] = field(default_factory=dict)
    prior_weights: dict[str, float] = field(default_factory=dict)
    hold: str = "zoh"
    hold_loglik: dict[str, float] = field(default_factory=dict)
    innovations: np.ndarray | None = None
    innovation_cov: np.ndarray | None = None
    observability: Observability | None = None
    dt: float | None = None
    t0: float = 0.0
    end_blind: np.ndarray = field(default_factory=lambda: np.zeros(N_F, dtype=np.intp))
    end_step: np.ndarray = field(default_factory=lambda: np.zeros(N_F))
    _bands: object = field(default=None, repr=False)
    _parameters: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)
    _mixture: tuple = field(default=(), repr=False)

    def add_parameter_uncertainty(self, jacobian: np.ndarray, cov: np.ndarray) -> None:
        """Include the uncertainty of the parameters in :attr:`var` and :meth:`variance`.

        Parameters
        ----------
        jacobian : numpy.ndarray, shape (n_par, 4, N)
            Sensitivities of the nodal forces to the parameters (N per parameter unit).
        cov : numpy.ndarray, shape (n_par, n_par)
            Covariance of the parameters.
        """
        self._parameters = (np.asarray(jacobian, dtype=float), np.asarray(cov, dtype=float))
        J = self._parameters[0]
        self.var = self.var + np.einsum("jin,jk,kin->in", J, self._parameters[1], J)

    def steps_frame(self) -> pd.DataFrame:
        """The detected steps, one row each.

        Returns
        -------
        pandas.DataFrame
            Columns ``time_s`` (the step's time, s), ``time_sd_samples`` (sd of its
            time, samples), ``stepped`` (what changed: ``"f4"``, ``"P3"``, ``"f1+P2"``,
            or ``"free"`` for all four nodal forces, :func:`~.steps.step_kind`), and per
            nodal force ``f1..f4`` its step (N) and ``sd_f1..sd_f4`` the step's sd (N),
            given the step's time.
        """
        T = basis_matrix(self.basis)
        rows = []
        for (time, _), s in zip(self.jumps, self.steps, strict=True):
            size = T @ s.size
            sd = np.sqrt(np.clip(np.diag(T @ s.cov @ T.T), 0.0, None))
            rows.append(
                {
                    "time_s": time,
                    "time_sd_samples": s.time_sd,
                    "stepped": step_kind(s, T),
                    **{n: float(v) for n, v in zip(NODAL_FORCES, size, strict=True)},
                    **{f"sd_{n}": float(v) for n, v in zip(NODAL_FORCES, sd, strict=True)},
                }
            )
        columns = ["time_s", "time_sd_samples", "stepped", *NODAL_FORCES]
        return pd.DataFrame(rows, columns=[*columns, *(f"sd_{n}" for n in NODAL_FORCES)])

    def untaken_frame(self) -> pd.DataFrame:
        """Steps the detector did not take that the data leave likely, one row each
        (:meth:`.untaken.UntakenSteps.likely`; the bands include them).

        Returns
        -------
        pandas.DataFrame
            Columns ``time_s`` (the most probable time, s), ``probability`` (of a step
            in its group of alternatives), ``stepped`` (its direction, as in
            :meth:`steps_frame`) and per nodal force ``f1..f4`` its posterior mean step (N).
        """
        u = getattr(self._bands, "untaken", None)
        columns = ["time_s", "probability", "stepped", *NODAL_FORCES]
        if u is None:
            return pd.DataFrame(columns=columns)
        T = basis_matrix(self.basis)
        rows = []
        for i, total in u.likely():
            size = T @ (u.size[i] * u.direction[i])
            rows.append(
                {
                    "time_s": self.t0 + float(u.sample[i]) * (self.dt or 0.0),
                    "probability": total,
                    "stepped": STEP_DIRECTION_NAMES[int(u.index[i])],
                    **{n: float(v) for n, v in zip(NODAL_FORCES, size, strict=True)},
                }
            )
        return pd.DataFrame(rows, columns=columns)

    def untaken_warning(self) -> str | None:
        """One plain line naming the likely steps the detector did not take
        (:meth:`untaken_frame`), or None.

        Returns
        -------
        str or None
        """
        frame = self.untaken_frame()
        if frame.empty:
            return None

        def one(r: pd.Series) -> str:
            big = max(NODAL_FORCES, key=lambda n: abs(r[n]))
            return f"{r.stepped} near {r.time_s:.4g} s ({big} {r[big]:+.2g} N, p = {r.probability:.2f})"

        rows = [r for _, r in frame.iterrows()]
        # the advice for the end of the record each named step lies nearer to
        middle = self.t0 + 0.5 * (self.forces.shape[1] - 1) * (self.dt or 0.0)
        hints = []
        if any(r.time_s <= middle for r in rows):
            hints.append(
                "near the start of a record a step is hard to tell from a start in motion: "
                "start the record earlier"
            )
        if any(r.time_s > middle for r in rows):
            hints.append(
                "near its end the markers have not yet shown a step in full: record longer "
                "past the last change"
            )
        return (
            f"likely steps the detector did not take: {'; '.join(map(one, rows))}; the bands "
            f"include them, the estimate keeps the detected steps only. {'; '.join(hints)}"
        )

    def step_timing(self) -> pd.DataFrame:
        """What the uncertainty of the steps' times costs each nodal force.

        A step timed to a few samples leaves its force uncertain by about its size over
        those samples; that spread is part of :attr:`var` (the mixture over each step's
        candidate times). Its mean square over the record, relative to the force's size,
        is the error the timing alone leaves: the expected NRMSE if everything else were
        known.

        Returns
        -------
        pandas.DataFrame
            One row per nodal force: ``steps`` (how many detected steps change it by more
            than :data:`STEP_SHARE` of its largest step), ``time_sd_samples`` (the largest
            time sd among them, samples), ``timing_rms`` (RMS over the record of the sd
            from the steps' times, N), ``range`` (range of the estimate, N) and
            ``timing_share`` (their ratio).
        """
        T = basis_matrix(self.basis)
        tv = self._bands.timing_variances(T) if self._bands is not None else None
        rows = []
        for i, n in enumerate(NODAL_FORCES):
            sizes = np.array([abs(float(T[i] @ s.size)) for s in self.steps])
            big = sizes >= STEP_SHARE * sizes.max() if sizes.size else sizes.astype(bool)
            sds = [s.time_sd for s, b in zip(self.steps, big, strict=True) if b]
            rms = float(np.sqrt(np.mean(tv[i]))) if tv is not None else 0.0
            span = float(np.ptp(self.forces[i]))
            rows.append(
                {
                    "force": n,
                    "steps": len(sds),
                    "time_sd_samples": max(sds, default=0.0),
                    "timing_rms": rms,
                    "range": span,
                    "timing_share": rms / span if span > 0 else 0.0,
                }
            )
        return pd.DataFrame(rows).set_index("force")

    def timing_warning(self) -> str | None:
        """One plain line naming the nodal forces whose steps are timed to
        :data:`TIME_SD_LOOSE` samples or worse (sd) and whose timing alone leaves an error of
        at least :data:`TIMING_SHARE` of their range (:meth:`step_timing`), or None.

        Returns
        -------
        str or None
        """
        frame = self.step_timing()
        loose = frame[
            (frame["timing_share"] >= TIMING_SHARE) & (frame["time_sd_samples"] >= TIME_SD_LOOSE)
        ]
        if loose.empty:
            return None
        dt = self.dt

        def timed(v: float) -> str:
            samples = f"{v:.2g} samples"
            return f"{1e3 * v * dt:.2g} ms ({samples})" if dt else samples

        what = "; ".join(
            f"{n}'s steps have a time sd of up to {timed(r.time_sd_samples)}, which alone "
            f"leaves {100 * r.timing_share:.0f} % of its range (RMS over the record)"
            for n, r in loose.iterrows()
        )
        return (
            f"step times not determined to a sample: {what}; the band includes this spread "
            "(given the steps as detected). Such a force moves the markers slowly after a "
            "step: lower marker noise or a higher sampling rate times its steps better"
        )

    def end_reach(self) -> pd.DataFrame:
        """What the end of the record cannot show: per nodal force, how long before the
        end a step goes undetected at least half the time.

        A step ``s`` along a force at ``d`` samples from the end is detected with its
        statistic ``s^2 c(d)`` (``c(d)`` the information of its signature, cut by the end)
        above the detector's threshold; half the time when the two are equal. A force
        next to a stiff tendon moves the markers slowly after a step, so its last
        milliseconds are blind to steps the rest of the record shows at once. The band
        there does not include such a step.

        Returns
        -------
        pandas.DataFrame
            One row per nodal force: ``blind_samples``, ``blind_s`` (s, when the sampling
            interval is known) and ``step`` (N, :attr:`end_step`).
        """
        dt = self.dt or float("nan")
        return pd.DataFrame(
            {
                "blind_samples": self.end_blind.astype(int),
                "blind_s": self.end_blind * dt,
                "step": self.end_step,
            },
            index=pd.Index(NODAL_FORCES, name="force"),
        )

    def end_note(self) -> str | None:
        """One plain line naming the forces whose blind span at the record's end
        (:meth:`end_reach`) exceeds :data:`END_BLIND_SAMPLES` samples, or None.

        Returns
        -------
        str or None
        """
        frame = self.end_reach()
        blind = frame[frame["blind_samples"] > END_BLIND_SAMPLES]
        if blind.empty:
            return None
        dt = self.dt

        def span(n: int) -> str:
            return f"{1e3 * n * dt:.3g} ms" if dt else f"{n} samples"

        what = "; ".join(
            f"one of {n} of {r.step:.2g} N in the last {span(int(r.blind_samples))}"
            for n, r in blind.iterrows()
        )
        longest = span(int(blind["blind_samples"].max()))
        return (
            f"the end of the record hides steps: {what} (undetected at least half the time; "
            f"the band there does not include one). Record at least {longest} past the last "
            "change"
        )

    @property
    def averaged(self) -> dict[str, float]:
        """The priors averaged with the leading one and their weights
        (:attr:`prior_weights`); empty when the leader is used alone."""
        return {e.prior: self.prior_weights[e.prior] for _, e in self._mixture[1:]}

    @property
    def sd(self) -> np.ndarray:
        """Standard deviations of ``f1..f4`` per sample, shape (4, N), N."""
        return np.sqrt(np.clip(self.var, 0.0, None))

    def variance(self, coefficients: object) -> np.ndarray:
        """Variances of linear combinations of the nodal forces at every sample.

        Parameters
        ----------
        coefficients : array_like, shape (m, 4) or (4,)
            Rows ``c`` of the combinations ``c @ f`` (e.g. ``[1, 1, 1, 1]``, the imbalance).

        Returns
        -------
        numpy.ndarray, shape (m, N)
            N^2 (steps' sizes and times included, as for :attr:`var`).
        """
        C = np.atleast_2d(np.asarray(coefficients, dtype=float))
        if C.ndim != 2 or C.shape[1] != N_F:
            raise ParameterError(f"coefficients must have shape (m, 4), got {C.shape}")
        if self._mixture:  # each prior's own variance, and the spread of their means
            var = sum(
                w * (e.variance(C) + (C @ (e.forces - self.forces)) ** 2) for w, e in self._mixture
            )
        else:
            var = self._bands.variances(C @ basis_matrix(self.basis))
            D = self._floor()
            if D is not None:
                var = var + np.einsum("ij,jk,ik->i", C, D, C)[:, None]
        if self._parameters is not None:  # sensitivities to the parameters, their covariance
            Jac, Cp = self._parameters
            CJ = np.einsum("mi,jin->jmn", C, Jac)
            var = var + np.einsum("jmn,jk,kmn->mn", CJ, Cp, CJ)
        return var

    def _floor(self) -> np.ndarray | None:
        """Diagonal covariance (N^2) of the variance floors of the undetermined forces."""
        if self.observability is None or not self.observability.floor_sd:
            return None
        fl = self.observability.floor_sd
        return np.diag([fl.get(n, 0.0) ** 2 for n in NODAL_FORCES])


@dataclass(frozen=True)
class JointOptions:
    """Options of the joint estimator (:func:`joint_estimate`) for :func:`~myochain.forces.invert`.

    Attributes
    ----------
    basis : {"element", "nodal"}
        Force components (see :mod:`myochain.forces.augmented`).
    prior : {"auto", "random-walk", "integrated-random-walk"}
        Their prior process; ``"auto"`` chooses by likelihood.
    intensity : array_like of 4, optional
        Intensities of the prior (N^2/s for the random walk, N^2/s^3 for the integrated
        random walk; ``"auto"`` then means the random walk); maximum likelihood when None.
    jumps : bool
        Detect steps and treat them as known inputs.
    ml_max_samples : int
        Leading samples on which the likelihood is maximised.
    hold : {"auto", "zoh", "foh"}
        ``P_ext`` between samples: held, linear, or the more likely of the two.
    """

    basis: Basis = "element"
    prior: str = "auto"
    intensity: tuple[float, ...] | None = None
    jumps: bool = True
    ml_max_samples: int = 5000
    hold: str = "auto"

    def __post_init__(self) -> None:
        check_choice(self.basis, "basis", tuple(BASIS_NAMES))
        check_choice(self.prior, "prior", PRIOR_CHOICES)
        check_choice(self.hold, "hold", ("auto", *HOLDS))
        if self.intensity is not None:
            q = np.asarray(self.intensity, dtype=float).reshape(-1)
            object.__setattr__(self, "intensity", tuple(float(v) for v in q))

    def keywords(self) -> dict:
        """The keyword arguments of :func:`joint_estimate`.

        Returns
        -------
        dict
        """
        return {
            "basis": self.basis,
            "prior": self.prior,
            "intensity": self.intensity,
            "jumps": self.jumps,
            "ml_max_samples": self.ml_max_samples,
            "hold": self.hold,
        }


def _noise_guess(Y: np.ndarray) -> float:
    """Robust marker-noise sd from second differences (MAD, first 2e5 samples), m."""
    d2 = np.diff(Y[:, :200_000], 2, axis=1)
    d2 = d2[np.isfinite(d2)]
    if d2.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def _noise_floor(Y: np.ndarray) -> float:
    """Smallest marker-noise variance a recording admits (m^2): its rounding.

    A recorded marker is a true position rounded to the recording's resolution ``delta``;
    that rounding is an error uniform over one ``delta``, of variance ``delta^2 / 12``,
    which no recording is free of. Per marker (first 2e5 samples), ``delta`` is the
    smallest step between two distinct values when every step between distinct values
    is a whole multiple of it (a quantised record: a file written to a fixed number of
    decimals, an encoder's count); otherwise the values are as fine as float64 allows,
    and ``delta`` is their spacing ``eps * max|x|``. The floor is the mean of the five
    rounding variances, as ``r`` is the mean variance of the five markers.
    """
    eps = np.finfo(float).eps
    var = []
    for row in Y[:, :200_000]:
        x = np.unique(row[np.isfinite(row)])
        delta = eps * float(np.max(np.abs(x))) if x.size else 0.0
        steps = np.diff(x)
        if steps.size >= _MIN_LEVELS:
            ratio = steps / steps.min()
            if np.all(np.abs(ratio - np.rint(ratio)) <= 1e-3):
                delta = max(delta, float(steps.min()))
        var.append(delta**2 / 12.0)
    return max(float(np.mean(var)), np.finfo(float).tiny)


def _initial_state(muscle: Muscle, model: AugmentedModel, Y: np.ndarray) -> np.ndarray:
    """Prior mean: static equilibrium fitted to the first markers."""
    first = Y[:, : min(5, Y.shape[1])]
    xbar = np.array([np.nanmean(r) if np.isfinite(r).any() else 0.0 for r in first])
    f0 = (muscle.stiffness_matrix @ xbar)[1:]
    z0 = np.zeros(model.n_states)
    z0[:5] = xbar
    z0[N_MUSCLE : N_MUSCLE + N_F] = np.linalg.solve(model.T, f0)
    return z0


def _resolves_noise(ss: SteadyState, r: float) -> bool:
    """Whether a steady filter computed with noise variance ``r`` is valid in float64.

    Its innovation covariance is ``S = H P H' + r I``, so no eigenvalue of ``S`` lies
    below ``r``. When the intensities exceed ``r`` by some 1e13 or more (noise-free
    markers drive the likelihood there), ``r`` is below the rounding of ``H P H'``; the
    Riccati solution then loses it, ``S`` comes out with eigenvalues below ``r`` or
    negative, and the likelihood of such a filter is meaningless (a negative quadratic
    form gives an unbounded one). The test admits a relative error of 1 %.
    """
    S = np.asarray(ss.S)
    return bool(np.all(np.isfinite(S)) and np.linalg.eigvalsh(S)[0] >= 0.99 * r)


def _stable(out: StateEstimate) -> bool:
    """Whether the steady filter of a run is stable, ``|eig F (I - K H)| < 1``.

    The steady filter of a detectable model always is; one that is not had its Riccati
    solution lost to rounding (noise-free markers drive the intensities some 1e29 above
    the noise), and its likelihood means nothing even when it comes out finite: its
    powers overflow on longer records.
    """
    b = out._context["model"]
    return _closed_loop_stable(b.F, out._steady_b.K, b.H)


def _closed_loop_stable(F: np.ndarray, K: np.ndarray, H: np.ndarray) -> bool:
    """``|eig F (I - K H)| < 1``: the steady filter with gain ``K`` is stable."""
    Phi = F - (F @ K) @ H
    return bool(np.max(np.abs(np.linalg.eigvals(Phi))) < 1.0)


class _Problem:
    """One record and one prior: model, data and the likelihood of the intensities."""

    def __init__(
        self,
        muscle: Muscle,
        model: AugmentedModel,
        Y: np.ndarray,
        P_ext: np.ndarray,
        noise: tuple[float, float] | None = None,
    ) -> None:
        self.model = model
        self.Y = Y
        self.P_ext = P_ext
        self.gaps = bool(np.isnan(Y).any())
        self.z0 = _initial_state(muscle, model, Y)
        # the markers' noise guess and rounding floor (given: the same record, another prior)
        sigma, self.r_floor = noise if noise is not None else (_noise_guess(Y), _noise_floor(Y))
        self.r_guess = max(sigma, 1e-9) ** 2
        self._data: dict[int, Measurements] = {}  # prepared once per length filtered

    def measurements(self, N: int) -> Measurements:
        """The first ``N`` samples, prepared for repeated filter runs."""
        if N not in self._data:
            self._data[N] = Measurements(self.Y[:, :N])
        return self._data[N]

    def run(
        self,
        q: np.ndarray,
        r: float,
        jumps: list[tuple[int, np.ndarray]],
        *,
        mode: str,
        n: int | None = None,
        covariances: bool = False,
    ) -> tuple[StateEstimate, SteadyState]:
        """Filter the first ``n`` samples: ``mode`` "likelihood", "detect" (whitened
        innovations; with ``covariances``, also the covariances of the windows at gaps,
        for :func:`~myochain.estimation.perturbation_response`), "smooth" (smoothed states
        and covariances) or "mean" (smoothed states). The prior covariance is the steady
        one."""
        m = self.model
        N = self.Y.shape[1] if n is None else n
        U = m.inputs(self.P_ext[:N], [j for j in jumps if j[0] < N])
        ssm = m.state_space(q, r)
        ss = steady_state(ssm, smoother=mode == "smooth")
        Y = self.measurements(N)
        if mode in ("smooth", "mean"):
            cov = mode == "smooth"
            out = smooth(ssm, Y, U, x0=self.z0, steady=ss, covariances=cov, filtered=False)
            return out, ss
        out = kalman_filter(
            ssm,
            Y,
            U,
            x0=self.z0,
            steady=ss,
            keep=(),
            whiten=mode == "detect",
            likelihood_only=mode == "likelihood",
            covariances=covariances,
        )
        return out, ss

    def fit(
        self,
        q0: np.ndarray,
        jumps: list[tuple[int, np.ndarray]],
        r_fixed: float | None,
        n: int,
        step: float = 2.0,
    ) -> tuple[np.ndarray, float, float]:
        """Maximum-likelihood intensities (and noise variance unless fixed): ``(q, r,
        log-likelihood)``.

        With the noise free, ``Q = r Q~`` and ``R = r I``; the likelihood is profiled over
        ``r`` and maximised over ``log q~``: first over a common shift of all
        log-intensities (a bounded scalar search), then by Nelder-Mead from a simplex of
        ``step`` in each log-intensity (smaller when warm-started), to 0.3 in each
        log-intensity and 0.3 in the log-likelihood. A direction the record does not
        determine (a force whose intensity may fall to the floor) is flat, and a tighter
        ``x`` tolerance only makes the simplex crawl along it: when it crawls down one
        log-intensity (:data:`_CRAWL_ITERATIONS`) the floor is tried and the fit ends
        there if it is at least as likely; a warm-started simplex stops after
        :data:`_WARM_EVALUATIONS` evaluations.
        """
        # Runs use R = scale I, Q = scale q~; with the noise free, the likelihood is
        # profiled over a common factor of both, so the fitted r is scale * rho_hat.
        scale = self.r_guess if r_fixed is None else r_fixed

        x0 = np.log(np.asarray(q0, dtype=float) / scale)
        floor = np.log(_Q0[self.model.prior] / scale) - _LOG_Q_RANGE

        # the noise variance stays above the markers' rounding (:func:`_noise_floor`)
        rho_min = self.r_floor / scale

        def objective(th: np.ndarray) -> float:
            qt = np.exp(np.clip(th, floor, 80.0))
            try:
                # the simplex may try intensities whose filter overflows (noise-free
                # markers): such a point is infeasible, not an error
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                    out, ss = self.run(qt * scale, scale, jumps, mode="likelihood", n=n)
                    ll = out.loglik if r_fixed is not None else out.profile_loglik(rho_min)[0]
            except (IdentificationError, np.linalg.LinAlgError, ValueError):
                return 1e300
            if not _resolves_noise(ss, scale) or not _stable(out):
                return 1e300
            return -ll if np.isfinite(ll) else 1e300

        best: list[tuple[float, np.ndarray]] = []  # the best point of each iteration
        tried: set[int] = set()
        at_floor: list[tuple[float, np.ndarray]] = []

        def crawl(intermediate_result: scipy.optimize.OptimizeResult) -> None:
            """End the simplex at the floor of a log-intensity it is crawling down
            towards (a likelihood that keeps rising as an intensity falls is highest at
            the floor), when the floor is at least as likely as the simplex's best point."""
            best.append((float(intermediate_result.fun), np.array(intermediate_result.x)))
            if len(best) <= _CRAWL_ITERATIONS:
                return
            (f_old, x_old), (f_new, x_new) = best[-1 - _CRAWL_ITERATIONS], best[-1]
            drop = x_old - x_new
            i = int(np.argmax(drop))
            others = np.abs(np.delete(drop, i))
            if (
                i in tried
                or drop[i] < _CRAWL_DROP
                or others.max(initial=0.0) >= 0.5 * drop[i]
                or f_old - f_new >= _CRAWL_GAIN
            ):
                return
            tried.add(i)
            probe = x_new.copy()
            probe[i] = floor
            f_probe = objective(probe)
            if f_probe <= f_new:
                at_floor.append((f_probe, probe))
                raise StopIteration

        x0 = np.maximum(x0, floor)
        # first a common shift of all log-intensities (one bounded scalar search): new
        # steps lower every intensity by about the same factor (e^6 when the first steps
        # are found), which the simplex, sized for the corrections between components,
        # would otherwise crawl across
        line = scipy.optimize.minimize_scalar(
            lambda c: objective(x0 + c),
            bounds=(-_SHIFT_RANGE, 0.5 * _SHIFT_RANGE),
            method="bounded",
            options={"xatol": 0.05},
        )
        if line.fun < objective(x0):  # never a worse start than the given one
            x0 = x0 + line.x
        simplex = np.vstack([x0, x0 + step * np.eye(x0.size)])
        opt = scipy.optimize.minimize(
            objective,
            x0,
            method="Nelder-Mead",
            options={
                "xatol": 0.3,
                "fatol": 0.3,
                "maxfev": 1000 if step >= 2.0 else _WARM_EVALUATIONS,
                "initial_simplex": simplex,
            },
            callback=crawl,
        )
        if at_floor:  # the crawl ended at the floor (see crawl)
            opt.fun, opt.x = at_floor[0]
        qt = np.exp(np.clip(opt.x, floor, 80.0))
        if r_fixed is not None:
            return qt * r_fixed, r_fixed, -float(opt.fun)
        out, _ = self.run(qt * scale, scale, jumps, mode="likelihood", n=n)
        ll, rho = out.profile_loglik(rho_min)
        # The profiled factor changes the absolute scale of Q and R, not their ratio, yet
        # where the intensities dwarf the noise (noise-free markers) the Riccati solution
        # at the new scale can lose in float64 what it kept at the scale the search
        # checked (a closed loop of spectral radius 1.14 measured): then the checked
        # scale is kept, with its likelihood.
        if rho != 1.0 and not self.valid_filter(qt * scale * rho, scale * rho):
            ll, rho = out.loglik_at_scale(1.0), 1.0
        return qt * scale * rho, scale * rho, float(ll)

    def valid_filter(self, q: np.ndarray, r: float) -> bool:
        """Whether the steady filter at intensities ``q`` and noise ``r`` keeps the noise
        (:func:`_resolves_noise`) and is stable."""
        ssm = self.model.state_space(q, r)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            try:
                ss = steady_state(ssm, smoother=False)
            except (IdentificationError, np.linalg.LinAlgError, ValueError):
                return False
            return _resolves_noise(ss, r) and _closed_loop_stable(ssm.F, ss.K, ssm.H)

    def correct_start(
        self, q: np.ndarray, r: float, jumps: list[tuple[int, np.ndarray]]
    ) -> np.ndarray:
        """Correct the prior mean of the whole state at the first sample by least squares
        (:func:`start_offset`, a diffuse prior); returns the covariance of the correction.

        With values missing in the window read, the gains there are not the steady
        filter's and the steady signatures of :func:`start_offset` do not hold: the
        offset's signature is then the exact filter's response to it
        (:func:`~myochain.estimation.perturbation_response`). A marker missing at the
        start otherwise left a force wrong by a few newtons there, with a narrow band.
        """
        n = min(self.Y.shape[1], START_WINDOW * signatures_length(self, q, r))
        gaps = bool(np.isnan(self.Y[:, :n]).any())
        out, ss = self.run(q, r, jumps, mode="detect", n=n, covariances=gaps)
        E = np.eye(self.model.n_states)
        if gaps:
            X, W = perturbation_response(out, 0, E, stop=n)  # (states, p, n)
            Xf = X.reshape(E.shape[1], -1)
            cov = np.linalg.pinv(Xf @ W.reshape(E.shape[1], -1).T, hermitian=True)
            delta = -cov @ (Xf @ out.whitened[:, : X.shape[2]].reshape(-1))
        else:
            delta, cov = start_offset(self.model, ss, out.whitened, None, E)  # none missing
        self.z0 = self.z0 + delta
        return cov


def signatures_length(prob: _Problem, q: np.ndarray, r: float) -> int:
    """Length of the step signatures of a problem's steady filter (samples)."""
    ssm = prob.model.state_space(q, r)
    ss = steady_state(ssm, smoother=False)
    return int(signatures(prob.model, ss, prob.Y.shape[1]).shape[0])


def _near_gaps(Y: np.ndarray, found: list[Step]) -> list[int]:
    """Indices of the steps within twice the detector's :data:`~.steps.GAP_MARGIN` of a
    sample with a missing marker (the rest of a mismatched signature peaks just outside
    that margin)."""
    gap_t = np.flatnonzero(np.isnan(Y).any(axis=0))
    return [i for i, s in enumerate(found) if np.any(np.abs(gap_t - s.sample) <= 2 * GAP_MARGIN)]


def _refine_near_gaps(
    prob: _Problem,
    q: np.ndarray,
    r: float,
    found: list[Step],
    alpha: float,
    n: int | None = None,
    test: bool = False,
) -> list[Step]:
    """Step sizes near gaps by exact least squares on the time-varying filter, and only
    the steps that this exact fit keeps significant.

    The detector's sizes use the steady filter's signatures, which differ inside the
    windows around a gap (the detector takes one step per gap for that reason: the rest
    of a mismatched signature is not a new step). For the steps within twice the
    detector's :data:`~.steps.GAP_MARGIN` of a gap (the rest of a mismatched signature
    peaks just outside that margin), the innovations of the exact filter are linear in
    their sizes: the signature of each size is the innovation response of the exact
    filter (its gains at the gaps) to a unit step, until it has decayed, from one run's
    covariances for all of them (:func:`~myochain.estimation.perturbation_response`; a
    record whose responses would hold more than :data:`_RESPONSE_BYTES` at once raises
    :class:`~myochain.errors.PrecisionError`), and the correction is the
    weighted least-squares fit of those signatures to the innovations left with the
    detected sizes (its inverse information replaces the steady covariance of the sizes).
    A step whose exact statistic ``size' cov^-1 size`` is less significant than the
    detector's level at ``alpha`` (:func:`~.steps.detection_level`, its tail probability
    with a degree of freedom per direction) is the remainder of a mismatched signature:
    the least significant is dropped (its size set to zero) and the others fitted again,
    until all pass. With ``test``, the steps are returned as given unless the exact fit
    rejects their sizes: the statistic ``b' A^+ b`` of the correction (chi^2 with a degree
    of freedom per direction) beyond the level ``alpha`` (see
    :func:`_refit_rejected_sizes`).
    """
    m = prob.model
    N = prob.Y.shape[1] if n is None else n
    Y = prob.Y[:, :N]
    found = [s for s in found if s.sample < N]
    near = _near_gaps(Y, found)
    if not near:
        return found
    jumps = [(s.sample, s.size) for s in found]
    out, _ = prob.run(q, r, jumps, mode="detect", n=N, covariances=True)
    dX = m.Ej  # a unit step of each force at k
    # the responses (innovations -X, whitened -S^-1 X) of a unit step of each force at
    # each near step, in one pass per group of near steps (those within _RESPONSE_GROUP
    # of its first), each (steps x forces, p, samples) on one time axis from its start;
    # the normal equations are sums over the samples where two responses overlap. The
    # groups are formed in time order and a group's responses are dropped once the next
    # group starts after their end (they overlap no later one). Each response runs until
    # it has decayed: cut short (at the detector's signature length, say), the sizes of a
    # force the markers barely show (f4, its intensity at the floor) go wrong by its
    # range, while their covariance stays small. With values missing all over a long
    # record every step is near a gap, and those responses may not decay before its end:
    # past _RESPONSE_BYTES the refit stops with a PrecisionError.
    ks = [found[i].sample for i in near]
    bounds, first = [], 0
    for j in range(1, len(ks) + 1):
        if j == len(ks) or ks[j] - ks[first] > _RESPONSE_GROUP:
            bounds.append((first, j))
            first = j
    offs = np.cumsum([0] + [N_F * (j - i) for i, j in bounds])
    A = np.zeros((offs[-1], offs[-1]))
    b = np.zeros(offs[-1])
    live: list[tuple[int, int, np.ndarray, np.ndarray]] = []  # (group, start, X, W)

    def overlap(k1: int, X1: np.ndarray, k2: int, W2: np.ndarray) -> np.ndarray:
        lo, hi = max(k1, k2), min(k1 + X1.shape[2], k2 + W2.shape[2])
        x1 = X1[:, :, lo - k1 : hi - k1].reshape(X1.shape[0], -1)
        return x1 @ W2[:, :, lo - k2 : hi - k2].reshape(W2.shape[0], -1).T

    for g, (i, j) in enumerate(bounds):
        sig, wsig = perturbation_response(out, ks[i:j], dX)
        shape = (-1, *sig.shape[2:])
        kg, Xg, Wg = ks[i], sig.reshape(shape), wsig.reshape(shape)
        live = [v for v in live if v[1] + v[2].shape[2] > kg]
        live.append((g, kg, Xg, Wg))
        held = sum(v[2].nbytes + v[3].nbytes for v in live)
        if held > _RESPONSE_BYTES:
            # responses lasting to the end of the record hold about c (2 k N - k^2) bytes
            # at sample k, and a record of M samples at most c M^2: so M = sqrt(2 k N -
            # k^2) would hold as much, and half of it a quarter
            part = 0.5 * np.sqrt(max(2.0 * kg * N - kg**2, 1.0)) * m.dt
            raise PrecisionError(
                f"the {len(near)} steps next to missing values cannot be refitted exactly: "
                f"their filter responses last long (a force the markers barely show hardly "
                f"changes between steps), and holding them passed the limit of "
                f"{_RESPONSE_BYTES / 2**20:.0f} MiB at sample {kg} of {N}; estimate the "
                f"record in parts of at most {part:.0f} s"
            )
        rows = slice(offs[g], offs[g + 1])
        for h, kh, Xh, Wh in live:
            cols = slice(offs[h], offs[h + 1])
            A[rows, cols] = overlap(kg, Xg, kh, Wh)
            if h != g:
                A[cols, rows] = overlap(kh, Xh, kg, Wg)
        w = out.whitened[:, kg : kg + Xg.shape[2]]
        b[rows] = Xg.reshape(Xg.shape[0], -1) @ w.reshape(-1)
    # each size along its step's directions: size_j = B_j c_j
    Bs = [found[i].directions for i in near]
    Bn = scipy.linalg.block_diag(*Bs)
    A, b = Bn.T @ A @ Bn, Bn.T @ b
    edges = np.cumsum([0] + [B.shape[1] for B in Bs])
    # the detector's tail probability: alpha over the samples and the directions
    p_threshold = detection_level(alpha, N, STEP_DIRECTIONS.shape[1])
    s0 = np.linalg.lstsq(Bn, np.concatenate([found[i].size for i in near]), rcond=None)[0]
    if test:
        chi = float(b @ np.linalg.lstsq(A, b, rcond=None)[0])
        if scipy.stats.chi2.sf(chi, s0.size) >= alpha:
            return found
    keep = list(range(len(near)))
    while True:
        # coefficients c of the kept steps (the dropped ones at zero): A (c - s0) = -b
        rows = np.concatenate([np.arange(edges[j], edges[j + 1]) for j in keep])
        drop = np.setdiff1d(np.arange(s0.size), rows)
        rhs = -b[rows] + A[np.ix_(rows, drop)] @ s0[drop]
        coef = s0[rows] + np.linalg.lstsq(A[np.ix_(rows, rows)], rhs, rcond=None)[0]
        cov = np.linalg.pinv(A[np.ix_(rows, rows)], hermitian=True)
        local = np.cumsum([0] + [Bs[j].shape[1] for j in keep])
        blocks = [slice(local[a], local[a + 1]) for a in range(len(keep))]
        # each step's statistic given the others, as a tail probability (its degrees of
        # freedom: the directions it lies along)
        stat = [
            scipy.stats.chi2.sf(
                coef[blk] @ np.linalg.pinv(cov[blk, blk], hermitian=True) @ coef[blk],
                df=blk.stop - blk.start,
            )
            for blk in blocks
        ]
        worst = int(np.argmax(stat))
        if stat[worst] <= p_threshold:
            break
        keep.pop(worst)
        if not keep:
            break
    refined = {
        near[jj]: dataclasses.replace(
            found[near[jj]],
            size=Bs[jj] @ coef[blocks[j]],
            cov=Bs[jj] @ cov[blocks[j], blocks[j]] @ Bs[jj].T,
        )
        for j, jj in enumerate(keep)
    }
    return [refined.get(i, s) for i, s in enumerate(found) if i in refined or i not in near]


#: Candidate times either side of a step next to a gap tried first (:func:`_gap_step_times`):
#: the posteriors measured there have an sd of about one sample.
_GAP_TIME_FIRST = 4


def _gap_step_times(prob: _Problem, q: np.ndarray, r: float, found: list[Step]) -> list[Step]:
    """The time posterior of the steps near gaps, from the exact filter.

    The detector takes a step within :data:`~.steps.GAP_MARGIN` of a gap at the time it
    found (its steady signatures do not hold there), so its estimate jumps there with no
    spread and no band for the time. Here, for each step within twice that margin, with
    every other step at its size, the exact statistic ``b' A^-1 b`` of one step at each
    candidate time within :data:`~.steps.TIME_WINDOW` (``A``, ``b``: the information
    and the score of its size from the exact filter's responses to a unit step there,
    :func:`~myochain.estimation.perturbation_response`, over the detector's signature
    length) gives the posterior of its time, as the detector's statistic does away from
    gaps: first over :data:`_GAP_TIME_FIRST` samples either side, over the whole window
    when the posterior reaches the first one's ends. The size and its covariance are those
    of :func:`_refine_near_gaps`.
    """
    m = prob.model
    N = prob.Y.shape[1]
    near = _near_gaps(prob.Y, found)
    if not near:
        return found
    jumps = [(s.sample, s.size) for s in found]
    out, _ = prob.run(q, r, jumps, mode="detect", covariances=True)
    dX = m.Ej
    L = signatures_length(prob, q, r)
    steps = list(found)
    for i in near:
        s = found[i]
        k = s.sample
        for half in (_GAP_TIME_FIRST, TIME_WINDOW):  # the full window if the first is short
            taus = np.arange(max(1, k - half), min(N, k + half + 1))
            t0, stop = int(taus[0]), min(N, int(taus[-1]) + L)
            sig, wsig = perturbation_response(out, taus, dX, stop=stop)  # (times, 4, p, T)
            T = sig.shape[3]
            own = int(np.flatnonzero(taus == k)[0])
            # the whitened innovations with this step removed, every other one kept
            w_res = out.whitened[:, t0 : t0 + T] - np.einsum("cpt,c->pt", wsig[own], s.size)
            B = s.directions  # the step along its directions
            A = B.T @ np.einsum("jcpt,jdpt->jcd", sig, wsig) @ B
            b = np.einsum("jcpt,pt->jc", sig, w_res) @ B
            stat = np.einsum("jc,jcd,jd->j", b, np.linalg.pinv(A, hermitian=True), b)
            w = np.exp(0.5 * (stat - stat.max()))
            keep = w >= 1e-4 * w.sum()
            if not (keep[0] and taus[0] > 1) and not (keep[-1] and taus[-1] < N - 1):
                break
        steps[i] = dataclasses.replace(s, offsets=taus[keep] - k, weights=w[keep] / w[keep].sum())
    return steps


def _same_times(a: list[Step], b: list[Step]) -> bool:
    """Whether two sets of steps have the same times (within :data:`TIME_SLACK` samples)."""
    if len(a) != len(b):
        return False
    return all(abs(x.sample - y.sample) <= TIME_SLACK for x, y in zip(a, b, strict=True))


def _check_record(
    t: object, markers: object, P_ext: object
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    t, dt = check_time_grid(t, "t", min_samples=10)
    N = t.size
    Y = as_finite_array(markers, "markers", allow_nan=True)
    if Y.shape != (5, N):
        raise ParameterError(
            f"markers must have shape (5, {N}) (x0..x4 by the {N} samples of t), got {Y.shape}"
        )
    for i, row in enumerate(Y):
        if not np.isfinite(row).any():
            raise ParameterError(f"markers row x{i} has no finite sample")
    P = as_finite_array(P_ext, "P_ext")
    if P.shape != (N,):
        raise ParameterError(f"P_ext must have shape ({N},) to match t, got {P.shape}")
    return t, dt, Y, P


def _refit_rejected_sizes(
    ss: SteadyState,
    whitened: np.ndarray,
    found: list[Step],
    groups: list[tuple[list[int], np.ndarray]],
    alpha: float,
    model: AugmentedModel,
) -> list[Step] | None:
    """The least-squares sizes at the final intensities of the groups of steps whose
    detected sizes those intensities reject; None if no group's are.

    The detector fits each size at the intensities it ran with (those of the round
    before, or the whole record's detection) and greedily, one step after another; the
    estimate is smoothed at the final intensities. There the generalised least-squares
    correction of a group's sizes is ``delta = Cov g``, with ``g = d(k)`` the correlation
    of the steps' signatures with ``whitened`` (5, N), the whitened innovations of a
    filter run with the detected sizes, and ``Cov`` the group's size covariance
    (:func:`_final_sizes`); ``g' Cov g`` is chi^2 with as many degrees of freedom as the
    group has directions when the detected sizes are right. A group whose statistic
    exceeds the level ``alpha`` (Bonferroni over the groups: the detector's false-alarm
    probability) is refitted. On a record of
    activation steps at 1 kHz the detector had put f4 steps of -0.15 and -0.11 N beside
    P1 and P3 steps (statistic 151 on 8 degrees of freedom): the refit sizes are 0.02 and
    -0.05 +- 0.02 N, the likelihood 80 nats higher, f4's band covers 100 % of the samples
    instead of 24 %. On a record with missing values the steps next to a gap are fitted
    on the exact filter at the final intensities (:func:`_refine_near_gaps`) and form no
    group; the others are tested here (the missing rows count as zero, as for the
    detector). Returns all the steps, the refitted ones with their new sizes.
    """
    if not groups:
        return None
    # d(k) = sum_j Gamma_j' w[k + j], the detector's correlation
    d = _correlate(whitened, signatures(model, ss, whitened.shape[1]))
    g = [np.concatenate([d[:, found[i].sample] for i in members]) for members, _ in groups]
    delta = [cov @ gi for (_, cov), gi in zip(groups, g, strict=True)]
    chi = np.array([float(gi @ di) for gi, di in zip(g, delta, strict=True)])
    dof = [sum(found[i].directions.shape[1] for i in members) for members, _ in groups]
    rejected = np.flatnonzero(scipy.stats.chi2.sf(chi, dof) < alpha / len(groups))
    if not rejected.size:
        return None
    steps = list(found)
    for j in rejected.tolist():
        for a, i in enumerate(groups[j][0]):
            change = delta[j][N_F * a : N_F * (a + 1)]
            steps[i] = dataclasses.replace(found[i], size=found[i].size + change)
    return steps


def _final_sizes(
    prob: _Problem, ss: SteadyState, found: list[Step]
) -> tuple[list[Step], list[tuple[list[int], np.ndarray]]]:
    """The steps' size covariances at the filter the estimate is smoothed with.

    The detector gives each size's covariance at the intensities it ran with, those of the
    round before, which are larger: the steps were not yet taken out of them. At the final
    intensities the sizes are fitted jointly (:func:`~.steps.size_covariance`); each step
    gets its block of that covariance, and the groups carry the blocks between steps. The
    steps next to a gap keep the covariance of their exact fit (:func:`_refine_near_gaps`)
    and form no group.
    """
    if not found:
        return found, []
    near = set(_near_gaps(prob.Y, found)) if prob.gaps else set()
    free = [i for i in range(len(found)) if i not in near]
    observed = ~np.isnan(prob.Y)
    parts = size_covariance(
        prob.model,
        ss,
        [found[i].sample for i in free],
        observed,
        prob.Y.shape[1],
        [found[i].directions for i in free],
    )
    steps = list(found)
    groups = []
    for members, cov in parts:
        idx = [free[j] for j in members]
        for a, i in enumerate(idx):  # (one step alone keeps the array: steps share it)
            block = cov if len(idx) == 1 else cov[N_F * a : N_F * (a + 1), N_F * a : N_F * (a + 1)]
            steps[i] = dataclasses.replace(steps[i], cov=block)
        groups.append((idx, cov))
    return steps, groups


class _Bands:
    """The variance of any linear combination of the force components, per sample.

    The smoother's (conditional on the steps) plus, for each step, its size covariance
    through the smoother's response to a size error (and, for two steps in one of
    ``groups``, the covariance of their sizes through both responses) and the spread of
    the mixture over its candidate times, and the start offset's covariance through the
    smoother's response to an offset of the prior mean (see the module notes).
    """

    def __init__(
        self,
        model: AugmentedModel,
        ssm: LinearGaussianModel,
        est: StateEstimate,
        steps: list[Step],
        start_cov: np.ndarray,
        groups: list[tuple[list[int], np.ndarray]] | None = None,
        untaken: UntakenSteps | None = None,
    ) -> None:
        self.model = model
        self.groups = [g for g in groups or [] if len(g[0]) > 1]
        N = est.n_samples
        self.N = N
        ss = est.steady
        # the steady filter's step signatures (the end's blind spans and the start's
        # joint fit read them too)
        self.signatures = signatures(model, ss, N)
        L = min(int(self.signatures.shape[0]), N)
        self.L = L
        lev = slice(N_MUSCLE, N_MUSCLE + N_F)
        # response of the smoothed components to a unit size error of a step at sample L
        # (zero data, the step as known input): A[j] for the offsets j - L
        n = 2 * L + 1
        m0 = model.n_states
        AX = np.empty((n, m0, N_F))  # of every state (the mean's update, :func:`_take_likely`)
        zeros = np.zeros((5, n))
        for c in range(N_F):
            U = model.inputs(np.zeros(n), [(L, np.eye(N_F)[c])])
            s = smooth(ssm, zeros, U, x0=np.zeros(m0), steady=ss)
            AX[:, :, c] = s.smoothed.T
        self.AX, self.A = AX, AX[:, lev]
        self.ssm = ssm
        # response to a unit offset of the prior mean of each state at sample 0
        # (over the start's window: a force whose intensity is at its floor keeps an
        # offset of its start long after its steps' signatures have ended)
        n0 = min(N, START_WINDOW * L)
        A0X = np.empty((n0, m0, m0))
        for c in range(m0):
            x0 = np.zeros(m0)
            x0[c] = 1.0
            U0 = model.inputs(np.zeros(n0), [])
            s = smooth(ssm, np.zeros((5, n0)), U0, x0=x0, steady=ss)
            A0X[:, :, c] = s.smoothed.T
        self.A0X, self.A0 = A0X, A0X[:, lev]
        self.start_cov = start_cov
        self.untaken = untaken
        self.steps = steps
        self.est = est
        self.Tz = np.zeros((N_F, model.n_states))
        self.Tz[:, lev] = np.eye(N_F)
        self._moments: tuple[np.ndarray, np.ndarray] | None = None
        self._positions: tuple[np.ndarray, np.ndarray] = (np.zeros(0, np.intp), np.zeros(0, bool))
        self._end_responses: dict[int, tuple[int, np.ndarray]] = {}
        self._joint: tuple | None = None

    def time_shift(self) -> np.ndarray:
        """Mean of the components over the step-time posteriors minus the smoother's (4, N)."""
        sizes, s1 = self._time_moments()
        return self._per_sample(sizes, s1)

    def _time_moments(self) -> tuple[np.ndarray, np.ndarray]:
        """The steps' sizes (n_steps, 4) and ``E[delta_j]`` around every step
        (n_steps, n_offsets), ``delta_j = 1{j >= tau} - 1{j >= k}`` for the step's time
        ``tau`` (``E[delta_j^2] = |E[delta_j]|``: all candidate times give ``delta_j`` one
        sign).

        With ``F`` the posterior's distribution function of the offset ``o = tau - k``,
        ``E[delta_{k+x}] = F(x)`` before the step (x < 0) and ``F(x) - 1`` from it on."""
        if self._moments is None:
            n = len(self.steps)
            lo = min((int(s.offsets.min()) for s in self.steps), default=0)
            hi = max((int(s.offsets.max()) for s in self.steps), default=0)
            offs = np.arange(lo, hi + 1)
            w = np.zeros((n, offs.size))
            for i, s in enumerate(self.steps):
                np.add.at(w[i], s.offsets - lo, s.weights)
            F = np.cumsum(w, axis=1)
            pos = np.array([s.sample for s in self.steps], dtype=np.intp).reshape(-1, 1) + offs
            kept = ((pos >= 0) & (pos < self.N)).ravel()  # the samples inside the record
            self._positions = pos.ravel()[kept], kept
            sizes = np.array([s.size for s in self.steps]).reshape(-1, N_F)
            self._moments = sizes, np.where(offs < 0, F, F - 1.0)
        return self._moments

    def _per_sample(self, coef: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``sum over steps of coef[step, i] values[step, offset]`` at each sample
        (columns ``i`` of ``coef``, shape (m, N)): a term per step and offset around it."""
        pos, kept = self._positions
        return np.stack(
            [
                np.bincount(pos, (coef[:, i, None] * values).ravel()[kept], self.N)
                for i in range(coef.shape[1])
            ]
        ).reshape(coef.shape[1], self.N)

    def timing_variances(self, M: np.ndarray) -> np.ndarray:
        """The share of :meth:`variances` from the steps' times (the spread of the mixture
        over each step's candidate times), shape (m, N)."""
        sizes, s1 = self._time_moments()
        return self._per_sample((sizes @ M.T) ** 2, np.abs(s1) - s1 * s1)

    def response(self, k: int, e: np.ndarray, dz: np.ndarray) -> tuple[int, np.ndarray]:
        """The smoothed states' response to a unit step along ``e`` at sample ``k`` with
        the start moved by ``dz`` (zero data, the step as known input): ``(lo, X)``, ``X``
        of shape (samples from ``lo``, n_states). Within a signature of the record's end
        it is the smoother's own (the two-sided :attr:`AX` would credit the step with data
        after the end), and within two of them too: a force whose intensity is near its
        floor responds beyond one."""
        L, N = self.L, self.N
        lo = max(0, k - L)
        if k + 2 * L < N:  # (a slow force's response outlasts one signature length)
            X = self.AX[lo - k + L : 2 * L + 1] @ e
        else:
            n = N - lo
            U = self.model.inputs(np.zeros(n), [(k - lo, e)])
            x0 = np.zeros(self.model.n_states)
            X = smooth(self.ssm, np.zeros((5, n)), U, x0=x0, steady=self.est.steady).smoothed.T
        if dz.any():  # the start moves with a step within its signature
            n0 = self.A0X.shape[0]
            full = np.zeros((max(lo + X.shape[0], n0), X.shape[1]))
            full[lo : lo + X.shape[0]] = X
            full[:n0] += self.A0X[:n0] @ dz
            lo, X = 0, full
        return lo, X

    def untaken_variances(self, M: np.ndarray) -> np.ndarray:
        """The share of :meth:`variances` from the steps the detector did not take
        (:mod:`.untaken`): each candidate's mean square size about no step through the
        smoother's response to it (:meth:`response`), shape (m, N)."""
        var = np.zeros((M.shape[0], self.N))
        u = self.untaken
        if u is None or not len(u):
            return var
        L, N = self.L, self.N
        lev = slice(N_MUSCLE, N_MUSCLE + N_F)
        kernels: dict[int, np.ndarray] = {}  # (M A e)^2 per direction, away from the ends
        for k, e, i, w, dz in zip(u.sample, u.direction, u.index, u.weight, u.start, strict=True):
            if k + 2 * L < N and not dz.any():
                if i not in kernels:
                    kernels[i] = ((self.A @ e) @ M.T).T ** 2
                lo = max(0, k - L)
                var[:, lo : k + L + 1] += w * kernels[i][:, lo - k + L :]
                continue
            lo, X = self.response(int(k), e, dz)
            R = X[:, lev] @ M.T
            var[:, lo : lo + R.shape[0]] += w * (R * R).T
        return var

    def step_response(self, k: int, B: np.ndarray) -> tuple[int, np.ndarray]:
        """The smoothed components' response to a size error of a step at sample ``k``
        within two signatures of the record's end, along its directions ``B`` (4, m):
        ``(lo, X)``, ``X`` of shape (samples from ``lo``, 4, 4) (component, size's
        component), exact for size errors in the span of ``B`` (the sizes' covariances
        lie in it). Away from the end the response is the two-sided :attr:`A`.

        From the step on it is the smoother's own (:meth:`response`): with
        no data after the end a size error stays in the estimate to the last sample, and
        :attr:`A` credits the step with data that are not there (on records of 0.5 s at
        1 kHz, f4 kept 0.8-1.1 of a unit error of its step at the end, against 0.7-0.77
        from :attr:`A`; 0.4 of an error in P3, against 0.07). Before the step it stays
        :attr:`A`: the smoother's own response there, run from a fixed start, leaves out
        the start's refit with the sizes, and with it the bands of f4 on records of
        unbalanced steps covered 84-87 % of the samples, against 93-98 % with :attr:`A`.
        """
        L = self.L
        lo = max(0, k - L)
        if k not in self._end_responses:  # one smoother run per direction
            lev = slice(N_MUSCLE, N_MUSCLE + N_F)
            dz = np.zeros(self.model.n_states)
            XB = np.stack([self.response(k, u, dz)[1][:, lev] for u in B.T], axis=2)
            X = XB @ np.linalg.pinv(B)
            X[: k - lo] = self.A[lo - k + L : L]
            self._end_responses[k] = lo, X
        return self._end_responses[k]

    def joint_start(self) -> tuple[np.ndarray, list[int], np.ndarray] | None:
        """The covariance of the start offset and of the sizes of the steps within the
        start's window, fitted jointly: ``(Sigma, early, edges)``, the steps ``early`` (their
        indices) and the columns of each in ``Sigma`` (the start's first, then
        ``edges[i]:edges[i + 1]`` along the directions of ``early[i]``); None without such
        steps, or with a marker missing there (the steady signatures do not hold).

        The start's covariance alone is the one given the sizes, and each size's the one
        given the start. Within the start's window the two are correlated: the level
        before a step is determined by the samples before it, not by the level after it
        less the size (on records of unbalanced steps 80-110 ms after their start, f1 and
        f2 were 0.06-0.11 N off there with an sd of 0.014-0.017 N)."""
        if self._joint is not None:
            return self._joint[0]
        n0 = self.A0.shape[0]
        early = [i for i, st in enumerate(self.steps) if st.sample < n0]
        out = None
        ss = self.est.steady
        if early and ss is not None:
            L, N = self.L, self.N
            top = min(N, max(n0, max(self.steps[i].sample for i in early) + L))
            inn = self.est.innovations
            if inn is None or not np.isnan(inn[:, :top]).any():
                nz = self.model.n_states
                G0 = signatures(self.model, ss, n0, np.eye(nz))[:n0]
                Gam = self.signatures[:L]
                blocks = [self.steps[i].directions for i in early]
                edges = np.cumsum([nz] + [B.shape[1] for B in blocks])
                Phi = np.zeros((top, Gam.shape[1], int(edges[-1])))
                Phi[: G0.shape[0], :, :nz] = G0
                for j, (i, B) in enumerate(zip(early, blocks, strict=True)):
                    k = self.steps[i].sample
                    n = min(Gam.shape[0], top - k)
                    Phi[k : k + n, :, edges[j] : edges[j + 1]] = Gam[:n] @ B
                SPhi = np.einsum("cd,tdj->tcj", np.linalg.inv(ss.S), Phi)
                info = np.tensordot(Phi, SPhi, axes=([0, 1], [0, 1]))
                out = np.linalg.pinv(info, hermitian=True), early, edges
        self._joint = (out,)
        return out

    def variances(self, M: np.ndarray) -> np.ndarray:
        """Variances of ``M theta`` (M: m x 4 on the components), shape (m, N)."""
        var = self.est.variances("smoothed", M @ self.Tz)
        L, N = self.L, self.N
        MA = M @ self.A  # (2 L + 1, m, 4): the response of M theta, for every step
        flat = MA.reshape(-1, MA.shape[2])
        ones = np.ones(MA.shape[2])
        kernels: dict[int, np.ndarray] = {}  # per size covariance (steps may share one)
        ends: dict[int, tuple[int, np.ndarray]] = {}

        def of(s: Step) -> tuple[int, np.ndarray]:
            """The response of ``M theta`` to the size of step ``s``: from its first
            sample, (samples, m, 4)."""
            k = s.sample
            if k + 2 * L < N:
                lo = max(0, k - L)
                return lo, MA[lo - k + L : min(N, k + L + 1) - k + L]
            if k not in ends:
                lo, X = self.step_response(k, s.directions)
                ends[k] = lo, M @ X
            return ends[k]

        joint = self.joint_start()
        early: dict[int, np.ndarray] = {}  # step index -> its directions' columns in Sigma
        if joint is not None:
            Sigma, idx, edges = joint
            early = {i: np.arange(edges[j], edges[j + 1]) for j, i in enumerate(idx)}
        for n, s in enumerate(self.steps):
            k = s.sample
            cov_s = s.cov
            if n in early:  # its size's covariance with the start free
                B, c = s.directions, early[n]
                cov_s = B @ Sigma[np.ix_(c, c)] @ B.T
            if k + 2 * L >= N or n in early:  # (one covariance of its own)
                lo, MX = of(s)
                var[:, lo : lo + MX.shape[0]] += np.sum((MX @ cov_s) * MX, axis=2).T
                continue
            lo, hi = max(0, k - L), min(N, k + L + 1)
            key = id(s.cov)
            if key not in kernels:  # the size's covariance over the whole response
                kernels[key] = (((flat @ s.cov) * flat) @ ones).reshape(2 * L + 1, -1).T
            var[:, lo:hi] += kernels[key][:, lo - k + L : hi - k + L]
        var += self.timing_variances(M)
        var += self.untaken_variances(M)

        def cross(i: int, j: int, cij: np.ndarray) -> None:
            """Twice the covariance term of the sizes of steps i and j (cij, 4 x 4)."""
            lo_i, si = of(self.steps[i])
            lo_j, sj = of(self.steps[j])
            lo, hi = max(lo_i, lo_j), min(lo_i + si.shape[0], lo_j + sj.shape[0])
            if lo < hi:  # (one product, then the sum over the components)
                a, b = si[lo - lo_i : hi - lo_i], sj[lo - lo_j : hi - lo_j]
                var[:, lo:hi] += 2.0 * np.sum((a @ cij) * b, axis=2).T

        for members, cov in self.groups:  # the covariances between the sizes of two steps
            for a, i in enumerate(members):
                lo_i, si = of(self.steps[i])
                for b in range(a + 1, len(members)):
                    j = members[b]
                    if i in early and j in early:  # (from the joint fit with the start)
                        continue
                    lo_j, sj = of(self.steps[j])
                    if lo_j >= lo_i + si.shape[0]:  # (in time order: the later ones further)
                        break
                    cross(i, j, cov[N_F * a : N_F * (a + 1), N_F * b : N_F * (b + 1)])
        n0 = self.A0.shape[0]
        MA0 = M @ self.A0[:n0]
        start_cov = self.start_cov if joint is None else Sigma[: MA0.shape[2], : MA0.shape[2]]
        var[:, :n0] += np.sum((MA0 @ start_cov) * MA0, axis=2).T
        if joint is not None:  # the early steps with each other and with the start
            order = sorted(early)
            for a, i in enumerate(order):
                Bi, ci = self.steps[i].directions, early[i]
                for j in order[a + 1 :]:
                    Bj, cj = self.steps[j].directions, early[j]
                    cross(i, j, Bi @ Sigma[np.ix_(ci, cj)] @ Bj.T)
                lo_i, si = of(self.steps[i])
                hi = min(n0, lo_i + si.shape[0])
                if lo_i < hi:
                    C = Sigma[: MA0.shape[2], ci] @ Bi.T  # start (states) x size (4)
                    var[:, lo_i:hi] += 2.0 * np.sum((MA0[lo_i:hi] @ C) * si[: hi - lo_i], axis=2).T
        return var


def _take_likely(
    prob: _Problem, out: StateEstimate, bands: _Bands, found: list[Step], untaken: UntakenSteps
) -> list[Step] | None:
    """Add the likely steps the detector left out to the estimate; the steps with them, or
    None if there are none.

    A group of alternatives whose probability reaches :data:`~.untaken.LIKELY` and whose
    most probable candidate's statistic passes the detector's threshold is taken: at that
    sample and direction, its size the posterior mean given the other steps, its time's
    posterior the group's probabilities of that direction (at the sample of a detected
    step it joins that step as one more direction). On a 20 s protocol of activation
    steps the detector had left out P1 from six steps of all three parts at once (its
    statistic at the intensities of its last round under the threshold, at the final ones
    far above); taken (and the intensities fitted again, a step having been in their
    samples), f1's NRMSE went from 2.1 to 1.2 %.

    The smoother is linear in the known inputs and the start, so the smoothed states move
    by each step's size times its response (:meth:`_Bands.response`, the start fitted
    again) and the innovations by its signature, exactly and without another run; the
    covariances do not depend on the inputs. The log-likelihood follows the innovations.
    """
    likely = [i for i, _ in untaken.likely() if untaken.passes[i]]
    if not likely:
        return None
    model, ss = prob.model, out.steady
    N = out.n_samples
    Gam = signatures(model, ss, N)
    G0 = start_signature(model, ss, min(N, START_WINDOW * Gam.shape[0]))
    # the samples whose innovations move: each step's signature, the start's if it moves
    touched = np.zeros(N, dtype=bool)
    for i in likely:
        k = int(untaken.sample[i])
        touched[k : k + Gam.shape[0]] = True
        if untaken.start[i].any():
            touched[: G0.shape[0]] = True
    Si = np.linalg.inv(ss.S)

    def quadratic() -> float:
        e = np.nan_to_num(out.innovations[:, touched])
        return float(np.einsum("ik,ij,jk->", e, Si, e))

    before = quadratic()
    steps = {s.sample: s for s in found}
    for i in likely:
        k, e, m = int(untaken.sample[i]), untaken.direction[i], float(untaken.size[i])
        dz = untaken.start[i]
        lo, X = bands.response(k, e, dz)
        out.smoothed[:, lo : lo + X.shape[0]] += m * X.T
        n = min(Gam.shape[0], N - k)
        out.innovations[:, k : k + n] -= m * (Gam[:n] @ e).T
        if dz.any():
            n0 = min(G0.shape[0], N)
            out.innovations[:, :n0] -= m * (G0[:n0] @ dz).T
        if k in steps:
            s = steps[k]
            steps[k] = dataclasses.replace(
                s, size=s.size + m * e, directions=np.column_stack([s.directions, e])
            )
            continue
        same = (untaken.index == untaken.index[i]) & (np.abs(untaken.sample - k) <= TIME_WINDOW)
        w = untaken.probability[same]
        cov = untaken.size_var[i] * np.outer(e, e)
        steps[k] = Step(k, m * e, cov, untaken.sample[same] - k, w / w.sum(), e[:, None].copy())
    out.loglik = float(out.loglik - 0.5 * (quadratic() - before))
    return [steps[k] for k in sorted(steps)]


def _end_blind(bands: _Bands, alpha: float, step: np.ndarray) -> np.ndarray:
    """Per nodal force, the samples at the record's end in which a step of ``step`` (N,
    per force) along that force alone goes undetected at least half the time: where
    ``step^2 c(d) < threshold``, ``c(d)`` the information of its signature cut ``d``
    samples after the step (:meth:`JointEstimate.end_reach`), from the bands' steady
    filter and signatures."""
    model, N, Gam = bands.model, bands.N, bands.signatures
    Si = np.linalg.inv(bands.est.steady.S)
    U = np.linalg.inv(model.T)  # f_i alone, in the components
    g = np.einsum("im,jci,cd,jdk,km->jm", U, Gam, Si, Gam, U)  # (lags, forces)
    c = np.cumsum(g, axis=0)
    threshold = detection_threshold(alpha, N, STEP_DIRECTIONS.shape[1])
    seen = c * np.asarray(step, dtype=float) ** 2 >= threshold
    # a step with d lags inside the record is seen from the first d where it is (the
    # steps in the samples before that one are not); the whole signature if never
    blind = np.where(seen.any(axis=0), np.argmax(seen, axis=0), min(N, c.shape[0]))
    return blind.astype(np.intp)


def _untaken(prob: _Problem, out: StateEstimate, found: list[Step], alpha: float) -> UntakenSteps:
    """The steps the detector did not take that the smoothed record leaves possible
    (:func:`~.untaken.untaken_steps`), their prior scale the mean square of the detected
    steps' sizes per direction (the variance of the smoothed components without steps)."""
    model, ss = prob.model, out.steady
    directions = step_directions(model)
    N = out.n_samples
    if found:
        scale2 = float(np.mean([s.size @ s.size / s.directions.shape[1] for s in found]))
    else:
        lev = slice(N_MUSCLE, N_MUSCLE + N_F)
        scale2 = float(np.mean(np.var(out.smoothed[lev], axis=1)))
    innovations = np.nan_to_num(out.innovations) if prob.gaps else out.innovations
    whitened = np.linalg.inv(ss.S) @ innovations
    observed = ~np.isnan(prob.Y) if prob.gaps else None
    threshold = detection_threshold(alpha, N, directions.shape[1])
    detected = [(s.sample, s.directions / np.linalg.norm(s.directions, axis=0)) for s in found]
    return untaken_steps(
        model, ss, whitened, threshold, directions, max(scale2, 1e-12), observed, detected
    )


def joint_estimate(
    muscle: Muscle,
    t: np.ndarray,
    markers: np.ndarray,
    P_ext: np.ndarray,
    *,
    basis: Basis = "element",
    prior: str = "auto",
    intensity: object = None,
    noise_sd: float | None = None,
    jumps: bool = True,
    alpha: float = 0.01,
    ml_max_samples: int = 5000,
    hold: str = "auto",
) -> JointEstimate:
    """Estimate the nodal forces and the state from markers by Kalman filter and smoother.

    Parameters
    ----------
    muscle : Muscle
        The model (eq. 6).
    t : numpy.ndarray, shape (N,)
        Uniform sample times in s.
    markers : numpy.ndarray, shape (5, N)
        Marker displacements ``x0..x4`` in m; NaN marks a missing sample.
    P_ext : numpy.ndarray, shape (N,)
        External force in N (no NaN), held over each interval.
    basis : {"element", "nodal"}
        Force components (see :mod:`myochain.forces.augmented`).
    prior : {"auto", "random-walk", "integrated-random-walk"}
        Their prior process; ``"auto"`` fits both and keeps the one with the larger
        penalised likelihood (see the module notes).
    intensity : array_like of 4, optional
        Intensities of the prior per component (N^2/s for the random walk, N^2/s^3 for
        the integrated random walk; with ``prior="auto"`` the random walk); maximum
        likelihood when omitted.
    noise_sd : float, optional
        Marker noise sd in m; maximum likelihood when omitted.
    jumps : bool
        Detect steps (generalised likelihood ratio) and treat them as known inputs.
    alpha : float
        False-alarm probability of the step detector over the whole record.
    ml_max_samples : int
        The likelihood is maximised on at most this many leading samples (the smoother
        then runs on all of them), which keeps long records O(N).
    hold : {"auto", "zoh", "foh"}
        ``P_ext`` between samples: held (a staircase), linear, or ``"auto"``, the more
        likely of the two with the first prior's intensities fitted for each (linear
        only when it gains more than :data:`HOLD_MARGIN` nats: a constant ``P_ext``
        stays held).

    Returns
    -------
    JointEstimate

    Raises
    ------
    ParameterError
        If an array has the wrong shape (``markers`` (5, N), ``P_ext`` (N,)), ``P_ext``
        is not finite, or an option is out of range.
    TimeGridError
        If ``t`` is not uniform and increasing.
    """
    check_choice(basis, "basis", tuple(BASIS_NAMES))
    check_choice(prior, "prior", PRIOR_CHOICES)
    check_choice(hold, "hold", ("auto", *HOLDS))
    if not (0 < alpha < 1):
        raise ParameterError(f"alpha must lie in (0, 1), got {alpha!r}")
    if int(ml_max_samples) < 50:
        raise ParameterError(f"ml_max_samples must be at least 50, got {ml_max_samples!r}")
    t, dt, Y, P = _check_record(t, markers, P_ext)
    N = t.size
    n_ml = min(N, int(ml_max_samples))
    r_fixed = None
    if noise_sd is not None:
        if not (np.isfinite(noise_sd) and noise_sd > 0):
            raise ParameterError(f"noise_sd must be finite and positive (m), got {noise_sd!r}")
        r_fixed = float(noise_sd) ** 2
    q_given = None
    if intensity is not None:
        q_given = np.asarray(intensity, dtype=float)
        if q_given.shape != (N_F,) or not np.all(np.isfinite(q_given)) or np.any(q_given <= 0):
            raise ParameterError(f"intensity must be 4 finite positive values, got {intensity!r}")
    if prior == "auto":
        priors = ("random-walk",) if q_given is not None else tuple(PRIORS)
    else:
        priors = (prior,)

    def detect(prob: _Problem, q: np.ndarray, r: float, n: int | None = None) -> list[Step]:
        out, ss = prob.run(q, r, [], mode="detect", n=n)
        steps = detect_steps(
            prob.model,
            ss,
            out.whitened,
            alpha,
            ~np.isnan(out.innovations),
            step_directions(prob.model),
        )
        if steps and prob.gaps:  # exact sizes for the steps next to a gap
            steps = _refine_near_gaps(prob, q, r, steps, alpha, n)
        return steps

    def as_jumps(steps: list[Step]) -> list[tuple[int, np.ndarray]]:
        return [(s.sample, s.size) for s in steps]

    fits = {}
    n_obs = int(np.isfinite(Y[:, :n_ml]).sum())

    n_choices = np.log(max(n_ml - 1, 1) * STEP_DIRECTIONS.shape[1])

    def score(ll: float, steps: list[Step]) -> float:
        """Log-likelihood penalised by the Bayesian information criterion for the
        intensities and each step's sizes (one per direction it lies along), and for
        each step's time and direction, chosen among the samples and the directions, the
        log of their number (the length of their code)."""
        n_par = N_F + (r_fixed is None)
        kept = [s for s in steps if s.sample < n_ml]
        n_par += sum(s.directions.shape[1] for s in kept)
        return ll - 0.5 * n_par * np.log(n_obs) - len(kept) * n_choices

    seed: list[Step] = []
    noise = (_noise_guess(Y), _noise_floor(Y))
    holds: dict[str, float] = {}  # log-likelihood of each hold of P_ext (hold="auto")
    chosen = hold if hold != "auto" else "zoh"
    # a constant load is the same held or linear: nothing to choose
    auto = hold == "auto" and not np.all(P == P[0])

    def problem(name: str, h: str | None = None) -> _Problem:
        """The record's problem for a prior and a hold of P_ext (the chosen one)."""
        model = augmented_model(muscle, dt, basis, name, chosen if h is None else h)
        return _Problem(muscle, model, Y, P, noise)

    def at(pr: _Problem, q: np.ndarray, r: float) -> float:
        """Log-likelihood of the samples the intensities are fitted on, at ``q``, ``r``."""
        pr.correct_start(q, r, [])
        return float(pr.run(q, r, [], mode="likelihood", n=n_ml)[0].loglik)

    def choose_hold(held: _Problem, name: str, q: np.ndarray, r: float, ll: float | None) -> tuple:
        """The hold of P_ext, chosen at the first prior: held (``held``, the prior's
        problem with P_ext held, its start not yet corrected), or linear when that is
        more likely by :data:`HOLD_MARGIN` nats, each with its intensities fitted again
        from ``q``, ``r`` (the held fit, of log-likelihood ``ll``; compared at ``q``,
        ``r`` themselves when those are given, ``ll`` None). A linear hold that is
        :data:`HOLD_GATE` nats less likely at ``q``, ``r`` is not fitted. Returns the
        hold's problem, intensities, noise variance and log-likelihood."""
        nonlocal chosen
        linear = problem(name, "foh")
        holds["zoh"], holds["foh"] = at(held, q, r), at(linear, q, r)
        out = (held, q, r, ll)
        if ll is None:  # given intensities: compared at them
            if holds["foh"] > holds["zoh"] + HOLD_MARGIN:
                chosen, out = "foh", (linear, q, r, None)
            return out
        if holds["foh"] < holds["zoh"] - HOLD_GATE:
            return out
        # both refitted from the same point, so that the fit's own tolerance favours
        # neither (with a constant load the two are the same model)
        ll_h = held.fit(q, [], r_fixed, n_ml, step=0.7)[2]
        q_f, r_f, ll_f = linear.fit(q, [], r_fixed, n_ml, step=0.7)
        holds["zoh"], holds["foh"] = ll_h, ll_f
        if ll_f > ll_h + HOLD_MARGIN:
            chosen, out = "foh", (linear, q_f, r_f, ll_f)
        return out  # held: its first fit, as without the choice

    for name in priors:
        prob = problem(name)
        found: list[Step] = []
        if q_given is not None:
            q = q_given
            r = r_fixed if r_fixed is not None else prob.r_guess
            if auto and not holds:
                prob = choose_hold(prob, name, q, r, None)[0]
            prob.correct_start(q, r, [])
            if jumps:
                found = detect(prob, q, r)
            fits[name] = (prob, q, r, q, r, found, 0.0)
            continue
        # the steps of the prior fitted before are where the rounds of this one start
        found = seed
        q, r, ll = prob.fit(np.full(N_F, _Q0[name]), as_jumps(found), r_fixed, n_ml)
        if auto and not holds:  # decided at the first prior, kept for the other
            prob, q, r, ll = choose_hold(prob, name, q, r, ll)
        prob.correct_start(q, r, as_jumps(found))
        if not jumps:  # the intensities again from the corrected start
            q, r, ll = prob.fit(q, [], r_fixed, n_ml, step=0.7)
        best = (score(ll, found), q, r, q, r, found)
        # with the same steps, a prior that does not lead has no rounds of its own
        rounds = MAX_ROUNDS if jumps else 0
        if seed and best[0] < max(v[6] for v in fits.values()):
            rounds = 0
        for i in range(rounds):
            # the first detection with a quieter random walk: the intensity fitted without
            # steps is inflated by them, which hides the smaller ones
            quiet = i == 0 and not seed and name == "random-walk"
            q_det = q * (_FIRST_QUIET if quiet else 1.0)
            if i > 0:  # the start at this round's intensities and steps
                prob.correct_start(q, r, as_jumps(found))
            new = detect(prob, q_det, r, n_ml)
            if (i > 0 or seed) and _same_times(new, found):
                break
            q_new, r_new, ll = prob.fit(q, as_jumps(new), r_fixed, n_ml, step=0.7)
            sc = score(ll, new)
            if sc <= best[0]:  # the new steps do not pay for themselves: keep the last
                break
            best = (sc, q_new, r_new, q_det, r, new)
            found, q, r = new, q_new, r_new
        sc, q, r, q_det, r_det, found = best
        fits[name] = (prob, q, r, q_det, r_det, found, sc)
        seed = found

    def finish(name: str) -> JointEstimate:
        """The estimate with prior ``name`` as fitted: its steps over the whole record,
        the start, the sizes at the final intensities, the smoother and the bands."""
        prob, q, r, q_det, r_det, found, _ = fits[name]
        model = prob.model
        if jumps and q_given is None and N > n_ml:  # the whole record, with the same detector
            found = detect(prob, q_det, r_det)
        if found and prob.gaps:  # the times of the steps next to a gap, from the exact filter
            found = _gap_step_times(prob, q_det, r_det, found)
            if not np.array_equal(q, q_det):  # their sizes, if the final intensities reject them
                found = _refine_near_gaps(prob, q, r, found, alpha, test=True)

        def smoothed(q: np.ndarray, r: float, found: list[Step]) -> tuple:
            """The start, the steps' sizes at the final intensities, the smoother and the
            bands' parts, with the likely steps the detector left out taken."""
            start_cov = prob.correct_start(q, r, as_jumps(found))
            groups: list[tuple[list[int], np.ndarray]] = []
            if found:  # sizes the final intensities reject are fitted again, before the smoother
                test, ss = prob.run(q, r, as_jumps(found), mode="detect")
                found, groups = _final_sizes(prob, ss, found)
                refit = _refit_rejected_sizes(ss, test.whitened, found, groups, alpha, model)
                del test
                if refit is not None:
                    found = refit
                    start_cov = prob.correct_start(q, r, as_jumps(found))
            out, ss = prob.run(q, r, as_jumps(found), mode="smooth")
            untaken = _untaken(prob, out, found, alpha)
            bands = _Bands(model, model.state_space(q, r), out, found, start_cov, groups, untaken)
            taken = None
            if jumps and q_given is None:
                taken = _take_likely(prob, out, bands, found, untaken)
                if taken is not None:  # the likely steps the detector left out, in the estimate
                    found, groups = _final_sizes(prob, ss, taken)
                    bands.steps, bands.groups = found, [g for g in groups if len(g[0]) > 1]
                    bands.untaken = untaken.without_groups_of([s.sample for s in taken])
            return out, bands, found, taken

        out, bands, found, taken = smoothed(q, r, found)
        if taken is not None and any(s.sample < n_ml for s in taken):
            # a step left out of the samples the intensities were fitted on inflated them
            # (f1's 9-fold on a protocol whose first step came 20 ms after its start): fitted
            # again with it, and the estimate with them
            q, r, _ = prob.fit(q, as_jumps(taken), r_fixed, n_ml, step=0.7)
            del out, bands
            out, bands, found, _ = smoothed(q, r, taken)
        lev = slice(N_MUSCLE, N_MUSCLE + N_F)
        theta = out.smoothed[lev] + bands.time_shift()
        Tz = model.forces
        # keep the covariance windows and the innovations only (the means are copied out)
        light = dataclasses.replace(out, predicted=None, filtered=None, smoothed=None, _context={})
        bands.est = light
        forces = model.T @ theta
        cov = Tz @ out.steady.Ps @ Tz.T
        # the smoothed states stay; the filtered means and the run's context go before the
        # bands are summed (on a record of 1e6 samples, some 150 MB fewer at the peak)
        states, loglik, S_steady = out.smoothed[:N_MUSCLE], out.loglik, np.asarray(out.steady.S)
        del out
        rest = np.zeros((N_F, N))  # the components less the detected steps (their staircase)
        for st in found:
            rest[:, st.sample] -= st.size
        np.cumsum(rest, axis=1, out=rest)
        rest += theta
        obs = observability(muscle, dt, float(np.sqrt(r)), forces, cov, model.T @ rest)
        del rest
        var = bands.variances(model.T)
        for i, n in enumerate(NODAL_FORCES):
            var[i] += obs.floor_sd.get(n, 0.0) ** 2
        end_step = np.ptp(forces, axis=1)
        for st in found:
            end_step = np.maximum(end_step, np.abs(model.T @ st.size).max())
        end_blind = _end_blind(bands, alpha, end_step)
        return JointEstimate(
            forces=forces,
            var=var,
            cov=cov,
            states=states,
            theta=theta,
            basis=basis,
            prior=name,
            intensity=np.asarray(q, dtype=float),
            noise_sd=float(np.sqrt(r)),
            loglik=loglik,
            jumps=[(float(t[s.sample]), s.size) for s in found],
            steps=found,
            route="steady-state, exact at gaps" if prob.gaps else "steady-state",
            hold=model.hold,
            hold_loglik=holds,
            prior_scores={k: float(v[6]) for k, v in fits.items() if q_given is None},
            innovations=light.innovations,
            innovation_cov=S_steady,
            observability=obs,
            dt=dt,
            t0=float(t[0]),
            end_blind=end_blind,
            end_step=end_step,
            _bands=bands,
        )

    # the priors' weights: exp(score), normalised (the penalised likelihood approximates
    # the log evidence); a prior within reach of the leader is averaged with it
    top = max(v[6] for v in fits.values())
    raw = {k: float(np.exp(v[6] - top)) for k, v in fits.items()} if len(fits) > 1 else {}
    weights = {k: w / sum(raw.values()) for k, w in raw.items()}
    name = max(fits, key=lambda k: fits[k][6])
    used = [k for k in fits if k != name and weights.get(k, 0.0) >= PRIOR_WEIGHT_CUTOFF]
    est = finish(name)
    est.prior_weights = weights
    if not used:
        return est
    return _averaged([(weights[k], est if k == name else finish(k)) for k in (name, *used)])


def _averaged(parts: list[tuple[float, JointEstimate]]) -> JointEstimate:
    """The average of the estimates of several priors, ``parts`` (weight, estimate) with
    the leader first: means weighted, variances by the law of total variance (each
    prior's own plus the spread of the means); the rest (steps, intensities,
    innovations, observability) is the leader's."""
    total = sum(w for w, _ in parts)
    w = [x / total for x, _ in parts]
    ests = [e for _, e in parts]

    def mean(attr: str) -> np.ndarray:
        return sum(wi * getattr(e, attr) for wi, e in zip(w, ests, strict=True))

    forces = mean("forces")
    var = sum(wi * (e.var + (e.forces - forces) ** 2) for wi, e in zip(w, ests, strict=True))
    return dataclasses.replace(
        ests[0],
        forces=forces,
        var=var,
        theta=mean("theta"),
        states=mean("states"),
        _mixture=tuple(zip(w, ests, strict=True)),
    )


def resmooth(
    muscle: Muscle, t: np.ndarray, markers: np.ndarray, P_ext: np.ndarray, est: JointEstimate
) -> np.ndarray:
    """Nodal forces of the smoother for another muscle, everything else as in ``est``.

    The prior (the leading one where two are averaged), its intensities, the marker
    noise and the steps (times and sizes) of ``est`` are kept; the start offset is
    fitted again. Used to propagate the uncertainty of the parameters into the forces,
    as the difference of two such smoothers.

    Parameters
    ----------
    muscle : Muscle
        The model to smooth with.
    t, markers, P_ext : numpy.ndarray
        The record, as for :func:`joint_estimate`.
    est : JointEstimate
        The estimate whose settings are kept.

    Returns
    -------
    numpy.ndarray, shape (4, N)
        Smoothed nodal forces (N).
    """
    t, dt, Y, P = _check_record(t, markers, P_ext)
    model = augmented_model(muscle, dt, est.basis, est.prior, est.hold)
    prob = _Problem(muscle, model, Y, P)
    jumps = [(s.sample, s.size) for s in est.steps]
    r = est.noise_sd**2
    prob.correct_start(est.intensity, r, jumps)
    out, _ = prob.run(est.intensity, r, jumps, mode="mean")
    return model.T @ out.smoothed[N_MUSCLE : N_MUSCLE + N_F]

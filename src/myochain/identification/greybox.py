"""Grey-box identification: maximum-likelihood output-error fit of K and L to raw markers.

The muscle model (eq. 6, masses given) is simulated exactly for the recorded load
(:mod:`myochain.identification.response`) and ``log K``, ``log L`` of the five parts are
fitted to the raw markers, no derivative needed, with what a laboratory recording adds as
nuisance terms projected out (:mod:`myochain.identification.nuisance`): per-marker
offsets always; a linear drift of each marker; the initial state (rest, equilibrium under
the first load, or free); the load's behaviour between samples (zero- or first-order
hold); the load as recorded or smoothed on its plateaus when the dynamometer is noisy
(:mod:`myochain.identification.loads`). Internal forces ``P11..P32`` given as columns of
the recording act as known inputs. The nuisance terms are chosen by the Bayesian
information criterion unless fixed (:mod:`myochain.identification.selection`); the
choice is reported.

The fit starts from the massless series chain (:mod:`myochain.identification.start`, a
global search needing no segmentation), from the given parameters if any, and, when the
result leaves residuals above the noise level, from dispersed starts too; the spread of
the optima is reported. Each marker's noise level is estimated (Gaussian maximum
likelihood, one sigma per marker, or one for all with ``noise_model="common"``).
Standard errors come from the Jacobian of the projected residuals (the nuisance terms
estimated): ``(J^T J)^-1`` when the residuals are white, the Newey-West sandwich when they
are serially correlated (:func:`~myochain.identification.noise.hac_covariance`); the
result says which.

The whole recording gives the pooled coefficients (the ones written). Per kind of work and
per step (length range) the steps are fitted separately
(:mod:`myochain.identification.windows`); their consistency with each other is tested.
The diagnostics (:mod:`myochain.identification.diagnostics`) check the numbers written
against the noise level, the whiteness of the residuals, the standard errors, the given
masses and the consistency of the steps, give a verdict, and warn once per problem.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .._blas import single_thread_blas
from .._plotting import plot_doc
from .._validation import check_choice, check_time_grid
from ..discretization import discretize
from ..errors import IdentificationError, ParameterTypeError
from ..io.plausibility import recording_scale_warnings
from ..io.recording import Recording, as_recording
from ..model import Muscle, as_muscle
from ..parameters import N_PARTS, MuscleParameters
from ..recursion import BlockPropagator
from ..signals import INPUTS, POSITIONS
from .diagnostics import (
    FAILED_RATIO,
    K_PRECISION,
    MIN_DIFFERENCE,
    PRECISION,
    TEST_LEVEL,
    Diagnostics,
    IdentificationWarning,
    Problem,
    coloured,
    residual_threshold,
)
from .loads import load_is_noisy, smoothed_load
from .masses import mass_check
from .noise import difference_noise_level, hac_covariance, whiteness
from .nuisance import NUISANCE_CHOICES
from .outputerror import FitOutcome, OutputErrorProblem, params_of, theta_of
from .paper import paper_identify, reference_markers, resolve_masses
from .response import InputRecord
from .segmentation import Segmentation, segment_recording
from .selection import PooledFit, StartOutcome, dispersed_starts, fit_pooled, residual_sd
from .start import chain_start
from .tables import Estimate, estimates_frame, estimates_to_json, plot_estimates
from .windows import WindowFit, fit_windows, model_states, step_heterogeneity, work_consistency

__all__ = ["GreyboxResult", "greybox_identify", "marker_model"]

NoiseModel = Literal["per-marker", "common"]
Choice = Literal["auto"] | str

#: Distinct optima: a cost within this (chi-square, 10 coefficients) of the best ...
_OPTIMA_COST = 25.0
#: ... and coefficients more than this many standard errors from it.
_OPTIMA_SE = 5.0


def marker_model(
    params: MuscleParameters | Muscle, dt: float, hold: str = "zoh"
) -> tuple[BlockPropagator, np.ndarray, np.ndarray, np.ndarray]:
    """Propagator and matrices of the muscle with input ``P_ext`` and the 5 marker outputs.

    Parameters
    ----------
    params : MuscleParameters or Muscle
        The model (SI coefficients).
    dt : float
        Sampling interval in s (exact discretisation).
    hold : {"zoh", "foh"}
        Inter-sample behaviour of the load.

    Returns
    -------
    tuple
        ``(propagator, C, D, static)``: ``y = C x + D u`` gives ``x0..x4`` (m) and
        ``static`` is the equilibrium state per newton of ``P_ext`` (m/N, m/s).
    """
    mu = as_muscle(params, "params")
    B = mu.B[:, :1]
    prop = BlockPropagator(discretize(mu.A, B, dt, hold))
    static = np.concatenate(
        [np.linalg.solve(mu.stiffness_matrix, mu.force_matrix[:, 0]), np.zeros(N_PARTS)]
    )
    return prop, mu.C[:N_PARTS], mu.D[:N_PARTS, :1], static


def recording_inputs(rec: Recording) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The inputs acting in a recording: ``P_ext`` and any non-zero internal force.

    Internal forces with identical samples share one row (figure C's ``P11 = P12 = P31 =
    P32``).

    Parameters
    ----------
    rec : Recording
        With ``P_ext`` (N) and optionally ``P11..P32`` (N).

    Returns
    -------
    U : numpy.ndarray, shape (m, N)
        Input rows, N.
    T : numpy.ndarray, shape (7, m)
        Their map onto ``P_ext, P11..P32``.
    names : list of str
        The inputs acting, e.g. ``["P_ext", "P11+P12+P31+P32", "P21+P22"]``.
    """
    rows = [rec["P_ext"]]
    maps = [[0]]
    for i, name in enumerate(INPUTS[1:], start=1):
        if name not in rec:
            continue
        x = rec[name]
        if not np.all(np.isfinite(x)):
            raise IdentificationError(
                f"{name} has missing samples: an internal force given in the recording must "
                "be known throughout (or leave the column out)"
            )
        if not np.any(x):
            continue
        for r, row in enumerate(rows[1:], start=1):
            if np.array_equal(row, x):
                maps[r].append(i)
                break
        else:
            rows.append(x)
            maps.append([i])
    T = np.zeros((len(INPUTS), len(rows)))
    for r, cols in enumerate(maps):
        T[cols, r] = 1.0
    names = ["+".join(INPUTS[c] for c in cols) for cols in maps]
    return np.vstack(rows), T, names


@dataclass
class GreyboxResult:
    """Result of the grey-box fit.

    Attributes
    ----------
    params : MuscleParameters
        Pooled estimate (whole recording), with the given masses.
    K_se, L_se : numpy.ndarray
        Standard errors of the pooled K (N/m) and L (N s/m).
    covariance : numpy.ndarray
        Covariance of ``(log K, log L)``, 10 x 10 (``covariance_method`` says how).
    noise_sd : numpy.ndarray
        Estimated marker noise standard deviations, m (one per marker).
    residuals : numpy.ndarray
        Fit residuals (simulated - measured), (5, N) in m; NaN = missing.
    simulated : numpy.ndarray
        Simulated markers of the pooled fit with its offsets, drift and initial state,
        (5, N) in m.
    t : numpy.ndarray
        Sample times, s.
    pooled : Estimate
        The pooled row.
    works, steps : list of Estimate
        Per kind of work and per step (length range), if requested.
    start : MuscleParameters
        Starting values of the pooled fit that reached the optimum.
    nfev : int
        Model simulations, all fits.
    segmentation : Segmentation or None
        The load steps (None when the recording has none).
    choices : dict
        The nuisance terms used and why (``initial_state``, ``hold``, ``drift``, ``load``,
        ``inputs``, ``covariance``, ``start``), JSON-ready.
    diagnostics : Diagnostics
        The checks of the numbers written and their verdict.
    covariance_method : str
        ``"plain"`` (``(J^T J)^-1 s^2``) or ``"hac"`` (Newey-West, serially correlated
        residuals).
    """

    params: MuscleParameters
    K_se: np.ndarray
    L_se: np.ndarray
    covariance: np.ndarray
    noise_sd: np.ndarray
    residuals: np.ndarray
    simulated: np.ndarray
    t: np.ndarray
    pooled: Estimate
    works: list[Estimate]
    steps: list[Estimate]
    start: MuscleParameters
    nfev: int
    segmentation: Segmentation | None
    choices: dict[str, Any] = field(default_factory=dict)
    diagnostics: Diagnostics = field(default_factory=Diagnostics)
    covariance_method: str = "plain"

    method = "greybox"

    @property
    def verdict(self) -> str:
        """The diagnostics' verdict: ``"ok"``, ``"suspect"`` or ``"failed"``."""
        return self.diagnostics.verdict

    def to_pandas(self):  # noqa: ANN201
        """Pooled, per-work and per-step rows as a DataFrame (SI units)."""
        return estimates_frame([self.pooled, *self.works, *self.steps])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``K``, ``L``, ``m``, ``K_se``, ``L_se``, ``covariance``,
        ``noise_sd``, ``choices``, ``diagnostics``, the tables and the load steps found
        (``segmentation``; SI)."""
        out = self.params.to_dict()
        out.update(
            method="greybox",
            K_se=[float(v) for v in self.K_se],
            L_se=[float(v) for v in self.L_se],
            covariance=[[float(v) for v in row] for row in self.covariance],
            covariance_parameters="log K0..K4, log L0..L4",
            noise_sd=[float(v) for v in self.noise_sd],
            choices=self.choices,
            diagnostics=self.diagnostics.to_dict(),
            per_step=estimates_to_json(self.steps),
            per_work=estimates_to_json(self.works),
            segmentation=[]
            if self.segmentation is None
            else [
                {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}
                for row in self.segmentation.to_pandas().to_dict("records")
            ],
        )
        return out

    @plot_doc(
        panels="K0..K4, then L0..L4 for the coefficients; x0..x4 for the residuals",
        layout="shape (2, 5) or (5, 1)",
    )
    def plot(  # noqa: ANN201
        self,
        truth: MuscleParameters | None = None,
        *,
        title: str | None = None,
        ax: Any = None,
        fig: Any = None,
    ):
        """Per-step (or per-work) K and L if fitted, else the residuals per marker.

        Parameters
        ----------
        truth : MuscleParameters or Muscle, optional
            Reference values drawn as dashed lines (coefficient panels).
        """
        from .._plotting import panels

        if self.steps or self.works:
            return plot_estimates(
                self.steps or self.works,
                truth=truth,
                title=title,
                default_title="Grey-box fit per length range",
                ax=ax,
                fig=fig,
            )
        p = panels(N_PARTS, 1, ax=ax, fig=fig, sharex=True, figsize=(8, 8))
        for j, a in enumerate(p.flat):
            a.plot(self.t, 1e3 * self.residuals[j], lw=0.5)
            a.set_ylabel(f"x{j} res. [mm]")
            a.grid(True)
        p.flat[-1].set_xlabel("Time [s]")
        default = (
            "Grey-box fit residuals (simulated - measured), noise sd ["
            + ", ".join(f"{1e3 * s:.3g}" for s in self.noise_sd)
            + "] mm"
        )
        return p.done(title, default)


def _option(value: str, name: str, choices: tuple[str, ...]) -> tuple[str, ...]:
    """The allowed values of a nuisance option: all for ``"auto"``, else the one given."""
    check_choice(value, name, ("auto", *choices))
    return choices if value == "auto" else (value,)


def greybox_identify(
    recording: Recording | Any,
    masses: object = None,
    *,
    start: MuscleParameters | Muscle | Literal["auto", "paper", "quick"] = "auto",
    segmentation: Segmentation | None = None,
    steps: Iterable[float] | None = None,
    per: Iterable[Literal["work", "step"]] = (),
    noise_model: NoiseModel = "per-marker",
    initial_state: Literal["auto", "rest", "equilibrium", "free"] = "auto",
    hold: Literal["auto", "zoh", "foh"] = "auto",
    drift: Literal["auto", "none", "linear"] = "auto",
    load: Literal["auto", "recorded", "smoothed"] = "auto",
    max_iter: int = 30,
) -> GreyboxResult:
    """Fit K and L to the raw markers by maximum-likelihood output error.

    Parameters
    ----------
    recording : Recording, mapping of str to array_like, or pandas.DataFrame
        Markers ``x0..x4`` (m, NaN = missing) and ``P_ext`` (N, complete), with ``t`` (s);
        internal forces ``P11..P32`` (N) if any act.
    masses : array_like of 5, MuscleParameters or Muscle, optional
        Masses m0..m4 in kg; taken from ``start`` when not given.
    start : MuscleParameters, Muscle or {"auto", "paper", "quick"}
        Starting values besides the massless series chain (which is always tried):
        ``"auto"`` and ``"quick"`` add none; ``"paper"`` adds the paper's estimates
        (:func:`paper_identify`, which estimates the marker derivatives first); parameters
        are added as given (and give the masses if ``masses`` is not given).
    segmentation : Segmentation, optional
        Steps for the per-work and per-step fits and the smoothed load (default:
        :func:`segment_recording`; the pooled fit needs none).
    steps : iterable of float, optional
        Onset times of the steps in s, given by hand (for the default segmentation).
    per : iterable of {"work", "step"}
        Also fit separate coefficients per kind of work and/or per step (length range).
    noise_model : {"per-marker", "common"}
        One noise level per marker (estimated) or one for all.
    initial_state : {"auto", "rest", "equilibrium", "free"}
        Initial state of the muscle: at rest (zero) at the first sample, in equilibrium
        under the first load, or free; ``"auto"`` chooses by likelihood.
    hold : {"auto", "zoh", "foh"}
        Load between samples: constant (zero-order hold) or linear (first-order hold).
    drift : {"auto", "none", "linear"}
        Marker drift model (offsets are always fitted).
    load : {"auto", "recorded", "smoothed"}
        The load as recorded or smoothed on its plateaus (a noisy dynamometer).
    max_iter : int
        Limit of Jacobian evaluations per fit.

    Returns
    -------
    GreyboxResult

    Warns
    -----
    IdentificationWarning
        Once per failed check of the diagnostics (:mod:`myochain.identification.diagnostics`).

    Raises
    ------
    IdentificationError
        Missing masses, too few samples, no load variation, or unidentifiable
        coefficients.
    """
    recording = as_recording(recording)
    for line in recording_scale_warnings(recording):  # mm, or absolute positions
        warnings.warn(line, IdentificationWarning, stacklevel=2)
    if isinstance(start, str):
        check_choice(start, "start", ("auto", "paper", "quick"))
    elif isinstance(start, (Muscle, MuscleParameters)):
        start = as_muscle(start, "start").params
    else:
        raise ParameterTypeError(
            f"start must be MuscleParameters, a Muscle, 'auto', 'paper' or 'quick', got {start!r}"
        )
    if masses is None and isinstance(start, MuscleParameters):
        masses = start
    m = resolve_masses(masses)
    check_choice(noise_model, "noise_model", ("per-marker", "common"))
    per = tuple(per)
    for p in per:
        check_choice(p, "per", ("work", "step"))
    options = {
        "initial_state": _option(initial_state, "initial_state", NUISANCE_CHOICES["initial_state"]),
        "hold": _option(hold, "hold", ("zoh", "foh")),
        "drift": _option(drift, "drift", NUISANCE_CHOICES["drift"]),
        "load": _option(load, "load", ("recorded", "smoothed")),
    }
    fixed = {
        k: v
        for k, v in (
            ("initial_state", initial_state),
            ("hold", hold),
            ("drift", drift),
            ("load", load),
        )
        if v != "auto"
    }
    recording.require(("P_ext", *POSITIONS))
    t, dt = check_time_grid(recording.t, "recording.t")
    with single_thread_blas():
        return _identify(
            recording,
            m,
            start,
            segmentation,
            steps,
            per,
            noise_model,
            options,
            fixed,
            max_iter,
            t,
            dt,
        )


def _segmentation(
    recording: Recording, segmentation: Segmentation | None, steps
) -> tuple[Segmentation | None, str | None]:
    if segmentation is not None:
        if not isinstance(segmentation, Segmentation):
            raise ParameterTypeError(
                f"segmentation must be a Segmentation, got {type(segmentation).__name__}"
            )
        return segmentation, None
    try:
        return segment_recording(recording, steps=None if steps is None else list(steps)), None
    except IdentificationError as exc:
        if steps is not None:
            raise
        return None, str(exc)


def _identify(
    recording: Recording,
    m: np.ndarray,
    start: MuscleParameters | str,
    segmentation: Segmentation | None,
    steps,
    per: tuple,
    noise_model: str,
    options: dict,
    fixed: dict,
    max_iter: int,
    t: np.ndarray,
    dt: float,
) -> GreyboxResult:
    Y = recording.markers
    mask = np.isfinite(Y)
    for j, name in enumerate(POSITIONS):
        if mask[j].sum() < 20:
            raise IdentificationError(
                f"marker {name} has {int(mask[j].sum())} observed samples: too few to fit"
            )
    P = recording["P_ext"]
    if not np.all(np.isfinite(P)):
        k = int(np.argmax(~np.isfinite(P)))
        raise IdentificationError(
            f"P_ext has a missing sample at t = {t[k]:.6g} s; the load must be known throughout"
        )
    U, T, input_names = recording_inputs(recording)
    if not np.any(np.ptp(U, axis=1) > 0):
        raise IdentificationError(
            "the load does not vary (P_ext is constant and no internal force acts): K and L "
            "cannot be identified from a recording without a load change"
        )
    seg, seg_error = _segmentation(recording, segmentation, steps)
    diag = Diagnostics()
    if seg is None:
        diag.notes.append(
            "not a stepwise protocol ("
            + seg_error.split(":", 1)[-1].strip().split(";")[0]
            + "): the per-step and per-work checks and the smoothed load are not available"
        )
    noise = difference_noise_level(Y, mask)
    scale = max(float(np.nanmax(np.abs(Y))), 1e-300)
    sigma0 = np.maximum(noise.sd, 1e-10 * scale)
    if noise_model == "common":
        sigma0 = np.full(N_PARTS, float(np.mean(sigma0)))
    loads = {}
    if "recorded" in options["load"]:
        loads["recorded"] = InputRecord(U, T, dt)
    noisy_load = seg is not None and load_is_noisy(seg.force_noise, P)
    if "smoothed" in options["load"]:
        if seg is None:
            if options["load"] == ("smoothed",):
                raise IdentificationError(
                    "load='smoothed' needs the plateaus of a stepwise protocol; " + seg_error
                )
        elif noisy_load or options["load"] == ("smoothed",):
            Us = U.copy()
            Us[0] = smoothed_load(P, seg.plateaus, dt)
            loads["smoothed"] = InputRecord(Us, T, dt)
    starts = _starts(recording, seg, m, start, t, Y, next(iter(loads.values())))
    pooled = fit_pooled(
        t,
        Y,
        loads,
        m,
        sigma0,
        starts,
        holds=options["hold"],
        initial_states=options["initial_state"],
        drifts=options["drift"],
        max_iter=max_iter,
    )
    nfev = pooled.problem.nfev
    problem, fit = pooled.problem, pooled.outcome
    # final noise levels (maximum likelihood) and a refit if they changed the weights
    sigma = _noise_levels(problem, fit, noise_model, sigma0)
    if np.max(np.abs(sigma / problem.sigma - 1.0)) > 0.05:
        problem = OutputErrorProblem(t, Y, problem.inputs, m, sigma, problem.windows, problem.hold)
        fit = problem.fit(fit.theta, max_iter=max_iter)
        nfev += problem.nfev
        sigma = _noise_levels(problem, fit, noise_model, sigma0)
    ratio = residual_sd(problem, fit) / sigma0
    inadequate = bool(np.any(ratio > residual_threshold(noise.rel_se)))
    if inadequate and not isinstance(start, MuscleParameters) and start != "quick":
        # the global check: other starts on the chosen model
        extra = dispersed_starts(starts[0][1])
        for label, st in extra:
            f2 = problem.fit(theta_of(st), max_iter=max_iter)
            pooled.starts.append(
                StartOutcome(label, st, f2.theta, f2.evaluation.cost, stage="final")
            )
            if f2.evaluation.cost < fit.evaluation.cost - 1.0:
                fit = f2
        nfev += problem.nfev
    white = _whiteness(problem, fit)
    cov, method, s2 = _covariance(problem, fit, white)
    theta = fit.theta[: 2 * N_PARTS]
    K, L = np.exp(theta[:N_PARTS]), np.exp(theta[N_PARTS:])
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    params = MuscleParameters(K, L, m)
    projection = fit.evaluation.projections[0]
    simulated = (
        fit.evaluation.models[0] + projection.offsets[:, None] + projection.drift[:, None] * t
    )
    residuals = np.where(mask, simulated - Y, np.nan)
    chosen = pooled.chosen
    choices = _choices(pooled, fixed, input_names, method, starts)
    # -- diagnostics of the pooled estimate
    _check_residuals(diag, ratio, noise, white, fixed, chosen, sigma0, residual_sd(problem, fit))
    _check_precision(diag, theta, se, dt)
    _check_convergence(diag, fit, pooled, cov)
    _check_masses(diag, problem, fit, s2, options["hold"], "hold" not in fixed)
    diag.figures["residual_sd"] = [float(v) for v in residual_sd(problem, fit)]
    diag.figures["noise_level"] = [float(v) for v in noise.sd]
    diag.figures["residual_noise_ratio"] = [float(v) for v in ratio]
    diag.figures["relative_se"] = {n: float(v) for n, v in zip(_NAMES, se, strict=True)}
    # -- per work and per step
    drift_free = Y - projection.drift[:, None] * t
    pooled_row = _estimate(
        "all", "both", seg, None, K, L, K * se[:N_PARTS], L * se[N_PARTS:], "whole recording"
    )
    works: list[Estimate] = []
    steps_rows: list[Estimate] = []
    if per and seg is not None:
        x_init = _initial_state(problem, fit)
        states = model_states(fit.theta, m, problem.inputs, problem.hold, x_init)

        def window_cov(pb: OutputErrorProblem, f: FitOutcome):
            w = _whiteness(pb, f)
            c, _, _ = _covariance(pb, f, w, force="hac" if method == "hac" else None)
            r = residual_sd(pb, f) / sigma0
            return c, bool(np.any(r > residual_threshold(noise.rel_se)))

        groups_w, groups_s = [], []
        if "work" in per:
            for work in ("lengthening", "shortening"):
                g = [s for s in seg.steps if s.work == work]
                if g:
                    groups_w.append((work, g))
        if "step" in per:
            groups_s = [(f"step {s.number}", [s]) for s in seg.steps]
        # A pooled model that does not describe the markers (e.g. coefficients that
        # depend on the kind of work) may have chosen its hold and drift to absorb the
        # misfit: the windows then keep the raw markers and try each allowed hold.
        inadequate_now = bool(np.any(ratio > residual_threshold(noise.rel_se)))
        Yw = Y if inadequate_now else drift_free
        holds = options["hold"] if inadequate_now else (problem.hold,)

        def windows(groups):
            best, skipped = {}, set()
            for h in holds:
                fits, sk = fit_windows(
                    groups, t, Yw, problem.inputs, m, sigma, h, fit.theta, states, window_cov
                )
                skipped |= set(sk)
                for f in fits:
                    old = best.get(f.label)
                    if old is None or f.outcome.evaluation.cost < old.outcome.evaluation.cost:
                        best[f.label] = f
            fits = [best[label] for label, _ in groups if label in best]
            return fits, [label for label, _ in groups if label not in best and label in skipped]

        wf, skipped_w = windows(groups_w)
        sf, skipped_s = windows(groups_s)
        if skipped_w or skipped_s:
            diag.notes.append(
                "not fitted separately, their steps alone do not determine all ten "
                "coefficients: " + ", ".join(skipped_w + skipped_s)
            )
        X = reference_markers(recording, seg)
        works = [_window_estimate(f, seg, X) for f in wf]
        steps_rows = [_window_estimate(f, seg, X) for f in sf]
        nfev += sum(f.outcome.nfev for f in wf + sf)
        _check_consistency(diag, wf, sf)
    elif per:
        diag.notes.append("per-work and per-step fits not run: no load steps")
    start_used = next(
        (so.start for so in pooled.starts if np.allclose(so.theta, fit.theta, rtol=0, atol=1e-6)),
        starts[0][1],
    )
    result = GreyboxResult(
        params,
        K * se[:N_PARTS],
        L * se[N_PARTS:],
        cov,
        sigma,
        residuals,
        simulated,
        t,
        pooled_row,
        works,
        steps_rows,
        start_used,
        nfev,
        seg,
        choices,
        diag,
        method,
    )
    diag.warn(stacklevel=4)
    return result


_NAMES = [f"K{k}" for k in range(N_PARTS)] + [f"L{k}" for k in range(N_PARTS)]


def _starts(
    recording, seg, m, start, t, Y, inputs: InputRecord
) -> list[tuple[str, MuscleParameters]]:
    """The starting values: the massless chain, then the given or the paper's ones."""
    out = []
    chain = chain_start(Muscle(MuscleParameters([1.0] * 5, [1.0] * 5, m)), t, Y, inputs.U, inputs.T)
    if chain is not None:
        out.append(("series chain", chain))
    if isinstance(start, MuscleParameters):
        out.append(("given", MuscleParameters(start.K, start.L, m)))
    elif start == "paper" and seg is not None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", IdentificationWarning)
                out.append(("paper", paper_identify(recording, m, segmentation=seg).params))
        except IdentificationError:
            pass
    if not out:  # no usable start: log-spaced generic ones
        for tau in (0.01, 0.1, 1.0):
            out.append(
                (f"generic (tau {tau:g} s)", MuscleParameters([1e4] * 5, [1e4 * tau] * 5, m))
            )
    return out


def _noise_levels(
    problem: OutputErrorProblem, fit: FitOutcome, noise_model: str, sigma0: np.ndarray
) -> np.ndarray:
    sd = residual_sd(problem, fit)
    floor = 1e-3 * sigma0
    if noise_model == "common":
        n = problem.mask.sum(axis=1)
        sd = np.full(N_PARTS, float(np.sqrt(np.sum(n * sd**2) / np.sum(n))))
    return np.maximum(sd, floor)


def _whiteness(problem: OutputErrorProblem, fit: FitOutcome):
    """Whiteness of the residuals of every window together (the first window's mask)."""
    res = []
    masks = []
    for pr, w in zip(fit.evaluation.projections, problem.windows, strict=True):
        res.append(pr.residual)
        masks.append(problem.mask[:, w.start : w.stop])
    R = np.concatenate(res, axis=1)
    M = np.concatenate(masks, axis=1)
    wh = whiteness(R, M)
    return wh


def _max_correlation(problem: OutputErrorProblem, fit: FitOutcome, lags: int = 20) -> np.ndarray:
    R = np.concatenate([pr.residual for pr in fit.evaluation.projections], axis=1)
    out = np.zeros(R.shape[0])
    for j in range(R.shape[0]):
        x = R[j] - R[j].mean()
        c0 = float(x @ x)
        if c0 > 0:
            out[j] = max(abs(float(x[k:] @ x[:-k])) / c0 for k in range(1, lags + 1))
    return out


def _covariance(problem: OutputErrorProblem, fit: FitOutcome, white, force: str | None = None):
    """Covariance of theta: plain for white residuals, Newey-West for coloured ones."""
    J, r = fit.jacobian, fit.evaluation.vector
    dof = max(r.size - J.shape[1] - fit.evaluation.n_nuisance, 1)
    s2 = float(r @ r) / dof
    JTJ = J.T @ J
    cond = np.linalg.cond(JTJ)
    if not (np.isfinite(cond) and cond < 1e14):
        raise IdentificationError(
            f"K and L are not identifiable from the data (condition number of J^T J {cond:.3g})"
        )
    plain = np.linalg.inv(JTJ) * s2
    corr = _max_correlation(problem, fit)
    use_hac = force == "hac" or (force is None and bool(np.any(coloured(white.p_value, corr))))
    if not use_hac:
        return plain, "plain", s2
    hac, _ = hac_covariance(J, r, _time_index(problem), problem.t.size)
    return hac, "hac", s2


def _time_index(problem: OutputErrorProblem) -> np.ndarray:
    """Sample index of each entry of the residual vector (marker-major per window)."""
    parts = []
    for w in problem.windows:
        idx = np.broadcast_to(np.arange(w.start, w.stop), (N_PARTS, w.stop - w.start))
        parts.append(idx[problem.mask[:, w.start : w.stop]])
    return np.concatenate(parts)


def _initial_state(problem: OutputErrorProblem, fit: FitOutcome) -> np.ndarray:
    """The pooled fit's initial state (m, m/s)."""
    w = problem.windows[0]
    nu = w.nuisance
    mu = Muscle(params_of(fit.theta, problem.masses))
    from .response import static_state

    if nu.initial_state == "free":
        x = fit.evaluation.projections[0].x0
        return np.zeros(2 * N_PARTS) if x is None else x
    if nu.initial_state == "equilibrium":
        return static_state(mu, problem.inputs.T) @ problem.inputs.U[:, 0]
    return np.zeros(2 * N_PARTS)


def _choices(pooled: PooledFit, fixed: dict, input_names: list[str], method: str, starts) -> dict:
    c = pooled.chosen
    cands = pooled.candidates
    out: dict[str, Any] = {}
    for key, value in (
        ("initial_state", c.nuisance.initial_state),
        ("hold", c.hold),
        ("drift", c.nuisance.drift),
        ("load", c.load),
    ):
        if key in fixed:
            out[key] = {"value": value, "why": "given"}
            continue
        same = [x for x in cands if x.refined and getattr_key(x, key) != value]
        rivals = [x for x in cands if getattr_key(x, key) != value]
        if not rivals:
            why = "the only candidate"
        else:
            best_rival = min(rivals, key=lambda x: x.bic)
            why = (
                f"smallest BIC; the best alternative ({getattr_key(best_rival, key)}) has BIC "
                f"larger by {best_rival.bic - c.bic:.1f}"
                + ("" if best_rival.refined or same else " (predicted by one Gauss-Newton step)")
            )
        out[key] = {"value": value, "why": why}
    out["inputs"] = {"value": input_names, "why": "the forces acting in the recording"}
    out["covariance"] = {
        "value": method,
        "why": "residuals white"
        if method == "plain"
        else "residuals serially correlated: Newey-West sandwich",
    }
    out["start"] = {
        "value": [s.label for s in pooled.starts],
        "costs": [float(s.cost) for s in pooled.starts],
        "spread": [float(np.max(np.abs(s.theta - pooled.outcome.theta))) for s in pooled.starts],
    }
    out["candidates"] = [x.describe() for x in cands]
    return out


def getattr_key(c, key: str) -> str:
    """The value of a choice in a candidate."""
    if key in ("initial_state", "drift"):
        return getattr(c.nuisance, key)
    return getattr(c, key)


def _check_residuals(diag: Diagnostics, ratio, noise, white, fixed, chosen, sigma0, res_sd) -> None:
    limit = residual_threshold(noise.rel_se)
    diag.figures["whiteness"] = {
        "lag1": [float(v) for v in white.lag1],
        "band99": [float(v) for v in white.band],
        "ljung_box": [float(v) for v in white.q],
        "p_value": [float(v) for v in white.p_value],
        "lags": white.lags,
    }
    bad = np.flatnonzero(ratio > limit)
    if fixed:
        opts = ", ".join(f"--{k.replace('_', '-')} {v}" for k, v in fixed.items())
        cause = f"the options fixed ({opts}) do not describe the recording, or unmodelled dynamics"
        cli = "--" + next(iter(fixed)).replace("_", "-") + " auto"
    else:
        cause = (
            "unmodelled dynamics (an active muscle, a load not applied at x0, nonlinear parts) "
            "or wrong masses"
        )
        cli = None
    if bad.size:
        j = int(bad[np.argmax(ratio[bad])])
        failed = bool(np.max(ratio) > FAILED_RATIO)
        diag.add(
            Problem(
                "residuals_above_noise",
                f"the fit leaves residuals above the marker noise level (x{j}: residual sd "
                f"{res_sd[j]:.3g} m, {ratio[j]:.3g} times the noise level {sigma0[j]:.3g} m of "
                "its third differences), so K and L and their standard errors are not reliable",
                cause,
                cli,
                "check the recording and the options fixed",
                "failed" if failed else "suspect",
            )
        )


def _check_masses(diag: Diagnostics, problem, fit, s2, holds, hold_chosen: bool) -> None:
    # the messages fit the command line's one line (200 characters) with cause and option
    test = mass_check(problem, fit, s2, holds, TEST_LEVEL, hold_chosen)
    diag.figures["mass_scale"] = test.to_dict()
    if test.contradicted:
        diag.add(
            Problem(
                "masses_contradicted",
                f"the markers contradict the given masses: {test.scale:.3g} times them fit "
                f"better (likelihood ratio {test.statistic:.3g}, p = {test.p_value:.1e}): K, L "
                "may be biased",
                "wrong masses",
                "--masses",
                "check the masses given (masses=)",
            )
        )
    elif test.confounded_with_hold:
        s = test.per_hold["zoh"]["scale"]
        diag.add(
            Problem(
                "masses_undetermined",
                f"the masses are not determined: {s:.3g} times them with a held load fit as "
                "well as these with a linear one (the hold chosen)",
                "wrong masses",
                "--hold zoh",
                "give the hold (hold='zoh' if the load is held between samples)",
            )
        )
    elif test.undetermined:
        lo, hi = test.interval
        diag.add(
            Problem(
                "masses_undetermined",
                f"the masses are not determined: any scale of them from {lo:.2g} to {hi:.2g} "
                "fits, so K and L rest on them as given",
                "low sampling rate or smooth loads",
                "--masses",
                "check the masses given (masses=)",
            )
        )


def _check_precision(diag: Diagnostics, theta, se, dt) -> None:
    limit = [K_PRECISION] * N_PARTS + [PRECISION] * N_PARTS
    bad = [(n, float(v)) for n, v, c in zip(_NAMES, se, limit, strict=True) if v > c]
    if not bad:
        return
    listing = ", ".join(f"{n} ({100 * v:.2g} %)" for n, v in bad)
    cause = "too little information in the recording"
    L0_bad = any(n == "L0" for n, _ in bad)
    if L0_bad:
        tau0 = float(np.exp(theta[N_PARTS] - theta[0]))
        cause = (
            f"the insertion tendon's time constant L0/K0 = {tau0:.3g} s spans only "
            f"{tau0 / dt:.3g} samples"
            if tau0 / dt < 50
            else cause
        )
    diag.add(
        Problem(
            "poorly_determined",
            f"the data determine {listing} only poorly (standard error above "
            f"{100 * K_PRECISION:g} % for K, {100 * PRECISION:g} % for L)",
            cause,
            None,
            None,
        )
    )


def _check_convergence(diag: Diagnostics, fit: FitOutcome, pooled: PooledFit, cov) -> None:
    if not fit.success:
        diag.add(
            Problem(
                "not_converged",
                f"the fit did not converge ({fit.message})",
                "a poor start or a model that does not describe the data",
                "--params BASE.JSON",
                "give other starting values (start=MuscleParameters)",
                "failed",
            )
        )
    if fit.at_bound:
        names = ", ".join(_NAMES[i] for i in fit.at_bound if i < len(_NAMES))
        diag.add(
            Problem(
                "at_bound",
                f"{names} stopped at a factor 1000 from the start",
                "a model that does not describe the data, or a poor start",
                "--params BASE.JSON",
                "give other starting values (start=MuscleParameters)",
                "failed",
            )
        )
    se = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    spread = []
    # an optimum is compared with the best one of the same problem only: the global
    # starts share the most general model, the dispersed ones the chosen model
    glob = [so for so in pooled.starts if so.stage == "global"]
    ref_global = min(glob, key=lambda so: so.cost) if glob else None
    for so in pooled.starts:
        if so.stage == "global":
            best, ref = ref_global.cost, ref_global.theta
        else:
            best, ref = fit.evaluation.cost, fit.theta
        far = np.max(np.abs(so.theta[: 2 * N_PARTS] - ref[: 2 * N_PARTS]) / se)
        spread.append(float(far))
        if abs(so.cost - best) < _OPTIMA_COST and far > _OPTIMA_SE:
            diag.add(
                Problem(
                    "multiple_optima",
                    f"the start '{so.label}' reached other coefficients ({far:.3g} standard "
                    f"errors away) that describe the markers about as well (cost difference "
                    f"{so.cost - best:.3g})",
                    "the data do not single out one solution",
                    None,
                    None,
                )
            )
    diag.figures["start_spread_se"] = spread


def _check_consistency(diag: Diagnostics, works: list[WindowFit], steps: list[WindowFit]) -> None:
    by = {w.label: w for w in works}
    if "lengthening" in by and "shortening" in by:
        test = work_consistency(by["lengthening"], by["shortening"])
        diag.figures["work_consistency"] = test
        d = by["lengthening"].outcome.theta - by["shortening"].outcome.theta
        relevant = float(np.max(np.abs(d[: 2 * N_PARTS]))) >= MIN_DIFFERENCE
        if test["p_value"] < TEST_LEVEL and relevant:
            diag.add(
                Problem(
                    "work_dependent",
                    f"the coefficients differ between lengthening and shortening (Wald "
                    f"chi-square {test['statistic']:.3g} on {test['dof']} degrees of freedom, "
                    f"p = {test['p_value']:.2g}), so the pooled K and L are a compromise",
                    "work-dependent coefficients",
                    "--per work (the per_work table of the JSON)",
                    "use the per-work estimates (per=('work',))",
                )
            )
    if len(steps) >= 2:
        test = step_heterogeneity(steps)
        diag.figures["step_heterogeneity"] = test
        level = TEST_LEVEL / (2 * N_PARTS)
        th = np.array([f.outcome.theta[: 2 * N_PARTS] for f in steps])
        spread = np.ptp(th, axis=0) >= MIN_DIFFERENCE
        bad = [
            n
            for (n, p), big in zip(test["p_value"].items(), spread, strict=True)
            if p < level and big
        ]
        if bad:
            diag.add(
                Problem(
                    "length_dependent",
                    f"{', '.join(bad)} vary between the steps more than their standard errors "
                    f"allow (Cochran's Q, p < {level:.2g}), so the pooled values are a "
                    "compromise between length ranges",
                    "coefficients that depend on the length range (nonlinear parts)",
                    "--per step (the per_step table of the JSON)",
                    "use the per-step estimates (per=('step',))",
                )
            )


def _estimate(label, work, seg, steps, K, L, K_se, L_se, note) -> Estimate:
    numbers = tuple(s.number for s in seg.steps) if seg is not None else ()
    return Estimate(label, work, numbers, (0.0, 0.0), K, L, K_se, L_se, valid=True, note=note)


def _window_estimate(f: WindowFit, seg: Segmentation, X: np.ndarray) -> Estimate:
    from .segmentation import window_mean

    th = f.outcome.theta[: 2 * N_PARTS]
    K, L = np.exp(th[:N_PARTS]), np.exp(th[N_PARTS:])
    se = np.sqrt(np.maximum(np.diag(f.covariance), 0.0))
    ranges = []
    for s in f.steps:
        before = window_mean(X, seg.previous_window(s))[0]
        after = window_mean(X, s.steady)[0]
        ranges += [float(-before), float(-after)]
    work = f.steps[0].work if len({s.work for s in f.steps}) == 1 else "both"
    if work == "shortening":
        el = (max(ranges), min(ranges))
    else:
        el = (min(ranges), max(ranges))
    note = f"{len(f.steps)} steps" if len(f.steps) > 1 else ""
    if f.inadequate:
        note = (note + "; " if note else "") + "residuals above the noise level"
    return Estimate(
        f.label,
        work,
        tuple(s.number for s in f.steps),
        el,
        K,
        L,
        K * se[:N_PARTS],
        L * se[N_PARTS:],
        valid=True,
        note=note,
        info={"nfev": f.outcome.nfev},
    )

"""Grey-box identification: maximum-likelihood output-error fit of K and L to raw markers.

The muscle model (eq. 6, masses given) is simulated exactly for the recorded ``P_ext``
(zero-order hold, :class:`myochain.recursion.BlockPropagator`, only the five marker outputs)
and ``log K``, ``log L`` are fitted with :func:`scipy.optimize.least_squares` to the raw
markers, no derivatives needed. The residuals are ``(simulated - measured) / sigma_j`` per
marker ``j``; each marker's unknown zero is a nuisance offset, profiled out (its optimum is
the mean residual). With ``noise_model="per-marker"`` the fit is repeated once with each marker's
sigma estimated from the first fit's residuals (Gaussian maximum likelihood with unknown
per-marker variances); ``"common"`` uses one sigma. Standard errors come from
``(J^T J)^-1 s^2`` of the weighted residuals (``s^2`` their reduced chi-square), with the
Jacobian ``J`` in ``log K``, ``log L`` by central differences at the optimum, mapped back
to K and L by the delta method (``se(K) = K se(log K)``).

The whole protocol gives the pooled coefficients. Per kind of work (``per="work"``) and
per step, i.e. per length range (``per="step"``), the model is fitted to the motion of the
steps of that kind (or of that step) about their starting equilibria: each step is the
response, from rest, to the load change ``P_ext - P_before`` plus an offset. These are
incremental (tangent) coefficients of the length range. Fits start from the paper's
estimates (:func:`paper_identify`, with the recording's derivative columns or
:func:`myochain.kinematics.estimate_kinematics`) or, when that cannot run or
``start="quick"``, from eq. 3 with ``L = K tau``, ``tau`` the 63 % rise time of ``x0`` in
the first step. Each coefficient is searched within a factor 100 of its start; stopping at
that bound is warned about. So is a fit whose residuals are far above the noise level of
the markers (more than three times the robust scale of their sample-to-sample
differences, and above 1e-6 of their range): a wrong local minimum, a model that does not
describe the data, or strongly correlated noise. The pooled fit of a work-dependent muscle
misses the data by design when the fits per kind of work or per step describe them; then
only its row's note says so. The recording must begin at rest (the model starts at the
equilibrium of the first load sample).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.optimize

from .._blas import single_thread_blas
from .._plotting import plot_doc
from .._validation import check_choice, check_time_grid
from ..discretization import discretize
from ..errors import IdentificationError
from ..io.recording import Recording, as_recording
from ..model import Muscle, as_muscle
from ..parameters import N_PARTS, MuscleParameters
from ..recursion import BlockPropagator
from .paper import IdentificationWarning, paper_identify, reference_markers, resolve_masses
from .segmentation import Segmentation, segment_recording
from .tables import Estimate, estimates_frame, estimates_to_json, plot_estimates

__all__ = ["GreyboxResult", "greybox_identify", "marker_model"]

NoiseModel = Literal["per-marker", "common"]
#: Search range of each fitted coefficient: a factor e^_SPAN (100) either side of its start.
_SPAN = float(np.log(100.0))
#: A fit is flagged as inadequate when a marker's residual standard deviation exceeds
#: this factor times its noise level seen in the sample-to-sample differences (a reduced
#: chi-square of about the square of it) ...
_ADEQUACY_FACTOR = 3.0
#: ... and this fraction of the marker's range (the accuracy a fit of noise-free data
#: reaches is far below it).
_ADEQUACY_FLOOR = 1e-6


def marker_model(
    params: MuscleParameters | Muscle, dt: float
) -> tuple[BlockPropagator, np.ndarray, np.ndarray, np.ndarray]:
    """Propagator and matrices of the muscle with input ``P_ext`` and the 5 marker outputs.

    Parameters
    ----------
    params : MuscleParameters or Muscle
        The model (SI coefficients).
    dt : float
        Sampling interval in s (exact zero-order-hold discretisation).

    Returns
    -------
    tuple
        ``(propagator, C, D, static)``: ``y = C x + D u`` gives ``x0..x4`` (m) and
        ``static`` is the equilibrium state per newton of ``P_ext`` (m/N, m/s).
    """
    mu = as_muscle(params, "params")
    B = mu.B[:, :1]
    prop = BlockPropagator(discretize(mu.A, B, dt, "zoh"))
    static = np.concatenate(
        [np.linalg.solve(mu.stiffness_matrix, mu.force_matrix[:, 0]), np.zeros(N_PARTS)]
    )
    return prop, mu.C[:N_PARTS], mu.D[:N_PARTS, :1], static


@dataclass
class _Segment:
    """A stretch of data fitted with one parameter set: input, markers, mask."""

    U: np.ndarray  # (1, n) input in N
    Y: np.ndarray  # (5, n) markers in m (NaN = missing)
    u_init: float  # load of the initial equilibrium, N
    mask: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.mask = np.isfinite(self.Y)


def _simulate(theta: np.ndarray, m: np.ndarray, dt: float, segs: list[_Segment]) -> list:
    K, L = np.exp(theta[:N_PARTS]), np.exp(theta[N_PARTS:])
    prop, C, D, static = marker_model(MuscleParameters(K, L, m), dt)
    with np.errstate(over="ignore", invalid="ignore"):
        return [prop.run(static * s.u_init, s.U, C=C, D=D) for s in segs]


def _residual(sims: list, segs: list[_Segment], sigma: np.ndarray) -> np.ndarray:
    parts = []
    for S, s in zip(sims, segs, strict=True):
        for j in range(N_PARTS):
            ok = s.mask[j]
            r = S[j, ok] - s.Y[j, ok]
            parts.append((r - r.mean()) / sigma[j])  # profiled offset
    out = np.concatenate(parts)
    if not np.all(np.isfinite(out)):  # far outside the physical range: a large penalty
        out = np.full(out.size, 1e6)
    return out


def _inadequacy(segs: list[_Segment], residual_sd: np.ndarray, noise_sd: np.ndarray) -> str | None:
    """Why the residuals are far above the noise level of the markers, or None.

    ``noise_sd`` is the robust scale of the sample-to-sample differences of each marker
    (white noise of sd ``sigma`` gives ``sigma``; the motion only adds to it). A fit that
    describes the data leaves residuals at that level; residuals many times larger mean a
    wrong local minimum, a model that does not describe the data, or strongly correlated
    noise. In each case the estimates and their standard errors cannot be trusted.
    """
    span = np.array(
        [
            max(float(np.ptp(s.Y[j][s.mask[j]])) if s.mask[j].any() else 0.0 for s in segs)
            for j in range(N_PARTS)
        ]
    )
    level = np.maximum(noise_sd, _ADEQUACY_FLOOR * span)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(level > 0, residual_sd / level, np.inf)
    bad = np.flatnonzero(~(ratio <= _ADEQUACY_FACTOR))
    if not bad.size:
        return None
    j = int(bad[np.argmax(np.nan_to_num(ratio[bad], nan=np.inf))])
    return (
        f"the residuals are far above the noise level of the markers (x{j}: residual sd "
        f"{residual_sd[j]:.3g} m, {ratio[j]:.3g} times the noise level {level[j]:.3g} m seen "
        "in the sample-to-sample differences)"
    )


def _warn_inadequate(what: str, why: str, pooled: bool = False) -> None:
    extra = (
        ", the coefficients differ between lengthening and shortening (fit per=('work',))"
        if pooled
        else ""
    )
    warnings.warn(
        f"{what}: {why}; the fit stopped in a wrong local minimum or the model does not "
        f"describe the data{extra} (or the noise is strongly correlated), so K, L and their "
        "standard errors are not reliable; try other starting values (start='paper' or "
        "MuscleParameters)",
        IdentificationWarning,
        stacklevel=4,
    )


def _jacobian(fun, theta: np.ndarray, h: float = 1e-5) -> np.ndarray:
    cols = []
    for i in range(theta.size):
        e = np.zeros_like(theta)
        e[i] = h
        cols.append((fun(theta + e) - fun(theta - e)) / (2 * h))
    return np.column_stack(cols)


@dataclass
class _Fit:
    theta: np.ndarray
    cov: np.ndarray
    sigma: np.ndarray
    residuals: list  # per segment (5, n) in m, NaN where missing
    simulated: list
    nfev: int
    success: bool
    message: str
    inadequate: str | None = None  # why the residuals are far above the noise, if they are


def _fit(
    segs: list[_Segment],
    m: np.ndarray,
    dt: float,
    start: MuscleParameters,
    noise: str,
    max_nfev: int,
    what: str,
) -> _Fit:
    theta0 = np.log(np.concatenate([start.K, start.L]))
    sigma = np.ones(N_PARTS)
    n_obs = np.array([sum(int(s.mask[j].sum()) for s in segs) for j in range(N_PARTS)])
    if np.any(n_obs < 3 * len(segs)):
        raise IdentificationError(f"{what}: too few marker samples to fit")
    # first noise guess: robust (median) scale of the sample-to-sample differences
    diffs = [np.concatenate([np.diff(s.Y[j][s.mask[j]]) for s in segs]) for j in range(N_PARTS)]
    scale = np.array([np.median(np.abs(d)) / 0.6745 / np.sqrt(2.0) for d in diffs])
    floor = 1e-12 * max(float(np.nanmax(np.abs(s.Y))) for s in segs) + 1e-300
    sigma = np.maximum(scale, floor)
    if noise == "common":
        sigma = np.full(N_PARTS, float(np.mean(sigma)))
    nfev = 0
    passes = 2 if noise == "per-marker" else 1
    theta = theta0
    for _ in range(passes):

        def fun(th: np.ndarray, sigma: np.ndarray = sigma) -> np.ndarray:
            return _residual(_simulate(th, m, dt, segs), segs, sigma)

        res = scipy.optimize.least_squares(
            fun,
            theta,
            method="trf",
            bounds=(theta0 - _SPAN, theta0 + _SPAN),
            xtol=1e-10,
            ftol=1e-12,
            gtol=1e-12,
            max_nfev=max_nfev,
        )
        theta, nfev = res.x, nfev + res.nfev
        sims = _simulate(theta, m, dt, segs)
        raw = _residual(sims, segs, np.ones(N_PARTS))
        # per-marker residual sums of squares (the residual vector is marker-major per segment)
        rss = np.zeros(N_PARTS)
        pos = 0
        for s in segs:
            for j in range(N_PARTS):
                n = int(s.mask[j].sum())
                rss[j] += float(raw[pos : pos + n] @ raw[pos : pos + n])
                pos += n
        dof_j = n_obs - len(segs) - 2  # offsets, and 10 coefficients shared by 5 markers
        if noise == "per-marker":
            sigma = np.maximum(np.sqrt(rss / dof_j), floor)
        else:
            sigma = np.full(N_PARTS, max(np.sqrt(rss.sum() / dof_j.sum()), floor))
    inadequate = _inadequacy(segs, np.sqrt(rss / dof_j), scale)
    if not res.success:
        warnings.warn(
            f"{what}: least_squares did not converge ({res.message})",
            IdentificationWarning,
            stacklevel=3,
        )
    at_bound = np.flatnonzero(np.abs(np.abs(theta - theta0) - _SPAN) < 1e-6)
    if at_bound.size:
        names = [f"{'KL'[i // N_PARTS]}{i % N_PARTS}" for i in at_bound]
        warnings.warn(
            f"{what}: {names} stopped at a factor {np.exp(_SPAN):g} from the starting values; "
            "the model does not describe these data or the start is poor",
            IdentificationWarning,
            stacklevel=3,
        )

    def fun_final(th: np.ndarray) -> np.ndarray:
        return _residual(_simulate(th, m, dt, segs), segs, sigma)

    r = fun_final(theta)
    J = _jacobian(fun_final, theta)
    dof = r.size - theta.size - N_PARTS * len(segs)
    s2 = float(r @ r) / dof
    JTJ = J.T @ J
    cond = np.linalg.cond(JTJ)
    if not (np.isfinite(cond) and cond < 1e14):
        raise IdentificationError(
            f"{what}: K and L are not identifiable from the data (condition number of "
            f"J^T J {cond:.3g})"
        )
    cov = np.linalg.inv(JTJ) * s2
    residuals = []
    for S, s in zip(sims, segs, strict=True):
        R = S - s.Y
        off = np.nanmean(R, axis=1, keepdims=True)
        residuals.append(np.where(s.mask, R - off, np.nan))
    return _Fit(
        theta,
        cov,
        sigma,
        residuals,
        sims,
        nfev + 2 * theta.size,
        res.success,
        res.message,
        inadequate,
    )


def _fallback_start(rec: Recording, seg: Segmentation, m: np.ndarray) -> MuscleParameters:
    """Eq. 3 on the first step and L = K tau (63 % rise time of x0)."""
    from .paper import eq3_stiffness

    X = reference_markers(rec, seg)
    step = seg.steps[0]
    before = np.nanmean(X[:, slice(*seg.reference_window)], axis=1)
    after = np.nanmean(X[:, step.steady], axis=1)
    K = np.abs(eq3_stiffness(step.load_after - step.load_before, after - before))
    x0 = X[0, step.start : step.stop]
    frac = (x0 - before[0]) / (after[0] - before[0])
    k = int(np.argmax(np.nan_to_num(frac) >= 1 - np.exp(-1)))
    tau = max(k, 1) * (rec.t[1] - rec.t[0])
    return MuscleParameters(K, K * tau, m)


@dataclass
class GreyboxResult:
    """Result of the grey-box fit.

    Attributes
    ----------
    params : MuscleParameters
        Pooled estimate (whole protocol), with the given masses.
    K_se, L_se : numpy.ndarray
        Standard errors of the pooled K (N/m) and L (N s/m).
    covariance : numpy.ndarray
        Covariance of ``(log K, log L)``, 10 x 10.
    noise_sd : numpy.ndarray
        Estimated marker noise standard deviations, m (one per marker).
    residuals : numpy.ndarray
        Fit residuals (simulated - measured, offsets removed), (5, N) in m; NaN = missing.
    simulated : numpy.ndarray
        Simulated markers of the pooled fit, (5, N) in m (from the unloaded state).
    pooled : Estimate
        The pooled row.
    works, steps : list of Estimate
        Per kind of work and per step (length range), if requested.
    start : MuscleParameters
        Starting values of the pooled fit.
    nfev : int
        Model simulations of the pooled fit.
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
    segmentation: Segmentation

    method = "greybox"

    def to_pandas(self):  # noqa: ANN201
        """Pooled, per-work and per-step rows as a DataFrame (SI units)."""
        return estimates_frame([self.pooled, *self.works, *self.steps])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``K``, ``L``, ``m``, ``K_se``, ``L_se``, ``noise_sd`` and the tables (SI)."""
        out = self.params.to_dict()
        out.update(
            method="greybox",
            K_se=[float(v) for v in self.K_se],
            L_se=[float(v) for v in self.L_se],
            noise_sd=[float(v) for v in self.noise_sd],
            per_step=estimates_to_json(self.steps),
            per_work=estimates_to_json(self.works),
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


def _estimate(label: str, work: str, steps: tuple, el: tuple, fit: _Fit, note: str) -> Estimate:
    K, L = np.exp(fit.theta[:N_PARTS]), np.exp(fit.theta[N_PARTS:])
    se = np.sqrt(np.diag(fit.cov))
    if fit.inadequate:
        note = f"{note}; {fit.inadequate}" if note else fit.inadequate
    return Estimate(
        label,
        work,
        steps,
        el,
        K,
        L,
        K * se[:N_PARTS],
        L * se[N_PARTS:],
        valid=True,
        note=note,
        info={"nfev": fit.nfev},
    )


def greybox_identify(
    recording: Recording | Any,
    masses: object = None,
    *,
    start: MuscleParameters | Muscle | Literal["paper", "quick"] = "paper",
    segmentation: Segmentation | None = None,
    per: Iterable[Literal["work", "step"]] = (),
    noise_model: NoiseModel = "per-marker",
    max_nfev: int = 200,
) -> GreyboxResult:
    """Fit K and L to the raw markers by maximum-likelihood output error.

    Parameters
    ----------
    recording : Recording, mapping of str to array_like, or pandas.DataFrame
        Markers ``x0..x4`` (m, NaN = missing) and ``P_ext`` (N, complete), with ``t`` (s).
    masses : array_like of 5, MuscleParameters or Muscle, optional
        Masses m0..m4 in kg; taken from ``start`` when not given.
    start : MuscleParameters, Muscle or {"paper", "quick"}
        Starting values (and masses, if ``masses`` is not given). ``"paper"``: the paper's
        estimates on the same data (:func:`paper_identify`; this estimates the marker
        derivatives first unless the recording has them, which can take longer than the
        fit); ``"quick"``: eq. 3 on the first step with ``L = K tau`` from the rise time of
        ``x0``. The paper's method falls back to ``"quick"`` when it cannot run.
    segmentation : Segmentation, optional
        Steps for the per-work and per-step fits and for the starting values.
    per : iterable of {"work", "step"}
        Also fit separate coefficients per kind of work and/or per step (length range).
    noise_model : {"per-marker", "common"}
        One noise level per marker (estimated) or one for all; the estimates are
        :attr:`GreyboxResult.noise_sd`.
    max_nfev : int
        Limit of model simulations per least-squares pass.

    Returns
    -------
    GreyboxResult

    Warns
    -----
    IdentificationWarning
        If a fit did not converge, stopped at its search bound, or left residuals far
        above the noise level of the markers (see the module docstring).

    Raises
    ------
    IdentificationError
        Missing masses, no steps, or unidentifiable coefficients.
    """
    recording = as_recording(recording)
    if isinstance(start, str):
        check_choice(start, "start", ("paper", "quick"))
    elif isinstance(start, (Muscle, MuscleParameters)):
        start = as_muscle(start, "start").params
    else:
        raise TypeError(
            f"start must be MuscleParameters, a Muscle, 'paper' or 'quick', got {start!r}"
        )
    if masses is None and isinstance(start, MuscleParameters):
        masses = start
    m = resolve_masses(masses)
    check_choice(noise_model, "noise_model", ("per-marker", "common"))
    per = tuple(per)
    for p in per:
        check_choice(p, "per", ("work", "step"))
    t, dt = check_time_grid(recording.t, "recording.t")
    seg = segment_recording(recording) if segmentation is None else segmentation
    start, by_work = _starting_values(recording, seg, m, start)
    with single_thread_blas():
        return _greybox(recording, m, start, by_work, seg, per, noise_model, max_nfev, t, dt)


def _starting_values(
    recording: Recording, seg: Segmentation, m: np.ndarray, start: MuscleParameters | str
) -> tuple[MuscleParameters, dict]:
    """Pooled starting values and, from the paper's method, those per kind of work."""
    if start == "quick":
        start, by_work = _fallback_start(recording, seg, m), {}
    elif start == "paper":
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", IdentificationWarning)
                paper = paper_identify(recording, m, segmentation=seg)
            start = paper.params
            by_work = {e.work: e for e in paper.works}
        except IdentificationError:
            start = _fallback_start(recording, seg, m)
            by_work = {}
    else:
        start = MuscleParameters(start.K, start.L, m)
        by_work = {}
    return start, by_work


def _greybox(
    recording: Recording,
    m: np.ndarray,
    start: MuscleParameters,
    by_work: dict,
    seg: Segmentation,
    per: tuple,
    noise: str,
    max_nfev: int,
    t: np.ndarray,
    dt: float,
) -> GreyboxResult:
    P = recording["P_ext"]
    Y = recording.markers
    fit = _fit([_Segment(P[None, :], Y, float(P[0]))], m, dt, start, noise, max_nfev, "pooled fit")
    X = reference_markers(recording, seg)
    el_all = [float(-np.nanmean(X[0, s.steady])) for s in seg.steps]
    pooled = _estimate(
        "all",
        "both",
        tuple(s.number for s in seg.steps),
        (0.0, max(el_all)),
        fit,
        "whole protocol",
    )
    params = MuscleParameters(pooled.K, pooled.L, m)

    def step_segment(s) -> _Segment:
        return _Segment((P[s.start : s.stop] - s.load_before)[None, :], Y[:, s.start : s.stop], 0.0)

    def elong(s) -> tuple[float, float]:
        before = np.nanmean(X[0, seg.previous_window(s)])
        return (float(-before), float(-np.nanmean(X[0, s.steady])))

    per_fits: list[tuple[str, _Fit]] = []
    works: list[Estimate] = []
    if "work" in per:
        for work in ("lengthening", "shortening"):
            group = [s for s in seg.steps if s.work == work]
            if not group:
                continue
            st = by_work.get(work)
            st = start if st is None else MuscleParameters(st.K, st.L, m)
            f = _fit([step_segment(s) for s in group], m, dt, st, noise, max_nfev, f"{work} fit")
            per_fits.append((f"{work} fit", f))
            ranges = [v for s in group for v in elong(s)]
            el = (min(ranges), max(ranges)) if work == "lengthening" else (max(ranges), min(ranges))
            works.append(
                _estimate(work, work, tuple(s.number for s in group), el, f, f"{len(group)} steps")
            )
    steps: list[Estimate] = []
    if "step" in per:
        fitted = {w.work: MuscleParameters(w.K, w.L, m) for w in works}
        for s in seg.steps:
            st = fitted.get(s.work) or (
                MuscleParameters(by_work[s.work].K, by_work[s.work].L, m)
                if s.work in by_work
                else start
            )
            f = _fit([step_segment(s)], m, dt, st, noise, max_nfev, f"step {s.number} fit")
            per_fits.append((f"step {s.number} fit", f))
            steps.append(_estimate(f"step {s.number}", s.work, (s.number,), elong(s), f, ""))
    for what, f in per_fits:
        if f.inadequate:
            _warn_inadequate(what, f.inadequate)
    # A pooled fit that misses the data while the separate fits per kind of work or per
    # step describe them is the expected compromise (its row says so), not a failure.
    if fit.inadequate and not (per_fits and not any(f.inadequate for _, f in per_fits)):
        _warn_inadequate("pooled fit", fit.inadequate, pooled="work" not in per)
    return GreyboxResult(
        params,
        pooled.K_se,
        pooled.L_se,
        fit.cov,
        fit.sigma,
        fit.residuals[0],
        fit.simulated[0],
        t,
        pooled,
        works,
        steps,
        start,
        fit.nfev,
        seg,
    )

"""Automatic choice of the nuisance terms of the pooled fit, by an information criterion.

The candidates are every combination of the allowed inter-sample holds (zero- or
first-order), initial states (rest, equilibrium under the first load, free), drift
models (none, linear) and load signals (as recorded or, when the load is noisy, its
plateau-smoothed version, :mod:`myochain.identification.loads`). Their number of
parameters differs, so they are compared by the Bayesian information criterion
``BIC = -2 log-likelihood + p log n`` (Schwarz 1978), with the marker noise levels those
of the most general model: a term enters only if it improves the likelihood by more than
``log n / 2`` per coefficient (about 5.6 for 10^4 samples), far beyond chance.

1. **Global start.** The most general model (free initial state, linear drift,
   zero-order hold, load as recorded) is fitted from every starting value: the massless
   series chain of :mod:`myochain.identification.start`, the user's parameters if any,
   and two starts with every damping five times larger and smaller. The best optimum is
   kept; how far the others ended from it is reported.
2. **Screening.** At that optimum each candidate's residuals and Jacobian are computed from
   the same simulations, and its optimum cost predicted by one Gauss-Newton step.
3. **Refinement.** The candidate of smallest predicted BIC, and any within 10 of it (or
   of the best BIC fitted so far, when a prediction proved optimistic; four at most), are
   fitted in full; the smallest BIC wins.
4. **Nuisance terms at the chosen hold.** When the winner has another hold (or load) than
   the global start, the nuisance models were screened at an optimum of the wrong hold,
   where the misfit makes a drift or a free initial state look needed (a load linear
   between samples at 250 Hz fitted with a held one), and the other holds screened only
   the nuisance models promising there. So the nuisance models of the winner's hold and
   load are screened again at its optimum, and those within 10 of its BIC refined.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..parameters import N_PARTS, MuscleParameters
from .nuisance import Nuisance
from .outputerror import (
    FitOutcome,
    OutputErrorProblem,
    Window,
    gauss_newton_prediction,
    theta_of,
)
from .response import InputRecord

__all__ = [
    "Candidate",
    "StartOutcome",
    "PooledFit",
    "fit_pooled",
    "residual_sd",
    "dispersed_starts",
]

#: Candidates whose predicted BIC is within this of the best are refined too.
_BIC_MARGIN = 10.0
#: Factor of the dispersed starts on the damping coefficients.
_DISPERSION = 5.0


@dataclass
class Candidate:
    """One nuisance model of the pooled fit.

    Attributes
    ----------
    hold : str
        ``"zoh"`` or ``"foh"``.
    nuisance : Nuisance
        Initial state and drift.
    load : str
        ``"recorded"`` or ``"smoothed"``.
    cost : float
        Weighted sum of squared residuals at its optimum (or predicted).
    n_params : int
        Coefficients: 10 of K, L plus the nuisance ones.
    bic : float
        Bayesian information criterion (relative; smaller is better).
    refined : bool
        Whether the cost is that of a full fit (else one Gauss-Newton step).
    """

    hold: str
    nuisance: Nuisance
    load: str
    cost: float
    n_params: int
    bic: float
    refined: bool = False

    def describe(self) -> dict:
        """JSON-ready description."""
        return {
            "hold": self.hold,
            "initial_state": self.nuisance.initial_state,
            "drift": self.nuisance.drift,
            "load": self.load,
            "n_params": self.n_params,
            "bic": float(self.bic),
            "refined": self.refined,
        }


@dataclass
class StartOutcome:
    """Where a starting value led.

    Attributes
    ----------
    label : str
        ``"series chain"``, ``"given"``, ``"damping x5"``, ``"damping /5"``.
    start : MuscleParameters
        The starting values.
    theta : numpy.ndarray
        The optimum reached (log K, log L).
    cost : float
        Its weighted cost.
    stage : {"global", "final"}
        The problem it was fitted on: the most general model of the global start, or the
        chosen model (the dispersed starts); costs compare only within one stage.
    """

    label: str
    start: MuscleParameters
    theta: np.ndarray
    cost: float
    stage: str = "global"


@dataclass
class PooledFit:
    """The chosen pooled fit.

    Attributes
    ----------
    problem : OutputErrorProblem
        The problem of the chosen candidate (its weights are the final noise levels).
    outcome : FitOutcome
        The fit.
    chosen : Candidate
        The chosen candidate.
    candidates : list of Candidate
        All candidates, best first.
    starts : list of StartOutcome
        The global start.
    """

    problem: OutputErrorProblem
    outcome: FitOutcome
    chosen: Candidate
    candidates: list[Candidate]
    starts: list[StartOutcome] = field(default_factory=list)


def residual_sd(problem: OutputErrorProblem, outcome: FitOutcome) -> np.ndarray:
    """Unweighted residual standard deviation of each marker of a fit.

    Parameters
    ----------
    problem : OutputErrorProblem
        The problem fitted (its weights).
    outcome : FitOutcome
        The fit.

    Returns
    -------
    numpy.ndarray, shape (5,)
        Residual sd per marker, m.
    """
    out = np.zeros(N_PARTS)
    for pr in outcome.evaluation.projections:
        out += np.sum((pr.residual * problem.sigma[:, None]) ** 2, axis=1)
    n = problem.mask.sum(axis=1)
    return np.sqrt(out / np.maximum(n, 1))


#: Most candidates fitted in full.
_MAX_REFINED = 4


def fit_pooled(
    t: np.ndarray,
    Y: np.ndarray,
    loads: dict[str, InputRecord],
    masses: np.ndarray,
    sigma0: np.ndarray,
    starts: list[tuple[str, MuscleParameters]],
    *,
    holds: tuple[str, ...] = ("zoh", "foh"),
    initial_states: tuple[str, ...] = ("rest", "equilibrium", "free"),
    drifts: tuple[str, ...] = ("none", "linear"),
    max_iter: int = 30,
) -> PooledFit:
    """Global start, screening and refinement of the module docstring.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times, s.
    Y : numpy.ndarray, shape (5, N)
        Markers, m (NaN = missing).
    loads : dict of str to InputRecord
        The load signals to choose from (``"recorded"`` first).
    masses : numpy.ndarray, shape (5,)
        Masses, kg.
    sigma0 : numpy.ndarray, shape (5,)
        Marker noise levels for the weights of the global start, m.
    starts : list of (str, MuscleParameters)
        Labelled starting values (the first is the reference).
    holds, initial_states, drifts : tuple of str
        The choices allowed (one value fixes it).
    max_iter : int
        Limit of Jacobian evaluations per fit.

    Returns
    -------
    PooledFit
    """
    if not starts:
        raise ValueError("fit_pooled needs at least one starting value")
    n_obs = int(np.isfinite(Y).sum())
    log_n = float(np.log(n_obs))
    general = Nuisance(
        "free" if "free" in initial_states else initial_states[0],
        "linear" if "linear" in drifts else drifts[0],
    )
    load0 = next(iter(loads))

    def problem(hold: str, load: str, sigma: np.ndarray, nu: Nuisance) -> OutputErrorProblem:
        return OutputErrorProblem(t, Y, loads[load], masses, sigma, [Window(0, t.size, nu)], hold)

    # 1. global start on the most general model
    base = problem(holds[0], load0, sigma0, general)
    outcomes: list[StartOutcome] = []
    best: FitOutcome | None = None
    for label, start in starts:
        fit = base.fit(theta_of(start), max_iter=max_iter)
        outcomes.append(StartOutcome(label, start, fit.theta, fit.evaluation.cost))
        if best is None or fit.evaluation.cost < best.evaluation.cost:
            best = fit
    sigma = np.maximum(residual_sd(base, best), 1e-3 * sigma0)
    # 2. screening: the nuisance models under the first hold, then the other holds and
    # loads for the promising ones
    nus = [Nuisance(i, d) for i in initial_states for d in drifts]
    candidates: list[Candidate] = []
    steps: dict[int, np.ndarray] = {}

    def screen(hold: str, load: str, models: list[Nuisance]) -> None:
        pb = problem(hold, load, sigma, general)
        for nu, (ev, J) in zip(models, pb.screen(best.theta, models), strict=True):
            cost, step = gauss_newton_prediction(ev.vector, J)
            n_params = 2 * N_PARTS + ev.n_nuisance
            c = Candidate(hold, nu, load, cost, n_params, cost + n_params * log_n)
            steps[id(c)] = best.theta + step
            candidates.append(c)

    screen(holds[0], load0, nus)
    top = min(c.bic for c in candidates)
    promising = [c.nuisance for c in candidates if c.bic <= top + _BIC_MARGIN]
    for hold in holds:
        for load in loads:
            if (hold, load) != (holds[0], load0):
                screen(hold, load, promising)
    candidates.sort(key=lambda c: c.bic)
    # 3. refinement
    top = candidates[0].bic
    refined: list[tuple[Candidate, OutputErrorProblem, FitOutcome]] = []
    best_refined = -np.inf
    for c in candidates:
        # a prediction that proved optimistic lets the next candidates in, up to a few
        if refined and (
            c.bic > max(top, best_refined) + _BIC_MARGIN or len(refined) >= _MAX_REFINED
        ):
            break
        pb = problem(c.hold, c.load, sigma, c.nuisance)
        fit = pb.fit(steps[id(c)], max_iter=max_iter, bounds_around=best.theta)
        c.cost = fit.evaluation.cost
        c.n_params = 2 * N_PARTS + fit.evaluation.n_nuisance
        c.bic = c.cost + c.n_params * log_n
        c.refined = True
        refined.append((c, pb, fit))
        best_refined = min(x[0].bic for x in refined)
    chosen, pb, fit = min(refined, key=lambda x: x[0].bic)
    if (chosen.hold, chosen.load) != (holds[0], load0) and len(nus) > 1:
        # 4. the nuisance terms again, at the chosen hold's (or load's) own optimum
        rivals = []
        pb_g = problem(chosen.hold, chosen.load, sigma, general)
        known = {(x.hold, x.nuisance, x.load): x for x in candidates}
        for nu, (ev, J) in zip(nus, pb_g.screen(fit.theta, nus), strict=True):
            c = known.get((chosen.hold, nu, chosen.load))
            if c is None:
                c = Candidate(chosen.hold, nu, chosen.load, np.inf, 0, np.inf)
                candidates.append(c)
            if c.refined:
                continue
            cost, step = gauss_newton_prediction(ev.vector, J)
            c.cost, c.n_params = cost, 2 * N_PARTS + ev.n_nuisance
            c.bic = c.cost + c.n_params * log_n
            if c.bic <= chosen.bic + _BIC_MARGIN:
                rivals.append((c, fit.theta + step))
        for c, theta in rivals:
            pb_c = problem(c.hold, c.load, sigma, c.nuisance)
            f = pb_c.fit(theta, max_iter=max_iter, bounds_around=best.theta)
            c.cost = f.evaluation.cost
            c.n_params = 2 * N_PARTS + f.evaluation.n_nuisance
            c.bic = c.cost + c.n_params * log_n
            c.refined = True
            refined.append((c, pb_c, f))
        chosen, pb, fit = min(refined, key=lambda x: x[0].bic)
    candidates.sort(key=lambda c: c.bic)
    return PooledFit(pb, fit, chosen, candidates, outcomes)


def dispersed_starts(start: MuscleParameters) -> list[tuple[str, MuscleParameters]]:
    """The two dispersed starts: every damping coefficient 5 times larger and smaller.

    Parameters
    ----------
    start : MuscleParameters
        The reference start.

    Returns
    -------
    list of (str, MuscleParameters)
    """
    return [
        (f"damping x{_DISPERSION:g}", start.replace(L=start.L * _DISPERSION)),
        (f"damping /{_DISPERSION:g}", start.replace(L=start.L / _DISPERSION)),
    ]

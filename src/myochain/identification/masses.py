"""Do the markers contradict the given masses? A likelihood-ratio test of a common scale.

The masses are given (from imaging) and the fit of K and L takes them as they are. A
common scale ``s`` of the five masses is the one direction in which a user's masses are
likely to be wrong (a unit, a density, a segment length), so it is tested as one extra
parameter: the *null* model is the pooled fit (masses as given, nuisance terms chosen by
the information criterion), the *alternative* scales the masses by ``s`` and refits
``log K, log L, log s``, and the statistic is the likelihood ratio
``LR = (cost_null - cost_alt) / s2`` (``s2`` the residual variance of the null fit per
weighted sample, about 1), chi-square with one degree of freedom under the null.

**Every hold.** A common mass scale and the load's behaviour between samples are nearly
confounded: both set the timing of the response in the first milliseconds after a load
step (a first-order hold applies each change half a sample earlier on average, heavier
masses delay the response). Masses twice too large make the information criterion prefer
a first-order hold on a recording whose load is held, and under that hold the masses look
right. So the alternative is fitted under each hold allowed (the one chosen and, unless
the hold was fixed, the other), and the best of them is compared with the null; the level
is shared among them (Bonferroni).

**Cost.** The alternative's optimum is approached by at most two Gauss-Newton steps in
``(log K, log L, log s)`` from the pooled optimum, with the K and L columns of the pooled
fit's Jacobian kept and the mass column recomputed at each point (one simulation for it,
one for the residual at the point reached). A step that does not lower the cost is tried
with K and L kept, then halved; no step changes the masses by more than a factor 4. The
costs of the points reached are exact, so the statistic is a lower bound of the
likelihood ratio and the test keeps its level whatever the accuracy of the steps. About
nine simulations in all (0.2 s on 20 s of markers at 1 kHz).

**Contradicted** when the test rejects at its level and the scale reached differs from 1
by at least :data:`~myochain.identification.diagnostics.MIN_MASS_CHANGE`.

**Not determined.** When the recording cannot tell the masses apart the check says so
rather than accept them: (a) masses :data:`MASS_FACTOR` times wrong would be found with a
probability below :data:`POWER` (the standard error of ``log s``, from the mass column
projected off the K and L columns, above ``log 2 / (z + z_power)``, 0.15 at the level
1e-3); or (b) the criterion chose the first-order hold, and a held load with masses at
least :data:`CONFOUNDED_FACTOR` times other than the given ones fits the markers within
the test's critical value of the fit as given. The held load is the reference: a
first-order hold is taken as the load's behaviour when the markers need it whatever the
masses (at 250 Hz or below no mass scale makes a held load fit a load linear between
samples), not when it only makes the given masses fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.stats

from ..errors import MyochainError
from ..parameters import N_PARTS
from .diagnostics import MIN_MASS_CHANGE
from .outputerror import Evaluation, FitOutcome, OutputErrorProblem

__all__ = ["MassCheck", "mass_check", "MASS_FACTOR", "POWER", "CONFOUNDED_FACTOR"]

#: The factor of the masses the test must be able to see: a recording on which masses this
#: many times wrong would be found with probability below :data:`POWER` does not
#: determine them.
MASS_FACTOR = 2.0
#: The probability of finding masses :data:`MASS_FACTOR` times wrong below which the
#: recording does not determine the masses.
POWER = 0.9
#: Masses this many times other than the given ones fitting about as well with a held
#: load make the masses undetermined (module docstring, (b)).
CONFOUNDED_FACTOR = 1.5
#: Gauss-Newton steps towards the alternative's optimum, per hold.
_STEPS = 2
#: Halvings of a step that does not lower the cost.
_HALVINGS = 2
#: Largest change of log s in one step (a factor 4), and of log K, log L.
_MAX_STEP = float(np.log(4.0))


@dataclass(frozen=True)
class MassCheck:
    """The likelihood-ratio test of a common scale of the given masses.

    Attributes
    ----------
    scale : float
        Common scale of the given masses at the best alternative reached (1 = as given).
    hold : str
        The hold of that alternative.
    statistic : float
        Likelihood ratio ``(cost_null - cost_alt) / s2`` (a lower bound, module docstring).
    p_value : float
        Its chi-square (1 degree of freedom) tail probability, times the holds tried.
    level : float
        The level of the test.
    critical : float
        The statistic's critical value at the level (shared among the holds).
    se_log_scale : float
        Standard error of ``log s`` under the hold chosen.
    interval : tuple of float
        The interval of the scale at the test's level under the hold chosen (Wald).
    per_hold : dict
        Per hold tried: the scale reached and its statistic.
    contradicted : bool
        The data contradict the given masses.
    undetermined : bool
        The data do not determine the masses (module docstring).
    confounded_with_hold : bool
        Undetermined because a held load fits other masses as well (module docstring).
    """

    scale: float
    hold: str
    statistic: float
    p_value: float
    level: float
    critical: float
    se_log_scale: float
    interval: tuple[float, float]
    per_hold: dict[str, dict[str, float]]
    contradicted: bool
    undetermined: bool
    confounded_with_hold: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready figures of the test."""
        out = {
            k: getattr(self, k)
            for k in (
                "scale", "hold", "statistic", "p_value", "level", "critical", "se_log_scale",
                "per_hold", "contradicted", "undetermined", "confounded_with_hold",
            )
        }  # fmt: skip
        out["interval"] = list(self.interval)
        if not np.isfinite(self.se_log_scale):  # no information on the masses at all
            out["se_log_scale"] = None
        return out


def _residual(problem: OutputErrorProblem, theta: np.ndarray) -> Evaluation | None:
    """The residuals at ``theta``, None where the model cannot be simulated."""
    try:
        return problem.residual(theta)
    except MyochainError:  # masses so far out that the discretisation overflows
        return None


def _toward_optimum(
    problem: OutputErrorProblem, J_KL: np.ndarray, theta: np.ndarray, ev: Evaluation,
    column: np.ndarray | None = None,
) -> tuple[np.ndarray, Evaluation]:  # fmt: skip
    """Gauss-Newton steps in ``(log K, log L, log s)`` (module docstring): the point
    reached and its evaluation. ``column`` is the mass column at ``theta`` if known."""
    p = 2 * N_PARTS
    for k in range(_STEPS):
        j = problem.jacobian(theta, ev, columns=[p])[:, 0] if column is None or k else column
        A = np.column_stack([J_KL, j])
        d = np.sqrt(np.maximum(np.sum(A * A, axis=0), np.finfo(float).tiny))
        joint = -np.linalg.lstsq(A / d, ev.vector, rcond=1e-12)[0] / d
        joint *= min(1.0, _MAX_STEP / max(float(np.max(np.abs(joint))), np.finfo(float).tiny))
        # the same change of the masses with K and L kept: the joint step's compensation
        # by K and L fails first when the mass column is nearly in their span
        alone = np.zeros_like(joint)
        alone[p] = joint[p]
        for step in [f * x for f in 0.5 ** np.arange(_HALVINGS + 1) for x in (joint, alone)]:
            trial = _residual(problem, theta + step)
            if trial is not None and trial.cost < ev.cost:
                theta, ev = theta + step, trial
                break
        else:
            break
    return theta, ev


def mass_check(
    problem: OutputErrorProblem,
    fit: FitOutcome,
    s2: float,
    holds: tuple[str, ...],
    level: float,
    hold_chosen: bool = True,
) -> MassCheck:
    """Likelihood-ratio test of a common scale of the given masses (module docstring).

    Parameters
    ----------
    problem : OutputErrorProblem
        The pooled problem (the masses as given, the hold chosen).
    fit : FitOutcome
        Its optimum (``theta`` = log K, log L).
    s2 : float
        Residual variance of the fit per weighted sample (dimensionless).
    holds : tuple of str
        The holds allowed (``("zoh", "foh")``, or the one fixed).
    level : float
        Level of the test.
    hold_chosen : bool
        Whether the hold was chosen by the criterion (else given).

    Returns
    -------
    MassCheck
    """
    p = 2 * N_PARTS
    theta0 = np.append(fit.theta[:p], 0.0)
    J_KL = fit.jacobian[:, :p]
    base = fit.evaluation
    null = base.cost
    tried = [problem.hold] + [h for h in holds if h != problem.hold]
    per_hold: dict[str, dict[str, float]] = {}
    best_cost, best_log_s, best_hold = np.inf, 0.0, problem.hold
    # the mass column at the optimum: the first step's direction and the standard error
    j = problem.jacobian(theta0, base, columns=[p])[:, 0]
    jp = j - J_KL @ np.linalg.lstsq(J_KL, j, rcond=1e-12)[0]
    info = float(jp @ jp)
    se = float(np.sqrt(s2 / info)) if info > 0 else float("inf")
    for h in tried:
        if h == problem.hold:
            pb, ev, col = problem, base, j
        else:
            pb = OutputErrorProblem(
                problem.t, problem.Y, problem.inputs, problem.masses, problem.sigma,
                problem.windows, h,
            )  # fmt: skip
            ev, col = _residual(pb, theta0), None
            if ev is None:
                continue
        theta, ev = _toward_optimum(pb, J_KL, theta0, ev, col)
        per_hold[h] = {
            "scale": float(np.exp(theta[p])),
            "statistic": float((null - ev.cost) / s2),
        }
        if ev.cost < best_cost:
            best_cost, best_log_s, best_hold = ev.cost, float(theta[p]), h
    stat = max((null - best_cost) / s2, 0.0)
    n = len(tried)
    p_value = min(1.0, float(scipy.stats.chi2.sf(stat, 1)) * n)
    critical = float(scipy.stats.chi2.isf(level / n, 1))
    z = float(scipy.stats.norm.isf(level / 2.0))
    contradicted = p_value < level and abs(best_log_s) >= MIN_MASS_CHANGE
    # a factor MASS_FACTOR is found with probability POWER when it lies z + z_power
    # standard errors from 1 (normal approximation of the Wald statistic)
    wide = se * (z + float(scipy.stats.norm.isf(1.0 - POWER))) > np.log(MASS_FACTOR)
    held = per_hold.get("zoh")
    confounded = (
        hold_chosen
        and problem.hold == "foh"
        and held is not None
        and abs(np.log(held["scale"])) >= np.log(CONFOUNDED_FACTOR)
        and held["statistic"] > -critical
    )
    centre = np.log(per_hold[problem.hold]["scale"])
    return MassCheck(
        scale=float(np.exp(best_log_s)),
        hold=best_hold,
        statistic=float(stat),
        p_value=p_value,
        level=level,
        critical=critical,
        se_log_scale=se,
        interval=tuple(
            float(v) for v in np.exp(np.clip(centre + np.array([-z, z]) * se, -700, 700))
        ),
        per_hold=per_hold,
        contradicted=bool(contradicted),
        undetermined=bool(not contradicted and (wide or confounded)),
        confounded_with_hold=bool(not contradicted and confounded),
    )

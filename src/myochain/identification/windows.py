"""Fits per kind of work and per step, and their consistency with each other.

The coefficients of a length range or of one kind of work come from the steps concerned:
each step is a window from the last sample before its onset to the next onset, with its
own marker offsets, the drift of the pooled fit removed, and as initial state the
equilibrium under the load before the step plus what the pooled fit says is left of the
earlier transients at that instant (so that a step that begins before the previous one
has settled is still described). These are incremental (tangent) coefficients of the
length range, as in the paper's table. The windows use the load signal the pooled fit
chose and start from its estimates; the identification gives them its hold and drift,
or, when the pooled fit does not describe the markers (its choices may then absorb the
misfit), the raw markers and the better of the allowed holds.

Consistency: the lengthening and shortening fits are compared by a Wald test,
``(theta_w - theta_s)^T (V_w + V_s)^-1 (theta_w - theta_s)``, chi-square with 10 degrees of
freedom when the kinds of work share their coefficients; the per-step fits by Cochran's
heterogeneity statistic of each coefficient,
``Q = sum_i (theta_i - theta_bar)^2 / v_i`` (``theta_bar`` the precision-weighted mean),
chi-square with ``n_steps - 1`` degrees of freedom when the steps share it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.stats

from ..errors import IdentificationError
from ..parameters import N_PARTS
from ..recursion import BlockPropagator
from .nuisance import Nuisance
from .outputerror import FitOutcome, OutputErrorProblem, Window, params_of
from .response import InputRecord, static_state
from .segmentation import Step

__all__ = ["WindowFit", "fit_windows", "work_consistency", "step_heterogeneity", "model_states"]

#: Iterations of each per-work or per-step fit (they start at the pooled optimum).
_MAX_ITER = 15


@dataclass
class WindowFit:
    """The fit of one group of steps.

    Attributes
    ----------
    label : str
        ``"lengthening"``, ``"shortening"`` or ``"step N"``.
    steps : list of Step
        The steps fitted.
    outcome : FitOutcome
        The fit.
    covariance : numpy.ndarray, shape (10, 10)
        Covariance of ``log K, log L``.
    inadequate : bool
        Whether its residuals are far above the noise level.
    """

    label: str
    steps: list[Step]
    outcome: FitOutcome
    covariance: np.ndarray
    inadequate: bool = False


def model_states(
    theta: np.ndarray, masses: np.ndarray, inputs: InputRecord, hold: str, x_init: np.ndarray
) -> BlockPropagator:
    """States of the pooled model over the record, (10, N), from ``x_init``.

    Parameters
    ----------
    theta : numpy.ndarray
        ``log K, log L`` of the pooled fit.
    masses : numpy.ndarray, shape (5,)
        Masses, kg.
    inputs : InputRecord
        The load of the pooled fit.
    hold : {"zoh", "foh"}
        Its hold.
    x_init : numpy.ndarray, shape (10,)
        Initial state, m and m/s.

    Returns
    -------
    numpy.ndarray, shape (10, N)
    """
    from ..discretization import discretize
    from ..model import Muscle

    mu = Muscle(params_of(theta, masses))
    prop = BlockPropagator(discretize(mu.A, mu.B @ inputs.T, inputs.dt, hold))
    return prop.run(x_init, inputs.U)


def fit_windows(
    groups: list[tuple[str, list[Step]]],
    t: np.ndarray,
    Y: np.ndarray,
    inputs: InputRecord,
    masses: np.ndarray,
    sigma: np.ndarray,
    hold: str,
    theta: np.ndarray,
    states: np.ndarray,
    covariance: callable,
) -> list[WindowFit]:
    """Fit each group of steps from the pooled optimum (module docstring).

    Parameters
    ----------
    groups : list of (str, list of Step)
        Label and steps of each fit.
    t : numpy.ndarray, shape (N,)
        Sample times, s.
    Y : numpy.ndarray, shape (5, N)
        Markers with the pooled drift removed, m.
    inputs : InputRecord
        The load of the pooled fit.
    masses : numpy.ndarray, shape (5,)
        Masses, kg.
    sigma : numpy.ndarray, shape (5,)
        Noise levels (weights), m.
    hold : {"zoh", "foh"}
        The pooled fit's hold.
    theta : numpy.ndarray
        The pooled optimum (start of every fit).
    states : numpy.ndarray, shape (10, N)
        States of the pooled model.
    covariance : callable
        ``covariance(problem, outcome) -> (cov, inadequate)``: the covariance of a fit's
        ``theta`` and whether its residuals are far above the noise level.

    Returns
    -------
    fits : list of WindowFit
        The fits whose coefficients the window determines.
    skipped : list of str
        Labels of the groups whose steps alone do not determine all ten coefficients.
    """
    from ..model import Muscle

    pooled = Muscle(params_of(theta, masses))
    S = static_state(pooled, inputs.T)
    out, skipped = [], []
    for label, steps in groups:
        windows = []
        for s in steps:
            a = max(s.start - 1, 0)
            deviation = states[:, a] - S @ inputs.U[:, a]
            windows.append(Window(a, s.stop, Nuisance("equilibrium", "none"), deviation))
        problem = OutputErrorProblem(t, Y, inputs, masses, sigma, windows, hold)
        fit = problem.fit(theta, max_iter=_MAX_ITER)
        try:
            cov, inadequate = covariance(problem, fit)
        except IdentificationError:
            skipped.append(label)  # these steps alone do not determine all ten
            continue
        out.append(WindowFit(label, steps, fit, cov, inadequate))
    return out, skipped


def work_consistency(lengthening: WindowFit, shortening: WindowFit) -> dict:
    """Wald test of equal coefficients for the two kinds of work (module docstring).

    Parameters
    ----------
    lengthening, shortening : WindowFit
        The per-work fits.

    Returns
    -------
    dict
        ``statistic``, ``dof``, ``p_value``.
    """
    d = lengthening.outcome.theta[: 2 * N_PARTS] - shortening.outcome.theta[: 2 * N_PARTS]
    V = lengthening.covariance + shortening.covariance
    stat = float(d @ np.linalg.lstsq(V, d, rcond=1e-12)[0])
    dof = 2 * N_PARTS
    return {"statistic": stat, "dof": dof, "p_value": float(scipy.stats.chi2.sf(stat, dof))}


def step_heterogeneity(fits: list[WindowFit]) -> dict:
    """Cochran's heterogeneity statistic of each coefficient over the steps.

    Parameters
    ----------
    fits : list of WindowFit
        The per-step fits (two or more).

    Returns
    -------
    dict
        ``statistic`` and ``p_value`` per coefficient (``K0..K4, L0..L4``), ``dof``.
    """
    th = np.array([f.outcome.theta[: 2 * N_PARTS] for f in fits])
    v = np.array([np.diag(f.covariance)[: 2 * N_PARTS] for f in fits])
    v = np.where(v > 0, v, np.inf)
    w = 1.0 / v
    mean = np.sum(w * th, axis=0) / np.sum(w, axis=0)
    Q = np.sum(w * (th - mean) ** 2, axis=0)
    dof = len(fits) - 1
    names = [f"K{k}" for k in range(N_PARTS)] + [f"L{k}" for k in range(N_PARTS)]
    return {
        "statistic": dict(zip(names, (float(q) for q in Q), strict=True)),
        "p_value": dict(zip(names, (float(p) for p in scipy.stats.chi2.sf(Q, dof)), strict=True)),
        "dof": dof,
    }

"""Step responses of named pairs, computed exactly, with their metrics."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import scipy.linalg

from .._plotting import plot_doc
from .._validation import as_finite_array
from ..errors import ParameterError
from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters
from .frequency import _selection
from .pairs import Pair, parse_pairs

__all__ = ["StepAnalysis", "step_analysis", "default_step_times"]


def _grids(muscle: Muscle, n_lin: int = 800, n_log: int = 200) -> tuple[np.ndarray, np.ndarray]:
    p = muscle.poles
    t_end = 8.0 / np.min(np.abs(p.real))
    t_log = np.logspace(np.log10(0.1 / np.max(np.abs(p))), np.log10(t_end), n_log)
    return np.linspace(0.0, t_end, n_lin), t_log


def default_step_times(muscle: Muscle | MuscleParameters) -> np.ndarray:
    """Times in s resolving both the fastest and the slowest pole.

    800 uniform times on ``[0, 8/min|Re s|]`` (beyond 2 % settling of the slowest mode)
    merged with 200 log-spaced from ``0.1/max|s|``.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The muscle whose slowest and fastest poles set the time grid.

    Returns
    -------
    numpy.ndarray
        Increasing times in s.
    """
    muscle = as_muscle(muscle)
    return np.unique(np.concatenate(_grids(muscle)))


@dataclass(frozen=True)
class StepAnalysis:
    """Unit-step responses of named pairs and their metrics.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Times in s (not uniform: log-spaced near 0 to resolve the fast poles).
    pairs : list of Pair
    y : numpy.ndarray, shape (P, N)
        Response to a unit step (1 N) of the pair's input, in the output's unit.
    metrics : list of dict
        Per pair, :func:`control.step_info` keys (``RiseTime``, ``SettlingTime``,
        ``Overshoot``, ``Peak``, ``PeakTime``, ``SteadyStateValue``, ...), times in s,
        computed on :func:`default_step_times` whatever ``t`` is.
    """

    t: np.ndarray
    pairs: list[Pair]
    y: np.ndarray
    metrics: list[dict[str, float]]

    def to_pandas(self):  # noqa: ANN201 - pandas is imported lazily
        """Metrics table, one row per pair (times in s, overshoot in %)."""
        import pandas as pd

        rows = [
            {"pair": p.label, "unit": p.unit, **m}
            for p, m in zip(self.pairs, self.metrics, strict=True)
        ]
        return pd.DataFrame(rows)

    @plot_doc(panels="one per pair", layout="see step_grid")
    def plot(self, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN201
        """Grid of step responses, one panel per pair (log time axis)."""
        from .plots import step_grid

        return step_grid(self, title=title, ax=ax, fig=fig)


def _augmented(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    n, q = B.shape
    M = np.zeros((n + q, n + q))
    M[:n, :n] = A
    M[:n, n:] = B
    return M


def _step(A: np.ndarray, B: np.ndarray, C: np.ndarray, d: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Unit-step responses (P x N) from one expm([[A, B], [0, 0]] t) per time."""
    n = A.shape[0]
    E = scipy.linalg.expm(_augmented(A, B)[None] * t[:, None, None])
    return np.einsum("pn,tnp->pt", C, E[:, :n, n:]) + d[:, None]  # int_0^t expm(A s) ds B


def _step_default(muscle: Muscle, B: np.ndarray, C: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Step responses on :func:`default_step_times`; the uniform part by powers of one expm."""
    t_lin, t_log = _grids(muscle)
    n = muscle.A.shape[0]
    Eh = scipy.linalg.expm(_augmented(muscle.A, B) * t_lin[1])
    P = np.empty((t_lin.size, *Eh.shape))
    P[0] = np.eye(Eh.shape[0])
    for j in range(t_lin.size - 1):  # exact zero-order-hold recursion of the step
        P[j + 1] = P[j] @ Eh
    y_lin = np.einsum("pn,tnp->pt", C, P[:, :n, n:]) + d[:, None]
    y_log = _step(muscle.A, B, C, d, t_log)
    t_all = np.concatenate([t_lin, t_log])
    _, idx = np.unique(t_all, return_index=True)
    return np.concatenate([y_lin, y_log], axis=1)[:, idx]


def step_analysis(
    muscle: Muscle | MuscleParameters, pairs: object = None, t: object = None
) -> StepAnalysis:
    """Exact unit-step responses of named pairs and their metrics.

    ``y(t) = C (integral_0^t expm(A s) ds) B + D``, from one ``expm`` of the augmented
    matrix ``[[A, B], [0, 0]] t`` per time: exact at any time, unlike a simulation on a grid
    that cannot resolve both the 1e-8 s and the 0.1 s time constants.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    pairs : str or sequence, optional
        As for :func:`~myochain.analysis.frequency.frequency_response`.
    t : array_like, optional
        Increasing, non-negative times in s; :func:`default_step_times` when None.

    Returns
    -------
    StepAnalysis
    """
    muscle = as_muscle(muscle)
    plist = parse_pairs(pairs)
    C, B, d = _selection(muscle, plist)
    tm = default_step_times(muscle)
    ym = _step_default(muscle, B, C, d)
    if t is None:
        t = tm
    else:
        t = as_finite_array(t, "t", ndim=1)
        if t.size < 2 or np.any(np.diff(t) <= 0) or t[0] < 0:
            raise ParameterError("t must hold at least two increasing, non-negative times (s)")
    # Metrics always on the default grid, which covers the settling of the slowest mode.
    y = ym if t is tm else _step(muscle.A, B, C, d, t)
    yfinal = -np.einsum("pn,np->p", C, np.linalg.solve(muscle.A, B)) + d
    metrics = []
    for k in range(len(plist)):
        info = control.step_info(ym[k], T=tm, yfinal=yfinal[k])
        metrics.append({key: float(v) for key, v in info.items()})
    return StepAnalysis(t, plist, y, metrics)

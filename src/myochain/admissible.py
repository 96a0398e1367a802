"""The paper's "admissible state" check (section 2): bounds on x, xd, F_ins and F_or."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError, ParameterTypeError, SignalNameError

__all__ = ["Bounds", "Violation", "AdmissibilityReport", "check_admissible", "DEFAULT_BOUNDS"]

Bounds = Mapping[str, tuple[float, float]]

#: Default bounds: tendons carry tension only (F_ins >= 0 at the insertion junction,
#: F_or >= 0 at the origin junction and P_ten_or >= 0 at the origin bone), N.
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "F_ins": (0.0, np.inf),
    "F_or": (0.0, np.inf),
    "P_ten_or": (0.0, np.inf),
}


@dataclass(frozen=True)
class Violation:
    """One contiguous time span during which a signal leaves its bounds.

    Attributes
    ----------
    signal : str
        Signal name.
    t_start, t_end : float
        First and last sample time of the span, s.
    extreme : float
        The value farthest outside the bounds (SI).
    bound : tuple of float
        The bounds ``(lower, upper)``.
    """

    signal: str
    t_start: float
    t_end: float
    extreme: float
    bound: tuple[float, float]

    def __str__(self) -> str:
        lo, hi = self.bound
        return (
            f"{self.signal} outside [{lo:g}, {hi:g}] from {self.t_start:.6g} s to "
            f"{self.t_end:.6g} s (extreme {self.extreme:.6g})"
        )


@dataclass(frozen=True)
class AdmissibilityReport:
    """Result of :func:`check_admissible`.

    Attributes
    ----------
    violations : list of Violation
        Every span outside the bounds, ordered by signal then time.
    bounds : dict
        The bounds that were checked.
    """

    violations: list[Violation] = field(default_factory=list)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def admissible(self) -> bool:
        """True if no signal left its bounds."""
        return not self.violations

    def __bool__(self) -> bool:
        return self.admissible

    def __str__(self) -> str:
        if self.admissible:
            return "admissible: every checked signal stays within its bounds"
        return "not admissible:\n" + "\n".join(f"  {v}" for v in self.violations)

    def to_pandas(self):  # noqa: ANN201
        """One row per violation."""
        import pandas as pd

        return pd.DataFrame(
            [
                {
                    "signal": v.signal,
                    "t_start": v.t_start,
                    "t_end": v.t_end,
                    "extreme": v.extreme,
                    "lower": v.bound[0],
                    "upper": v.bound[1],
                }
                for v in self.violations
            ],
            columns=["signal", "t_start", "t_end", "extreme", "lower", "upper"],
        )


def check_admissible(
    result: object, bounds: Bounds | None = None, *, atol: float = 1e-9
) -> AdmissibilityReport:
    """Check that signals of a response stay within physiological bounds.

    Parameters
    ----------
    result : SimulationResult or mapping
        Anything that returns a signal by name with ``result[name]`` and has a time
        vector ``t`` (s) (a simulation result, a recording or a DataFrame with ``t``).
    bounds : mapping of str to (float, float), optional
        Signal name to ``(lower, upper)`` in SI units (use ``-inf``/``inf`` for one-sided
        bounds). Default :data:`DEFAULT_BOUNDS`: tendons in tension only.
    atol : float
        Tolerance: a value counts as outside only beyond ``atol`` (SI units of the signal).

    Returns
    -------
    AdmissibilityReport
    """
    if bounds is None:
        bounds = DEFAULT_BOUNDS
    if not hasattr(bounds, "items"):
        raise ParameterTypeError(
            f"bounds must be a mapping of signal name to (lower, upper), got {type(bounds).__name__}"
        )
    if isinstance(atol, bool) or not isinstance(atol, (int, float, np.integer, np.floating)):
        raise ParameterTypeError(f"atol must be a number, got {type(atol).__name__}")
    if not (np.isfinite(atol) and atol >= 0):
        raise ParameterError(f"atol must be finite and non-negative, got {atol!r}")
    if hasattr(result, "t"):
        t = np.asarray(result.t, dtype=float)
    else:
        try:
            t = np.asarray(result["t"], dtype=float)
        except (KeyError, IndexError, TypeError, SignalNameError):
            raise ParameterTypeError(
                "result must have a time vector t (s), as a simulation result or a "
                f"recording does; got {type(result).__name__}"
            ) from None
    checked: dict[str, tuple[float, float]] = {}
    violations: list[Violation] = []
    for name, pair in bounds.items():
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ParameterError(
                f"bounds[{name!r}] must be a pair (lower, upper), got {pair!r}"
            ) from None
        if np.isnan(lo) or np.isnan(hi) or lo > hi:
            raise ParameterError(f"bounds[{name!r}] must satisfy lower <= upper, got ({lo}, {hi})")
        try:
            y = np.asarray(result[name], dtype=float)
        except (KeyError, SignalNameError):
            raise SignalNameError(
                f"bounds names signal {name!r}, which the response does not have"
            ) from None
        checked[name] = (lo, hi)
        out = (y < lo - atol) | (y > hi + atol)
        if not out.any():
            continue
        edges = np.flatnonzero(np.diff(np.concatenate([[0], out.astype(np.int8), [0]])))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            seg = y[start:stop]
            excess = np.maximum(lo - seg, seg - hi)
            extreme = float(seg[int(np.argmax(excess))])
            violations.append(
                Violation(name, float(t[start]), float(t[stop - 1]), extreme, (lo, hi))
            )
    return AdmissibilityReport(violations, checked)

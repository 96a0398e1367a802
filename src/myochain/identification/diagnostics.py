"""Diagnostics of identified coefficients: what the data say about the numbers written.

Each check looks at the estimates that are returned (the pooled fit) and, when it fails,
adds a :class:`Problem`: one plain sentence, its likely cause, and the option that
addresses it. The verdict is ``"ok"`` without problems, ``"failed"`` when a problem makes
the estimates meaningless (the model does not describe the markers at all, or the fit did
not converge), ``"suspect"`` otherwise. :meth:`Diagnostics.warn` turns each problem into
an :class:`IdentificationWarning` (the command line prints
one line per problem).

The checks and their thresholds:

* **Residuals against the noise level** of each marker seen in its third differences,
  independently of the fit (:func:`~myochain.identification.noise.difference_noise_level`):
  a ratio above ``1 + max(0.1, 5 se)`` (``se`` the relative standard error of the noise
  level, about 1.5 % for 10^4 samples) means the model leaves structure in the data; above
  3 the fit has failed.
* **Whiteness** of each marker's residuals: the Ljung-Box test over 20 lags at the level
  1e-3 / 5 (Bonferroni over the markers), and an autocorrelation of at least 0.05 at some
  lag (a correlation too small to matter is not reported, however significant).
* **Standard errors**: a stiffness whose standard error exceeds 0.5 % of its value (a
  95 % interval wider than +-1 %), or a damping coefficient whose standard error exceeds
  2.5 % (+-5 %), is *poorly determined* by the data.
* **Masses**: a common scale of the given masses is tested against 1 by a likelihood-ratio
  test at the level 1e-3, refitted under each hold allowed
  (:mod:`myochain.identification.masses`); a rejection whose scale differs from 1 by at
  least 5 % means the data contradict the masses; a recording whose interval of the scale
  spans a factor 2, or whose chosen first-order hold fits the given masses only as well as
  a held load fits other ones, does not determine them.
* **Consistency**: lengthening against shortening (a Wald test of the two fits, 10
  degrees of freedom) and the steps among themselves (Cochran's heterogeneity statistic of
  each coefficient over the per-step fits), each at the level 1e-3 (Bonferroni over the
  coefficients for the steps), reported when a coefficient also differs by 1 % or more.
* **Global start**: optima of other starts with a cost within the noise of the best but
  coefficients far from it (more than 5 standard errors) mean that the data do not single
  out one solution.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..errors import MyochainWarning

__all__ = [
    "IdentificationWarning",
    "Problem",
    "Diagnostics",
    "PRECISION",
    "K_PRECISION",
    "WHITENESS_LEVEL",
    "TEST_LEVEL",
    "MIN_DIFFERENCE",
    "MIN_MASS_CHANGE",
    "residual_threshold",
    "coloured",
]

Verdict = Literal["ok", "suspect", "failed"]


class IdentificationWarning(MyochainWarning):
    """The data do not support an identified number as given; the message says which and why."""


#: A damping coefficient with a larger relative standard error is reported as poorly
#: determined (a 95 % interval wider than +-5 %).
PRECISION = 0.025
#: The same for a stiffness (+-1 %): stiffness is the better determined, and users read it
#: to a finer tolerance.
K_PRECISION = 0.005
#: Level of the Ljung-Box test of each marker's residuals (Bonferroni over 5 markers).
WHITENESS_LEVEL = 1e-3 / 5
#: Smallest autocorrelation reported as a colour of the residuals.
MIN_CORRELATION = 0.05
#: Smallest relative difference of a coefficient between kinds of work or steps reported
#: (a difference too small to matter is not, however significant: a noise-free recording
#: makes any rounding significant).
MIN_DIFFERENCE = 0.01
#: Smallest change of the masses' common scale (in its log, about 5 %) reported: masses
#: from imaging are known to a few per cent, and a scale this small moves K and L far less
#: than their limits (masses twice too large, log scale 0.69, moved the worst L by 3 to
#: 4 % on the tests' muscles with the hold fixed right, so 5 % moves it by about 0.2 %).
MIN_MASS_CHANGE = 0.05
#: Level of the mass and consistency tests.
TEST_LEVEL = 1e-3
#: A residual sd this many times the noise level means the fit failed.
FAILED_RATIO = 3.0


def residual_threshold(rel_se: np.ndarray) -> np.ndarray:
    """Largest residual-to-noise ratio accepted per marker, ``1 + max(0.1, 5 se)``.

    Parameters
    ----------
    rel_se : numpy.ndarray
        Relative standard errors of the noise levels.

    Returns
    -------
    numpy.ndarray
    """
    return 1.0 + np.maximum(0.1, 5.0 * np.asarray(rel_se, dtype=float))


def coloured(p_value: np.ndarray, max_correlation: np.ndarray) -> np.ndarray:
    """Markers whose residuals are significantly and noticeably correlated.

    Parameters
    ----------
    p_value : numpy.ndarray
        Ljung-Box p-values per marker.
    max_correlation : numpy.ndarray
        Largest absolute autocorrelation per marker over the tested lags.

    Returns
    -------
    numpy.ndarray of bool
    """
    return (np.asarray(p_value) < WHITENESS_LEVEL) & (
        np.asarray(max_correlation) >= MIN_CORRELATION
    )


@dataclass(frozen=True)
class Problem:
    """One failed check.

    Attributes
    ----------
    code : str
        Machine-readable name (``"residuals_above_noise"``, ``"residuals_coloured"``,
        ``"poorly_determined"``, ``"masses_contradicted"``, ``"masses_undetermined"``,
        ``"work_dependent"``,
        ``"length_dependent"``, ``"multiple_optima"``, ``"not_converged"``,
        ``"at_bound"``).
    message : str
        What the check found, one plain sentence.
    cause : str
        The likely cause.
    cli_option : str or None
        The command-line option that addresses it, if one does.
    hint : str or None
        What addresses it in the Python API.
    severity : {"suspect", "failed"}
        Whether the estimates are doubtful or meaningless.
    """

    code: str
    message: str
    cause: str
    cli_option: str | None = None
    hint: str | None = None
    severity: Literal["suspect", "failed"] = "suspect"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready ``{"code", "message", "cause", "cli_option", "severity"}``."""
        return {
            "code": self.code,
            "message": self.message,
            "cause": self.cause,
            "cli_option": self.cli_option,
            "severity": self.severity,
        }

    def warning(self) -> IdentificationWarning:
        """The problem as a warning: message and cause; the hints as advice."""
        cli = self.cli_option
        return IdentificationWarning(
            f"{self.message} (likely cause: {self.cause})",
            hint=self.hint,
            cli_hint=None if cli is None else f"see {cli}" if cli.startswith("--") else cli,
        )


@dataclass
class Diagnostics:
    """The checks of an identification and their verdict.

    Attributes
    ----------
    problems : list of Problem
        The failed checks.
    figures : dict
        The numbers behind the checks (JSON-ready): residual sd and noise level per marker
        (m) and their ratio, whiteness statistics, relative standard errors, the mass
        test, the consistency tests, the spread of the optima.
    notes : list of str
        What was not checked and why.
    """

    problems: list[Problem] = field(default_factory=list)
    figures: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def verdict(self) -> Verdict:
        """``"failed"``, ``"suspect"`` or ``"ok"`` (module docstring)."""
        if any(p.severity == "failed" for p in self.problems):
            return "failed"
        return "suspect" if self.problems else "ok"

    def add(self, problem: Problem) -> None:
        """Record a failed check."""
        self.problems.append(problem)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``verdict``, ``problems``, ``notes`` and the figures."""
        out: dict[str, Any] = {
            "verdict": self.verdict,
            "problems": [p.to_dict() for p in self.problems],
            "notes": list(self.notes),
        }
        out.update(self.figures)
        return out

    def warn(self, stacklevel: int = 3) -> None:
        """Emit one :class:`IdentificationWarning` per problem."""
        for p in self.problems:
            warnings.warn(p.warning(), stacklevel=stacklevel)

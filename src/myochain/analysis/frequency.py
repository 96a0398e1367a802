"""Frequency response and static gains of the muscle, evaluated in state space.

``G(jw) = C (jw I - A)^-1 B + D`` by linear solves and ``G(0) = -C A^-1 B + D``; never
through transfer-function polynomials, which lose the digits of the clustered slow poles
(DESIGN.md section 3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._plotting import plot_doc
from .._validation import as_finite_array
from ..errors import ParameterError, SignalNameError
from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters
from .pairs import Pair, input_columns, parse_pairs

__all__ = ["FrequencyResponse", "frequency_response", "GainTable", "dc_gain", "default_omega"]


def default_omega(n: int = 600) -> np.ndarray:
    """Log-spaced frequencies from 0.1 to 1e10 rad/s (the poles span 10 to 6e7 1/s).

    Parameters
    ----------
    n : int
        Number of frequencies.

    Returns
    -------
    numpy.ndarray
        Angular frequencies in rad/s.
    """
    return np.logspace(-1, 10, n)


def _selection(muscle: Muscle, pairs: list[Pair]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Output rows, input columns and feedthrough of each pair: C_p (p x n), B_p (n x p), d (p,)."""
    B, D = input_columns(muscle, [p.input for p in pairs])
    rows = [muscle.output_index(p.output) for p in pairs]
    C = muscle.C[rows]
    d = D[rows, np.arange(len(pairs))]
    return C, B, d


def _pair_index(pairs: list[Pair], label: str) -> int:
    """Index of the pair ``"x0/P_ext"`` (or ``"x0:P_ext"``) in ``pairs``."""
    key = str(label).replace(":", "/")
    for i, p in enumerate(pairs):
        if p.label == key:
            return i
    raise SignalNameError(f"no pair {label!r}; have {[p.label for p in pairs]}")


@dataclass(frozen=True)
class FrequencyResponse:
    """Complex frequency response of named pairs.

    Attributes
    ----------
    omega : numpy.ndarray, shape (F,)
        Angular frequencies in rad/s.
    pairs : list of Pair
        The output/input pairs.
    response : numpy.ndarray of complex, shape (P, F)
        ``G(jw)`` per pair, in the pair's unit (e.g. m/N).
    """

    omega: np.ndarray
    pairs: list[Pair]
    response: np.ndarray

    @property
    def magnitude(self) -> np.ndarray:
        """``|G(jw)|`` (P x F)."""
        return np.abs(self.response)

    @property
    def phase(self) -> np.ndarray:
        """Unwrapped phase in rad (P x F)."""
        return np.unwrap(np.angle(self.response), axis=1)

    def __getitem__(self, label: str) -> np.ndarray:
        """Response of the pair ``"x0/P_ext"`` (or ``"x0:P_ext"``)."""
        return self.response[_pair_index(self.pairs, label)]

    def to_pandas(self):  # noqa: ANN201 - pandas is imported lazily
        """Table with ``omega`` (rad/s) and magnitude and phase (deg) columns per pair."""
        import pandas as pd

        data: dict[str, np.ndarray] = {"omega": self.omega}
        for p, r in zip(self.pairs, self.response, strict=True):
            data[f"|{p.label}| [{p.unit}]"] = np.abs(r)
            data[f"phase {p.label} [deg]"] = np.degrees(np.unwrap(np.angle(r)))
        return pd.DataFrame(data)

    @plot_doc(panels="magnitude, phase", layout="shape (2, 1)")
    def plot(  # noqa: ANN201
        self, *, title: str | None = None, hz: bool = False, ax: Any = None, fig: Any = None
    ):
        """Bode plot (magnitude and phase against frequency), one line per pair.

        Parameters
        ----------
        hz : bool
            Frequency axis in Hz instead of rad/s.
        """
        from .plots import bode_plot

        return bode_plot(self, title=title, hz=hz, ax=ax, fig=fig)


def frequency_response(
    muscle: Muscle | MuscleParameters, pairs: object = None, omega: object = None
) -> FrequencyResponse:
    """Frequency response ``C (jw I - A)^-1 B + D`` of named output/input pairs.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    pairs : str or sequence, optional
        ``"x0:P_ext,x4:P11"``, a list of such strings or of tuples (see
        :func:`~myochain.analysis.pairs.parse_pairs`); a default set when None.
    omega : array_like, optional
        Angular frequencies in rad/s, finite and non-negative; :func:`default_omega` when
        None.

    Returns
    -------
    FrequencyResponse
    """
    muscle = as_muscle(muscle)
    plist = parse_pairs(pairs)
    w = default_omega() if omega is None else as_finite_array(omega, "omega", ndim=1)
    if w.size == 0 or np.any(w < 0):
        raise ParameterError("omega must hold at least one finite, non-negative value (rad/s)")
    C, B, d = _selection(muscle, plist)
    n = muscle.A.shape[0]
    M = 1j * w[:, None, None] * np.eye(n) - muscle.A  # (F, n, n)
    X = np.linalg.solve(M, np.broadcast_to(B, (w.size, *B.shape)))  # (F, n, P)
    G = np.einsum("pn,fnp->pf", C, X) + d[:, None]
    return FrequencyResponse(w, plist, G)


@dataclass(frozen=True)
class GainTable:
    """Static (DC) gains ``-C A^-1 B + D`` of named pairs.

    Attributes
    ----------
    pairs : list of Pair
    gains : numpy.ndarray, shape (P,)
        In the unit of each pair (m/N is a compliance).
    """

    pairs: list[Pair]
    gains: np.ndarray

    def __getitem__(self, label: str) -> float:
        """Gain of the pair ``"x0/P_ext"`` (or ``"x0:P_ext"``)."""
        return float(self.gains[_pair_index(self.pairs, label)])

    def as_dict(self) -> dict[str, float]:
        """``{"x0/P_ext": gain, ...}``."""
        return {p.label: float(g) for p, g in zip(self.pairs, self.gains, strict=True)}

    def to_pandas(self):  # noqa: ANN201 - pandas is imported lazily
        """Table with ``output``, ``input``, ``gain`` and ``unit`` columns."""
        import pandas as pd

        return pd.DataFrame(
            {
                "output": [p.output for p in self.pairs],
                "input": [p.input for p in self.pairs],
                "gain": self.gains,
                "unit": [p.unit for p in self.pairs],
            }
        )

    @plot_doc(panels="one; the bars are patches, not lines", layout="shape (1, 1)")
    def plot(self, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN201
        """Bar chart of ``|gain|`` per pair (log scale, sign in the label)."""
        from .._plotting import panels

        p = panels(1, 1, ax=ax, fig=fig, figsize=(7, 0.5 * len(self.pairs) + 1.5))
        (a,) = p.flat
        labels = [
            f"{q.label} [{q.unit}] ({'-' if g < 0 else '+'})"
            for q, g in zip(self.pairs, self.gains, strict=True)
        ]
        a.barh(labels, np.abs(self.gains))
        a.set_xscale("log")
        a.set_xlabel("|DC gain| (unit per pair)")
        a.grid(True, axis="x")
        return p.done(title, "Static gains")


def dc_gain(muscle: Muscle | MuscleParameters, pairs: object = None) -> GainTable:
    """Static gains ``-C A^-1 B + D`` of named pairs (by a linear solve).

    ``x0/P_ext`` is minus the static compliance of the muscle, ``-sum(1/K_i)`` m/N.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    pairs : str or sequence, optional
        As for :func:`frequency_response`.

    Returns
    -------
    GainTable
    """
    muscle = as_muscle(muscle)
    plist = parse_pairs(pairs)
    C, B, d = _selection(muscle, plist)
    X = np.linalg.solve(muscle.A, B)
    g = -np.einsum("pn,np->p", C, X) + d
    g.setflags(write=False)
    return GainTable(plist, g)

"""Input signals: the paper's unit step sigma, step sequences and the figure-C preset."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

import numpy as np

from ._validation import as_finite_array
from .errors import ParameterError, ParameterTypeError

__all__ = ["sigma", "StepSignal", "figure_c_inputs", "FIGURE_C_T_END"]

#: End time of the paper's figure C, s.
FIGURE_C_T_END = 0.5


def sigma(t: object) -> np.ndarray:
    """The paper's unit step: ``sigma(t) = 1`` for ``t >= 0``, else 0.

    Parameters
    ----------
    t : array_like
        Times in s.

    Returns
    -------
    numpy.ndarray
        0.0 or 1.0 at each time.
    """
    return (np.asarray(t, dtype=float) >= 0.0).astype(float)


class StepSignal:
    """A sum of steps ``sum_i a_i sigma(t - t_i)`` (N), callable on a time vector (s).

    Parameters
    ----------
    steps : iterable of (float, float)
        Pairs ``(t_i, a_i)``: switching time in s and step height.

    Examples
    --------
    >>> p = StepSignal([(0.1, 30.0), (0.25, -30.0)])
    >>> p([0.0, 0.1, 0.2, 0.3]).tolist()
    [0.0, 30.0, 30.0, 0.0]
    """

    def __init__(self, steps: Iterable[tuple[float, float]]) -> None:
        try:
            pairs = [tuple(p) for p in steps]
        except TypeError:
            raise ParameterTypeError(
                f"steps must be an iterable of pairs (time in s, height), got {steps!r}"
            ) from None
        if any(len(p) != 2 for p in pairs):
            raise ParameterError("steps must be pairs (time in s, height)")
        arr = as_finite_array(pairs, "steps", shape=(None, 2)) if pairs else np.zeros((0, 2))
        self.times = arr[:, 0].copy()
        self.heights = arr[:, 1].copy()

    def __call__(self, t: object) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        for ti, ai in zip(self.times, self.heights, strict=True):
            out += ai * sigma(t - ti)
        return out

    @classmethod
    def pulse(cls, amplitude: float, t_on: float, t_off: float) -> StepSignal:
        """``amplitude * (sigma(t - t_on) - sigma(t - t_off))``."""
        amplitude = float(as_finite_array(amplitude, "amplitude", ndim=0))
        return cls([(t_on, amplitude), (t_off, -amplitude)])

    def __repr__(self) -> str:
        body = ", ".join(
            f"({a:+g} at {t:g} s)" for t, a in zip(self.times, self.heights, strict=True)
        )
        return f"StepSignal([{body}])"


def figure_c_inputs() -> Mapping[str, Callable[[object], np.ndarray]]:
    """Inputs of the paper's figure C, N.

    ``P_ext = 30 s(t-0.1) - 30 s(t-0.25)``; ``P11 = P12 = P31 = P32 = 5 s(t-1e-5) -
    5 s(t-0.4)``; ``P21 = P22 = 10 s(t-1e-5) - 10 s(t-0.4)``.

    Returns
    -------
    mapping of str to StepSignal
        Input name to a callable of t (s) giving the force in N.
    """
    p_outer = StepSignal.pulse(5.0, 1e-5, 0.4)
    p_mid = StepSignal.pulse(10.0, 1e-5, 0.4)
    return {
        "P_ext": StepSignal.pulse(30.0, 0.1, 0.25),
        "P11": p_outer,
        "P12": p_outer,
        "P21": p_mid,
        "P22": p_mid,
        "P31": p_outer,
        "P32": p_outer,
    }

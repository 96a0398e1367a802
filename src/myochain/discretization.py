"""Exact discretisation of a continuous linear system for a chosen input hold.

One ``expm`` of the augmented matrix (the documentation's numerical notes). The two holds differ:

* zero-order hold (``"zoh"``): ``u(t) = u[k]`` on ``[t_k, t_k+1)``;
  ``x[k+1] = Ad x[k] + Bd0 u[k]``.
* first-order hold (``"foh"``, triangle hold, the convention of
  :func:`control.forced_response`): ``u`` linear between samples;
  ``x[k+1] = Ad x[k] + Bd0 u[k] + Bd1 u[k+1]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg

from ._validation import check_choice
from .errors import ParameterError, ParameterTypeError

__all__ = ["Hold", "Discretization", "discretize"]

Hold = Literal["zoh", "foh"]


@dataclass(frozen=True)
class Discretization:
    """Exact discrete-time matrices of ``xd = A x + B u`` for one sampling interval.

    Attributes
    ----------
    dt : float
        Sampling interval in s.
    hold : {"zoh", "foh"}
        Input hold between samples.
    Ad : numpy.ndarray
        ``expm(A dt)``.
    Bd0, Bd1 : numpy.ndarray
        Input matrices for ``u[k]`` and ``u[k+1]`` (``Bd1`` is zero for ``"zoh"``).
    """

    dt: float
    hold: str
    Ad: np.ndarray
    Bd0: np.ndarray
    Bd1: np.ndarray

    def forcing(self, U: np.ndarray) -> np.ndarray:
        """Input contribution ``W[:, k]`` to ``x[k+1]`` for inputs ``U`` (n_inputs x N)."""
        # Multiply whole (contiguous) arrays, then shift: cheaper than slicing first.
        W = (self.Bd0 @ U)[:, :-1]
        if self.hold == "foh":
            W += (self.Bd1 @ U)[:, 1:]
        return W


def discretize(A: np.ndarray, B: np.ndarray, dt: float, hold: Hold = "zoh") -> Discretization:
    """Discretise ``xd = A x + B u`` exactly for the sampling interval ``dt`` (s).

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        State matrix in 1/s.
    B : numpy.ndarray, shape (n, m)
        Input matrix.
    dt : float
        Sampling interval in s, positive.
    hold : {"zoh", "foh"}
        Zero-order hold (piecewise-constant inputs) or first-order (triangle) hold
        (piecewise-linear inputs).

    Returns
    -------
    Discretization
    """
    check_choice(hold, "hold", ("zoh", "foh"))
    if isinstance(dt, (bool, np.bool_)) or not isinstance(
        dt, (int, float, np.integer, np.floating)
    ):
        raise ParameterTypeError(f"dt must be a number (s), got {type(dt).__name__}")
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt must be finite and positive (s), got {dt!r}")
    n, m = B.shape
    scale = max(float(np.abs(A).max(initial=0.0)), float(np.abs(B).max(initial=0.0))) * float(dt)
    if not np.isfinite(scale):
        raise ParameterError(
            f"dt = {dt!r} s is too large for this system: its exact discretisation overflows"
        )
    if hold == "zoh":
        M = np.zeros((n + m, n + m))
        M[:n, :n] = A * dt
        M[:n, n:] = B * dt
        E = scipy.linalg.expm(M)
        Ad, Bd0, Bd1 = E[:n, :n], E[:n, n:], np.zeros((n, m))
    else:
        M = np.zeros((n + 2 * m, n + 2 * m))
        M[:n, :n] = A * dt
        M[:n, n : n + m] = B * dt
        M[n : n + m, n + m :] = np.eye(m)
        E = scipy.linalg.expm(M)
        Ad = E[:n, :n]
        Bd1 = E[:n, n + m :]
        Bd0 = E[:n, n : n + m] - Bd1
    if not (np.isfinite(Ad).all() and np.isfinite(Bd0).all() and np.isfinite(Bd1).all()):
        raise ParameterError(
            f"dt = {dt!r} s is too large for this system: its exact discretisation overflows"
        )
    return Discretization(float(dt), hold, Ad.copy(), Bd0.copy(), Bd1.copy())

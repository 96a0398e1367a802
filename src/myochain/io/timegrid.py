"""Time stamps printed rounded: the uniform grid they come from.

Software that writes recordings often prints the time rounded to a fixed number of
decimals (a 300 Hz record to 1 ms: 0.000, 0.003, 0.007, 0.010, ...). The printed stamps
are then uneven by up to one printed digit although the samples were taken on a uniform
grid, and an estimator that takes them at face value puts each sample up to half a digit
off its time (or refuses the grid as not uniform). :func:`rounded_grid` recognises such
stamps and gives the grid back; :func:`rebuilt_grid` does it where the stamps are not
uniform already, with a line that says so. The CSV reader and the kinematics estimator
use it (the TRC reader rebuilds its times from the frame numbers and the data rate).
"""

from __future__ import annotations

import numpy as np

from .._validation import check_time_grid
from ..errors import TimeGridError

__all__ = ["rounded_grid", "rebuilt_grid", "MAX_DECIMALS"]

#: Most decimals (of a second) looked for in the printed stamps.
MAX_DECIMALS = 9


def rounded_grid(t: np.ndarray) -> tuple[np.ndarray, float, float] | None:
    """The uniform grid that increasing stamps ``t`` are a rounding of, if there is one.

    The stamps' resolution ``q`` is the coarsest decimal step ``10^-d`` (``d`` up to
    :data:`MAX_DECIMALS`) of which every stamp is a multiple; failing that, stamps
    printed to a fixed number of significant digits (``%.10g``) have a step per stamp
    that grows with it, and ``q`` is the largest. The grid is the least-squares
    line ``t0 + k dt`` through the stamps; it is accepted when every stamp lies within
    ``q / 2`` of it, plus three standard errors of the fitted line at its ends (stamps
    rounded from a uniform grid deviate from the true line by at most ``q / 2``, and from
    the fitted one by that plus the line's own error: residual sd ``q / sqrt(12)``, the
    line's sd at most ``2 / sqrt(N)`` times that), and when ``q`` is finer than half the
    interval (coarser stamps say too little).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times in s, increasing, at least 3.

    Returns
    -------
    tuple of (numpy.ndarray, float, float) or None
        The grid ``t0 + k dt`` (s), ``dt`` (s) and the resolution ``q`` (s); None if the
        stamps are not a rounding of a uniform grid (or are uniform already).
    """
    t = np.asarray(t, dtype=float)
    N = t.size
    if N < 3:
        return None
    k = np.arange(N, dtype=float)
    kc = k - k.mean()
    dt = float(np.dot(kc, t - t.mean()) / np.dot(kc, kc))
    if not dt > 0:
        return None
    grid = t.mean() + kc * dt
    scale = float(np.max(np.abs(t)))
    decimals = next(
        (
            np.full(N, 10.0**-d)
            for d in range(MAX_DECIMALS + 1)
            if _whole(t / 10.0**-d, 1e-6 + 1e-12 * scale / 10.0**-d)
        ),
        None,
    )
    # each stamp may be off the grid by half its rounding step (one step for all with a
    # fixed number of decimals, growing with the stamp with a fixed number of
    # significant digits, looked for only when the decimals fail), plus the fitted
    # line's error
    for steps_of in (lambda: decimals, lambda: _significant_steps(t)):
        steps = steps_of()
        if steps is None:
            continue
        q = float(np.max(steps))
        tol = 0.5 * steps + 3.0 * (q / np.sqrt(12.0)) * 2.0 / np.sqrt(N)
        if q < 0.5 * dt and np.all(np.abs(t - grid) <= tol):
            return grid, dt, q
    return None


def _significant_steps(t: np.ndarray) -> np.ndarray | None:
    """Rounding step of each stamp when all are printed to one number of significant
    digits (``%.10g`` prints 0.003333333333 and 10.03333333), the fewest that fit; None
    when no number up to 15 does."""
    a = np.abs(t)
    e = np.where(a > 0, np.floor(np.log10(np.where(a > 0, a, 1.0))), 0.0)
    for digits in range(1, 16):
        step = 10.0 ** (e - digits + 1)
        ratio = t / step
        if _whole(ratio, 1e-6 + 8 * np.finfo(float).eps * np.abs(ratio)):
            return step
    return None


def _whole(ratio: np.ndarray, slack: float | np.ndarray) -> bool:
    """Whether every stamp over its step is a whole number, to within ``slack``."""
    return bool(np.all(np.abs(ratio - np.rint(ratio)) <= slack))


def rebuilt_grid(t: np.ndarray) -> tuple[np.ndarray, str]:
    """``t`` as the uniform grid it is a rounding of, when it is not uniform already.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times in s (finite).

    Returns
    -------
    t : numpy.ndarray
        The grid of :func:`rounded_grid`, or ``t`` itself (uniform already, decreasing,
        or not a rounding of a uniform grid).
    note : str
        What was done (empty when nothing was).
    """
    t = np.asarray(t, dtype=float)
    try:
        check_time_grid(t)
        return t, ""
    except TimeGridError:
        pass
    if t.size < 3 or np.any(np.diff(t) <= 0):
        return t, ""
    found = rounded_grid(t)
    if found is None:
        return t, ""
    grid, dt, q = found
    return grid, (
        f"time stamps printed to {q:g} s (or finer) and uneven by up to "
        f"{float(np.max(np.abs(t - grid))):.3g} s: taken as the uniform grid of {dt:.9g} s "
        "they are a rounding of"
    )

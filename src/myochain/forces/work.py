"""Nodal forces with work-dependent coefficients (a :class:`PiecewiseMuscle`).

Each sample uses, for each part k, the coefficients of its kind of work, decided by the
sign of the part's length rate ``de_k/dt`` (``e_k = x_{k+1} - x_k``, ``e_4 = -x_4``) with
the muscle's hysteresis band ``rate_band``, and of the length range that holds the
elongation ``-x0`` (the piecewise muscle's convention). The spring force is incremental,
``s_k = K_k e_k(t0) + int K_k(t) de_k``, the tension ``s_k + L_k de_k/dt``, and eq. 7
(lines 2-5) gives ``f_k = m_k a_k + T_(k-1) - T_k``.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_signals
from ..model import is_piecewise
from ..parameters import N_PARTS

__all__ = ["work_modes", "piecewise_nodal_forces"]


def _stretch(x: np.ndarray) -> np.ndarray:
    e = np.empty_like(x)
    e[:-1] = x[1:] - x[:-1]
    e[-1] = -x[-1]
    return e


def work_modes(muscle: object, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Kind of work of each part at each sample, by the sign of its length rate.

    Parameters
    ----------
    muscle : PiecewiseMuscle
        Gives the hysteresis band ``rate_band`` (m/s).
    x, v : numpy.ndarray, shape (5, N)
        Displacements (m) and velocities (m/s).

    Returns
    -------
    numpy.ndarray of int, shape (5, N)
        0 lengthening, 1 shortening.
    """
    rate = _stretch(v)
    band = float(muscle.rate_band)
    N = x.shape[1]
    work = np.zeros((N_PARTS, N), dtype=int)
    for k in range(N_PARTS):
        state = 1 if rate[k, 0] < -band else 0
        r = rate[k]
        for n in range(N):
            if state == 0 and r[n] < -band:
                state = 1
            elif state == 1 and r[n] > band:
                state = 0
            work[k, n] = state
    return work


def piecewise_nodal_forces(
    muscle: object, x: np.ndarray, v: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Nodal forces with work-dependent coefficients (eq. 7, lines 2-5).

    Parameters
    ----------
    muscle : PiecewiseMuscle
        The work- and length-dependent model.
    x, v, a : numpy.ndarray, shape (5, N)
        Displacements (m), velocities (m/s) and accelerations (m/s^2).

    Returns
    -------
    f : numpy.ndarray, shape (4, N)
        ``f1..f4`` in N.
    work : numpy.ndarray of int, shape (5, N)
        Kind of work per part and sample (0 lengthening, 1 shortening).

    Raises
    ------
    TypeError
        If ``muscle`` is not a piecewise muscle.
    ParameterError
        If an array is not finite or not of shape (5, N).
    """
    if not is_piecewise(muscle):
        raise TypeError(f"muscle must be a PiecewiseMuscle, got {type(muscle).__name__}")
    x = as_signals(x, "x", rows=N_PARTS)
    N = x.shape[1]
    v = as_signals(v, "v", rows=N_PARTS, samples=N)
    a = as_signals(a, "a", rows=N_PARTS, samples=N)
    work = work_modes(muscle, x, v)
    ell = -x[0]
    ranges = [np.searchsorted(b, ell) for b in muscle.boundaries]
    N = x.shape[1]
    K = np.empty((N_PARTS, N))
    L = np.empty((N_PARTS, N))
    cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
    for n in range(N):
        mode = (*work[:, n].tolist(), int(ranges[0][n]), int(ranges[1][n]))
        if mode not in cache:
            cache[mode] = muscle.coefficients(mode)
        K[:, n], L[:, n] = cache[mode]
    e = _stretch(x)
    de = _stretch(v)
    s = np.empty_like(e)
    s[:, 0] = K[:, 0] * e[:, 0]
    s[:, 1:] = s[:, :1] + np.cumsum(K[:, :-1] * np.diff(e, axis=1), axis=1)
    tension = s + L * de
    m = np.asarray(muscle.m, dtype=float)
    f = m[1:, None] * a[1:] + tension[:-1] - tension[1:]
    return f, work

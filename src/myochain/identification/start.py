"""Global starting values of the output-error fit: the series chain without its masses.

Neglect the five masses and every part of the chain carries the same force history: part
``k`` carries ``T_k = sum_(i <= k) F_i u`` (``F_i u`` the net input force on mass ``i``;
``T_k = -P_ext`` for a passive muscle), and its extension ``d_k = x_k - x_(k+1)``
(``x_5 = 0``, the origin bone) obeys ``K_k d_k + L_k dd_k/dt = T_k``: eq. 3 in the steady
states and eq. 4 without the inertial terms, a first-order lag of time constant
``tau_k = L_k / K_k``. So each part is a one-parameter problem: for each ``tau_k`` on a
logarithmic grid the lagged force is computed exactly (zero-order hold) and ``1 / K_k``,
an offset, a drift and a start-up transient ``e^(-t / tau_k)`` are fitted to ``d_k`` by
linear least squares; the ``tau_k`` of smallest residual is refined by a parabola in
``log tau``. The search is global in ``tau`` and needs no segmentation, no derivative and
no starting value; it is biased only by the inertia it neglects (a few per cent for
parts whose mass is large against ``L_k^2 / K_k``), which the full fit then removes.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from ..model import Muscle
from ..parameters import N_PARTS, MuscleParameters

__all__ = ["chain_start", "part_forces"]

#: Points of the logarithmic grid of time constants.
_GRID = 48


def part_forces(muscle: Muscle, U: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Force carried by each part of the massless chain, ``T_k = sum_(i<=k) F_i u``, (5, N).

    Parameters
    ----------
    muscle : Muscle
        Any muscle (only its input map is used).
    U : numpy.ndarray, shape (m, N)
        Input samples, N.
    T : numpy.ndarray, shape (7, m)
        Map of the rows of ``U`` onto ``P_ext, P11..P32``.

    Returns
    -------
    numpy.ndarray, shape (5, N)
        Forces in N (negative under a pull).
    """
    F = muscle.force_matrix @ T  # (5, m)
    return np.cumsum(F, axis=0) @ U


def _lagged(T: np.ndarray, a: float) -> np.ndarray:
    """Exact zero-order-hold response of ``1 / (tau s + 1)`` to ``T`` from its first value."""
    z = scipy.signal.lfilter([1.0 - a], [1.0, -a], T - T[0])
    out = np.empty_like(T)
    out[0] = T[0]
    out[1:] = T[0] + z[:-1]
    return out


def _fit_part(d: np.ndarray, ok: np.ndarray, T: np.ndarray, t: np.ndarray, dt: float):
    """(K, tau) of one part: the grid search of the module docstring."""
    span = max(t[-1] - t[0], 10 * dt)
    taus = np.geomspace(0.3 * dt, span, _GRID)
    w = ok.astype(float)
    tc = (t - t.mean()) / (0.5 * span)
    k = np.arange(t.size)
    dd = d * w
    fixed = np.vstack([w, tc * w])  # offset and drift columns (masked)

    def rss(tau: float) -> tuple[float, float]:
        a = np.exp(-dt / tau)
        X = np.vstack([_lagged(T, a) * w, fixed, np.exp(-k * (dt / tau)) * w])
        G = X @ X.T
        b = X @ dd
        scale = np.sqrt(np.maximum(np.diag(G), 1e-300))
        coef = np.linalg.lstsq(G / np.outer(scale, scale), b / scale, rcond=1e-13)[0] / scale
        return float(dd @ dd - 2 * coef @ b + coef @ G @ coef), float(coef[0])

    values = [rss(tau) for tau in taus]
    costs = np.array([v[0] for v in values])
    i = int(np.argmin(costs))
    tau = taus[i]
    if 0 < i < _GRID - 1:  # parabola through the three points in log tau
        x = np.log(taus[i - 1 : i + 2])
        c = costs[i - 1 : i + 2]
        den = c[0] - 2 * c[1] + c[2]
        if den > 0:
            h = x[1] - x[0]
            tau = float(np.exp(x[1] + 0.5 * h * (c[0] - c[2]) / den))
    gain = rss(tau)[1]
    if not (np.isfinite(gain) and gain > 0):  # take the best grid point's
        tau, gain = taus[i], values[i][1]
    K = 1.0 / gain if gain > 0 else np.nan
    return K, tau


def chain_start(
    muscle: Muscle,
    t: np.ndarray,
    Y: np.ndarray,
    U: np.ndarray,
    T: np.ndarray,
) -> MuscleParameters | None:
    """Starting K (N/m) and L (N s/m) from the massless series chain (module docstring).

    Parameters
    ----------
    muscle : Muscle
        A muscle with the given masses (its coefficients are not used).
    t : numpy.ndarray, shape (N,)
        Sample times, s (uniform).
    Y : numpy.ndarray, shape (5, N)
        Markers x0..x4, m (NaN = missing).
    U : numpy.ndarray, shape (m, N)
        Inputs, N.
    T : numpy.ndarray, shape (7, m)
        Map of the rows of ``U`` onto ``P_ext, P11..P32``.

    Returns
    -------
    MuscleParameters or None
        The starting values with the given masses, or None when a part's stiffness comes
        out non-positive (the chain does not describe the data).
    """
    dt = float(t[1] - t[0])
    F = part_forces(muscle, U, T)
    D = np.vstack([Y[:-1] - Y[1:], Y[-1:]])  # d_k = x_k - x_(k+1), d_4 = x_4
    K = np.empty(N_PARTS)
    tau = np.empty(N_PARTS)
    for k in range(N_PARTS):
        ok = np.isfinite(D[k])
        if ok.sum() < 10 or np.ptp(F[k]) <= 0:
            return None
        K[k], tau[k] = _fit_part(np.where(ok, D[k], 0.0), ok, F[k], t, dt)
    if not np.all(np.isfinite(K) & (K > 0)):
        return None
    return MuscleParameters(K, K * tau, muscle.params.m)

"""Fit measures used for verification and benchmarks.

``NRMSE = RMSE / (max - min)`` of the reference signal (its range), so a value of 0.1 means
an RMS error of a tenth of the reference's swing. ``R^2 = 1 - SS_res / SS_tot`` about the
reference's mean. Samples where either signal is NaN are left out.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rmse", "nrmse", "r_squared"]


def _pair(reference: object, estimate: object) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(reference, dtype=float)
    e = np.asarray(estimate, dtype=float)
    if r.shape != e.shape:
        raise ValueError(f"reference and estimate must have equal shapes, got {r.shape}, {e.shape}")
    ok = np.isfinite(r) & np.isfinite(e)
    if not ok.any():
        raise ValueError("reference and estimate share no finite sample")
    return r[ok], e[ok]


def rmse(reference: object, estimate: object) -> float:
    """Root-mean-square error.

    Parameters
    ----------
    reference, estimate : array_like
        Signals of equal shape; samples where either is NaN are left out.

    Returns
    -------
    float
        In the unit of the signals.
    """
    r, e = _pair(reference, estimate)
    return float(np.sqrt(np.mean((e - r) ** 2)))


def nrmse(reference: object, estimate: object) -> float | None:
    """RMSE divided by the range (max - min) of the reference.

    Parameters
    ----------
    reference, estimate : array_like
        Signals of equal shape; samples where either is NaN are left out.

    Returns
    -------
    float or None
        Dimensionless; None if the reference is constant.
    """
    r, e = _pair(reference, estimate)
    span = float(r.max() - r.min())
    if span == 0:
        return None
    return rmse(r, e) / span


def r_squared(reference: object, estimate: object) -> float | None:
    """Coefficient of determination about the reference mean.

    Parameters
    ----------
    reference, estimate : array_like
        Signals of equal shape; samples where either is NaN are left out.

    Returns
    -------
    float or None
        None if the reference is constant.
    """
    r, e = _pair(reference, estimate)
    ss_tot = float(np.sum((r - r.mean()) ** 2))
    if ss_tot == 0:
        return None
    return float(1.0 - np.sum((e - r) ** 2) / ss_tot)

"""Fit measures used for verification and benchmarks.

``NRMSE = RMSE / (max - min)`` of the reference signal (its range), so a value of 0.1 means
an RMS error of a tenth of the reference's swing; with ``normalizer="ipr"`` the range is
that between the 1st and 99th percentiles, which a short start-up spike (the acceleration
of a light mass at a load step) does not set. ``R^2 = 1 - SS_res / SS_tot`` about the
reference's mean. Samples where either signal is NaN are left out.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

__all__ = ["rmse", "nrmse", "r_squared", "IPR_PERCENTILES"]


def _pair(reference: object, estimate: object) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(reference, dtype=float)
    e = np.asarray(estimate, dtype=float)
    if r.shape != e.shape:
        raise ParameterError(
            f"reference and estimate must have equal shapes, got {r.shape}, {e.shape}"
        )
    ok = np.isfinite(r) & np.isfinite(e)
    if not ok.any():
        raise ParameterError("reference and estimate share no finite sample")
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


#: Percentiles of the inter-percentile range of :func:`nrmse` (``normalizer="ipr"``).
IPR_PERCENTILES = (1.0, 99.0)


def nrmse(reference: object, estimate: object, *, normalizer: str = "range") -> float | None:
    """RMSE divided by the swing of the reference.

    Parameters
    ----------
    reference, estimate : array_like
        Signals of equal shape; samples where either is NaN are left out.
    normalizer : {"range", "ipr"}
        The swing: ``"range"``, max - min; ``"ipr"``, the 99th minus the 1st percentile
        (robust to a spike of a few samples).

    Returns
    -------
    float or None
        Dimensionless; None if the swing is zero.
    """
    if normalizer not in ("range", "ipr"):
        raise ParameterError(f"normalizer must be 'range' or 'ipr', got {normalizer!r}")
    r, e = _pair(reference, estimate)
    if normalizer == "ipr":
        lo, hi = np.percentile(r, IPR_PERCENTILES)
        span = float(hi - lo)
    else:
        span = float(r.max() - r.min())
    if span == 0:
        return None
    return rmse(r, e) / span


def r_squared(reference: object, estimate: object) -> float | None:
    """Coefficient of determination about the reference mean.

    Parameters
    ----------
    reference : array_like
        The reference signal; its mean is the baseline of the ratio.
    estimate : array_like
        Same shape as ``reference``; samples where either is NaN are left out.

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

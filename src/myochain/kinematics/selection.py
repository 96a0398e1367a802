"""The criterion ``model="select"`` chooses a process model by: held-out prediction.

Every candidate model is fitted (noise levels, and for ``"adaptive"`` every interval's
intensity, by its own maximum-likelihood rule) twice per marker: once to the even-indexed
samples with the odd ones removed (set missing), once to the odd-indexed samples with the
even ones removed. Each fit predicts the samples it did not see, as the Gaussian
``N(m_k, v_k + r)`` with ``m_k, v_k`` the smoothed position mean and variance at the
removed sample and ``r`` the fitted measurement variance. The score of a model is the
sum of the log predictive densities of all removed samples over both halves and all
markers (in nats); the model with the highest score is chosen.

A model that follows noise, or one that blurs a burst, predicts the removed neighbours
badly, and the fitted intensities of a model never see the samples they are judged on;
the maximised likelihood, by contrast, rewards the per-interval intensities of the
adaptive model for their number. The rule is fixed: no threshold, no setting.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["held_out_log_density", "CANDIDATES"]

#: The models ``model="select"`` compares, in this order (a tie goes to the first).
CANDIDATES: tuple[str, ...] = ("white-jerk", "constant-acceleration", "white-snap", "adaptive")


def held_out_log_density(
    z: np.ndarray, fit: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, float]]
) -> float:
    """Log predictive density (nats) of every other sample from a fit to the rest, both ways.

    Parameters
    ----------
    z : numpy.ndarray, shape (N,)
        Marker samples in m (NaN = missing; missing samples are not predicted).
    fit : callable
        ``fit(z_half) -> (mean, variance, r)``: smoothed position means (m) and variances
        (m^2) at every sample, shape (N,), and the measurement variance (m^2) fitted to
        ``z_half`` (``z`` with half the samples set to NaN).

    Returns
    -------
    float
        Sum over the odd samples predicted from the even ones and the even samples
        predicted from the odd ones.
    """
    idx = np.arange(z.size)
    total = 0.0
    for parity in (0, 1):
        kept = idx % 2 == parity
        mean, var, r = fit(np.where(kept, z, np.nan))
        test = ~kept & ~np.isnan(z)
        s2 = var[test] + r
        total += -0.5 * float(np.sum(np.log(2 * np.pi * s2) + (z[test] - mean[test]) ** 2 / s2))
    return total

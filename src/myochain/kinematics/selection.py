"""The criterion of ``model="select"``: held-out prediction.

Every candidate model is fitted twice per marker: once to the even-indexed samples with
the odd ones removed (set missing), once to the odd-indexed samples with the even ones
removed. Each fit predicts the samples it did not see, as the Gaussian ``N(m_k, v_k + r)``
with ``m_k, v_k`` the smoothed position mean and variance at the removed sample and ``r``
the measurement variance. The score of a model is the sum of the log predictive
densities of all removed samples over both halves and all markers (in nats). The adaptive
model fits its interval intensities and its noise to each half anew (they never see the
samples they are judged on); a stationary model keeps the two noise levels fitted to the
whole record (fitting two numbers to the held-out samples too gains it about a nat).

The estimate is the average of the models with weights ``exp(score - max score)``
(normalised; pseudo Bayesian model averaging): a model ahead by a few nats takes
practically all the weight, a near tie is averaged, and the spread between the models
enters the variance. A model that follows noise, or one that blurs a burst, predicts the
removed neighbours badly. The rule has no threshold and no setting.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .pool import map_threads

__all__ = ["held_out_log_density", "CANDIDATES"]

#: The models ``model="select"`` compares.
CANDIDATES: tuple[str, ...] = ("white-jerk", "constant-acceleration", "white-snap", "adaptive")


def held_out_log_density(
    z: np.ndarray, fit: Callable[[np.ndarray, int], tuple[np.ndarray, np.ndarray, float]]
) -> float:
    """Log predictive density (nats) of every other sample from a fit to the rest, both ways.

    Parameters
    ----------
    z : numpy.ndarray, shape (N,)
        Marker samples in m (NaN = missing; missing samples are not predicted).
    fit : callable
        ``fit(z_half, first) -> (mean, variance, r)``: smoothed position means (m) and
        variances (m^2) at every sample, shape (N,), and the measurement variance (m^2)
        fitted to ``z_half`` (``z`` with every sample but ``first, first + 2, ...`` set to
        NaN; ``first`` is 0 or 1).

    Returns
    -------
    float
        Sum over the odd samples predicted from the even ones and the even samples
        predicted from the odd ones.
    """
    idx = np.arange(z.size)

    def half(parity: int) -> float:
        kept = idx % 2 == parity
        mean, var, r = fit(np.where(kept, z, np.nan), parity)
        test = ~kept & ~np.isnan(z)
        s2 = var[test] + r
        return -0.5 * float(np.sum(np.log(2 * np.pi * s2) + (z[test] - mean[test]) ** 2 / s2))

    total = 0.0
    for value in map_threads(half, 2, z.size):  # the two halves are fitted independently
        total += value
    return total

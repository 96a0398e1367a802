"""Smooth input protocols for checking eqs. 8-9 on simulated records.

Steps cannot be followed by any sampled motion (the muscle answers a force step within
1e-8 s), so the check ``P_a = P_p - P_ext`` of eq. 7 uses forces that rise smoothly.
"""

from __future__ import annotations

import numpy as np

__all__ = ["smooth_step", "smooth_protocol"]


def smooth_step(t: np.ndarray, t_on: float, rise: float, amplitude: float) -> np.ndarray:
    """A C2 step: 0 before ``t_on``, ``amplitude`` after ``t_on + rise``.

    The rise is ``amplitude * (3 s^2 - 2 s^3)^2`` in ``s = (t - t_on)/rise``.

    Parameters
    ----------
    t : numpy.ndarray
        Times in s.
    t_on : float
        Start of the rise in s.
    rise : float
        Duration of the rise in s.
    amplitude : float
        Final value (N).

    Returns
    -------
    numpy.ndarray
        The step at ``t``.
    """
    s = np.clip((np.asarray(t, dtype=float) - t_on) / rise, 0.0, 1.0)
    return amplitude * (s * s * (3.0 - 2.0 * s)) ** 2


def smooth_protocol(t: np.ndarray) -> dict[str, np.ndarray]:
    """Inputs of the unbalanced model, rising smoothly like figure C's steps.

    Parameters
    ----------
    t : numpy.ndarray
        Times in s.

    Returns
    -------
    dict of str to numpy.ndarray
        ``P_ext, P11, P12, P2, P31, P32`` in N.
    """
    return {
        "P_ext": smooth_step(t, 0.01, 0.05, 30.0),
        "P11": smooth_step(t, 0.02, 0.1, 5.0),
        "P12": smooth_step(t, 0.02, 0.1, 4.0),
        "P2": smooth_step(t, 0.03, 0.1, 10.0),
        "P31": smooth_step(t, 0.02, 0.05, 5.0),
        "P32": smooth_step(t, 0.04, 0.1, 6.0),
    }

"""The load signal of the fit: as recorded, or smoothed where the protocol holds it.

A dynamometer's noise enters an output-error fit through the model: simulated with the
noisy load, the markers carry its low-pass filtered copy (for a soft belly part a few
hundredths of a millimetre for 2 % noise), coloured and common to the markers, which both
inflates the residuals and biases the damping (errors in the input variable). Where the
load is held (the plateaus of :mod:`myochain.identification.segmentation`) its true value
is constant, so each plateau is replaced by its mean (noise reduced by the square root of
its length); the transitions between plateaus keep their shape and are smoothed by a
quadratic Savitzky-Golay filter over about 20 ms. Which of the two describes the markers
better is decided by the likelihood (:mod:`myochain.identification.selection`).
"""

from __future__ import annotations

import numpy as np
import scipy.signal

__all__ = ["smoothed_load", "load_is_noisy"]

#: Width of the smoothing of the transitions, s.
_WINDOW = 0.02


def load_is_noisy(noise: float, P: np.ndarray) -> bool:
    """Whether the load's noise level (N) is above the rounding of its samples.

    Parameters
    ----------
    noise : float
        Noise level of ``P`` (third differences), N.
    P : numpy.ndarray
        The load samples, N.

    Returns
    -------
    bool
    """
    return bool(noise > 1e-9 * max(float(np.ptp(P)), float(np.max(np.abs(P))), 1e-300))


def smoothed_load(P: np.ndarray, plateaus: list[tuple[int, int, float]], dt: float) -> np.ndarray:
    """The load with each plateau at its mean and the transitions smoothed.

    Parameters
    ----------
    P : numpy.ndarray, shape (N,)
        Recorded load, N.
    plateaus : list of (int, int, float)
        Sample ranges of the plateaus (their levels are recomputed as means).
    dt : float
        Sampling interval, s.

    Returns
    -------
    numpy.ndarray, shape (N,)
        The smoothed load, N.
    """
    out = np.array(P, dtype=float)
    for a, b, _ in plateaus:
        out[a:b] = np.mean(P[a:b])
    edges = [0] + [v for a, b, _ in plateaus for v in (a, b)] + [P.size]
    half = max(1, int(round(0.5 * _WINDOW / dt)))
    for a, b in zip(edges[::2], edges[1::2], strict=True):  # the gaps between plateaus
        n = b - a
        if n < 3:
            continue
        # pad with the neighbouring values so that the filter sees the corners
        lo, hi = max(0, a - half), min(P.size, b + half)
        seg = np.concatenate([out[lo:a], P[a:b], out[b:hi]])
        w = min(2 * half + 1, seg.size - (1 - seg.size % 2))
        if w < 5:
            continue
        smooth = scipy.signal.savgol_filter(seg, w, 2, mode="interp")
        out[a:b] = smooth[a - lo : a - lo + n]
    return out

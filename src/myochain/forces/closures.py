"""Closures that fix P2 of the unbalanced model (eq. 7; DESIGN.md section 5).

Lines 2-5 of eq. 7 fix ``P11 = f1``, ``P32 = -f4``, ``P2 - P12 = f2`` and ``P31 - P2 = f3``;
``(P12, P2, P31) += delta`` changes nothing, so ``P2`` needs an explicit closure:

* ``"least-imbalance"``: ``P2 = (f1 + f2 - f3 - f4) / 2``, the minimiser of
  ``(P11 - P12)^2 + (P31 - P32)^2``; equal to the balanced solution of eq. 5 whenever it
  exists.
* ``"emg"``: ``P2 = s e2(t)``, the EMG envelope of part III (column ``emg2``) scaled by
  the ``s`` that minimises the same imbalance summed over the record,
  ``s = sum e2 (f1 + f2 - f3 - f4) / (2 sum e2^2)``: the EMG gives the time course, the
  mechanics the scale.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._validation import as_signals
from ..errors import ParameterError

__all__ = [
    "Closure",
    "LEAST_IMBALANCE",
    "elements_from_p2",
    "least_imbalance",
    "emg_closure",
    "emg_envelope",
    "element_map",
]

Closure = Literal["least-imbalance", "emg"]

#: ``P2 = LEAST_IMBALANCE @ f`` (least-imbalance closure).
LEAST_IMBALANCE = np.array([0.5, 0.5, -0.5, -0.5])
LEAST_IMBALANCE.setflags(write=False)


def elements_from_p2(f: np.ndarray, P2: np.ndarray) -> dict[str, np.ndarray]:
    """Element forces of eq. 7 from the nodal forces and a chosen P2.

    Parameters
    ----------
    f : numpy.ndarray, shape (4, N)
        Nodal forces ``f1..f4`` in N.
    P2 : numpy.ndarray, shape (N,)
        The chosen ``P2`` in N.

    Returns
    -------
    dict of str to numpy.ndarray
        ``P11, P12, P2, P31, P32`` in N.

    Raises
    ------
    ParameterError
        If ``f`` is not (4, N) or ``P2`` not (N,), or a value is infinite.
    """
    f = as_signals(f, "f", rows=4, allow_nan=True)
    P2 = as_signals(P2, "P2", samples=f.shape[1], allow_nan=True)
    return {
        "P11": f[0],
        "P12": P2 - f[1],
        "P2": P2,
        "P31": f[2] + P2,
        "P32": -f[3],
    }


def element_map() -> np.ndarray:
    """Matrix of the least-imbalance closure.

    Returns
    -------
    numpy.ndarray, shape (5, 4)
        Maps ``f1..f4`` onto ``P11, P12, P2, P31, P32``.
    """
    c = LEAST_IMBALANCE
    e = np.eye(4)
    return np.vstack([e[0], c - e[1], c, c + e[2], -e[3]])


def least_imbalance(f: np.ndarray) -> dict[str, np.ndarray]:
    """Element forces of eq. 7 with the least-imbalance closure.

    Parameters
    ----------
    f : numpy.ndarray, shape (4, N)
        Nodal forces ``f1..f4`` in N.

    Returns
    -------
    dict of str to numpy.ndarray
        ``P11, P12, P2, P31, P32`` in N, with ``P2 = (f1 + f2 - f3 - f4)/2``.

    Raises
    ------
    ParameterError
        If ``f`` is not (4, N) or a value is infinite.
    """
    f = as_signals(f, "f", rows=4, allow_nan=True)
    return elements_from_p2(f, LEAST_IMBALANCE @ f)


def emg_envelope(
    emg: np.ndarray, dt: float, *, cutoff: float = 6.0, name: str = "emg"
) -> np.ndarray:
    """Linear envelope of an EMG signal: full-wave rectified, zero-phase low-passed.

    A signal whose negative excursions stay below a tenth of its peak is taken as an
    envelope already (rounding, offsets) and only low-passed.
    Missing samples (NaN) are filled by linear interpolation before filtering.

    Parameters
    ----------
    emg : numpy.ndarray, shape (N,)
        EMG samples (any unit).
    dt : float
        Sampling interval in s.
    cutoff : float
        Low-pass cut-off in Hz (second-order Butterworth, run forwards and backwards).
    name : str
        Name used in error messages.

    Returns
    -------
    numpy.ndarray, shape (N,)
        The envelope (unit of ``emg``), non-negative.
    """
    import scipy.signal

    x = as_signals(emg, name, allow_nan=True)
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt must be finite and positive (s), got {dt!r}")
    ok = np.isfinite(x)
    if not ok.any():
        raise ParameterError(f"{name} has no finite samples")
    if not ok.all():
        idx = np.arange(x.size)
        x = np.interp(idx, idx[ok], x[ok])
    if x.min() < -0.1 * np.abs(x).max():  # raw EMG: full-wave rectify about its mean
        x = np.abs(x - x.mean())
    nyq = 0.5 / dt
    if not (0 < cutoff < nyq):
        raise ParameterError(f"cutoff must lie in (0, {nyq:g}) Hz, got {cutoff!r}")
    sos = scipy.signal.butter(2, cutoff / nyq, output="sos")
    return np.clip(scipy.signal.sosfiltfilt(sos, x, padlen=min(x.size - 1, 9)), 0.0, None)


def emg_closure(f: np.ndarray, envelope: np.ndarray) -> tuple[dict[str, np.ndarray], float]:
    """Element forces with ``P2`` shaped by the part-III EMG envelope (see module notes).

    Parameters
    ----------
    f : numpy.ndarray, shape (4, N)
        Nodal forces ``f1..f4`` in N.
    envelope : numpy.ndarray, shape (N,)
        EMG envelope of part III (any unit).

    Returns
    -------
    forces : dict
        ``P11, P12, P2, P31, P32`` in N.
    scale : float
        ``s`` in N per envelope unit.

    Raises
    ------
    ParameterError
        If ``f`` is not (4, N), the envelope not (N,) and finite, or zero.
    """
    f = as_signals(f, "f", rows=4)
    e = as_signals(envelope, "envelope", samples=f.shape[1])
    den = float(e @ e)
    if den <= 0:
        raise ParameterError("EMG envelope of part III is zero; cannot scale P2 by it")
    s = float(e @ (LEAST_IMBALANCE @ f)) / den
    return elements_from_p2(f, s * e), s

"""Plausibility of marker displacements: a column in mm, or positions instead of displacements.

The muscle's markers ``x0..x4`` are displacements from the rest position, in m. Two
mistakes give numbers that every estimator accepts and that are wrong by a factor of a
thousand: one column (or the whole file) in mm, and absolute positions (lab coordinates)
where displacements belong. Neither can be told from the data with certainty, so
:func:`marker_scale_warnings` says, in one line each, when a recording looks like one of
them:

* **one marker out of scale with the others**: its range (max - min over the record) is
  more than :data:`RANGE_RATIO` times the median range of the other markers (the nodes
  of one muscle move by comparable amounts: in the paper's figure C the ranges of
  ``x0..x4`` are 0.8-24 mm, at most 1.3 times their median; the tendon's marker next to
  the origin moves least, so one in mm moves 40 times as far as the others' median);
* **displacements beyond a muscle's reach**: a marker reaches more than
  :data:`MAX_DISPLACEMENT` from the rest position (a muscle's nodes move by millimetres
  to centimetres; a soft synthetic one, K = 1000 N/m per part under 30 N, by 16 cm;
  displacements of a few millimetres written in mm read as metres, and lab coordinates
  are of that order too). Sub-millimetre displacements in mm stay below it: the first
  rule, or the forces' and the fit's own checks, must catch those.

A third mistake is a reference frame under load (:func:`reference_load_warning`): the
readers of C3D and TRC files take displacements from a reference frame (the first one
unless told otherwise), and a CSV file zeroed by hand has one too. The model's zero is the
unloaded rest position, so a trial cropped or zeroed while the muscle carried a load gives
forces off by that load throughout. When all five markers are exactly zero at one sample
and ``P_ext`` there is more than :data:`LOAD_FRACTION` of its largest magnitude, the
recording says so.

The lines are warnings, not errors: a recording of an unusual muscle may be right.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..signals import POSITIONS

__all__ = [
    "LOAD_FRACTION",
    "MAX_DISPLACEMENT",
    "RANGE_RATIO",
    "marker_scale_warnings",
    "recording_scale_warnings",
    "reference_load_warning",
]

#: Largest displacement from rest (m) taken as plausible for a marker of one muscle.
MAX_DISPLACEMENT = 1.0
#: Ratio of one marker's range to the median range of the others above which it is named.
RANGE_RATIO = 20.0
#: Share of the largest ``|P_ext|`` above which the load at the markers' zero frame is named.
LOAD_FRACTION = 0.05


def marker_scale_warnings(names: Sequence[str], markers: np.ndarray) -> list[str]:
    """Warning lines for markers whose scale suggests mm or absolute positions.

    Parameters
    ----------
    names : sequence of str
        Marker names, one per row of ``markers``.
    markers : numpy.ndarray, shape (n, N)
        Displacements in m (NaN = missing).

    Returns
    -------
    list of str
        At most two lines (empty for a plausible recording): the markers out of scale with
        the others, and the largest displacement when it is beyond
        :data:`MAX_DISPLACEMENT`.
    """
    X = np.atleast_2d(np.asarray(markers, dtype=float))
    names = list(names)
    finite = np.isfinite(X)
    rows = [i for i in range(X.shape[0]) if finite[i].any()]
    if not rows:
        return []
    span = {i: float(np.ptp(X[i, finite[i]])) for i in rows}
    reach = {i: float(np.max(np.abs(X[i, finite[i]]))) for i in rows}
    out = []
    odd = []
    for i in rows:
        others = [span[j] for j in rows if j != i]
        ref = float(np.median(others)) if others else 0.0
        if ref > 0 and span[i] > RANGE_RATIO * ref:
            odd.append(f"{names[i]} ({span[i] / ref:.3g}x)")
    if odd:
        which = "marker " + odd[0] if len(odd) == 1 else "markers " + ", ".join(odd)
        out.append(
            f"{which} out of scale: {'it' if len(odd) == 1 else 'each'} moves more than {RANGE_RATIO:g} times as far as the "
            "other markers (the median of their ranges); a column in mm? Markers must be in m"
        )
    far = max(rows, key=lambda i: reach[i])
    if reach[far] > MAX_DISPLACEMENT and not odd:
        out.append(
            f"marker {names[far]} reaches {reach[far]:.3g} m from rest, beyond a muscle's "
            f"{MAX_DISPLACEMENT:g} m: markers are displacements from the rest position in "
            "m; a file in mm (divide by 1000), or absolute positions (subtract the rest "
            "position)?"
        )
    return out


def recording_scale_warnings(recording: Any) -> list[str]:
    """:func:`marker_scale_warnings` of the markers ``x0..x4`` a recording has.

    Parameters
    ----------
    recording : Recording
        Any object with ``name in recording`` and ``recording[name]`` (m).

    Returns
    -------
    list of str
    """
    names = [n for n in POSITIONS if n in recording]
    if not names:
        return []
    return marker_scale_warnings(names, np.vstack([np.asarray(recording[n], float) for n in names]))


def reference_load_warning(t: np.ndarray, markers: np.ndarray, P_ext: np.ndarray) -> str | None:
    """A warning line when the markers' zero frame carries a load, else None.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times in s.
    markers : numpy.ndarray, shape (n, N)
        Displacements in m (NaN = missing).
    P_ext : numpy.ndarray, shape (N,)
        External force in N.

    Returns
    -------
    str or None
        The line, for the first sample at which every marker is exactly zero (the frame
        the displacements were taken from) when ``|P_ext|`` there exceeds
        :data:`LOAD_FRACTION` of its largest magnitude; None otherwise.
    """
    X = np.atleast_2d(np.asarray(markers, dtype=float))
    P = np.asarray(P_ext, dtype=float)
    zero = np.flatnonzero(np.all(X == 0.0, axis=0))
    top = float(np.max(np.abs(P))) if P.size else 0.0
    if zero.size == 0 or not (top > 0):
        return None
    k = int(zero[0])
    load = float(P[k])
    if abs(load) <= LOAD_FRACTION * top:
        return None
    return (
        f"the markers are all zero at t = {float(t[k]):.4g} s (the frame their displacements "
        f"are taken from), where P_ext is {load:.3g} N ({100 * abs(load) / top:.0f} % of its "
        "largest): their zero must be the unloaded rest position, or every force comes out "
        "off by that frame's load; take them from a frame at rest (--reference-frame N for "
        "C3D and TRC files) or subtract the rest positions"
    )

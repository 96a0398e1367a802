"""From 3-D marker trajectories to the model's displacements ``x0..x4``.

Real markers move in 3-D. The model has one axis, the muscle's line
of action, with positive x pointing towards the origin. :func:`project_markers` takes the
marker trajectories (in m), a :class:`MarkerMap` naming which marker is ``x0..x4`` (and,
optionally, which marks the origin), projects them onto the line of action and returns
displacements from a reference frame, positive towards the origin.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._messages import listing
from ..errors import MappingError, ParameterError, ParameterTypeError, RecordingError
from ..signals import POSITIONS

__all__ = [
    "MarkerMap",
    "project_markers",
    "marker_columns",
    "literal_marker_map",
    "LENGTH_UNITS",
    "length_scale",
]

#: Length units found in marker files, with their factor to metres.
LENGTH_UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 1e-2,
    "mm": 1e-3,
    "um": 1e-6,
    "µm": 1e-6,
    "meters": 1.0,
    "metres": 1.0,
    "millimeters": 1e-3,
    "millimetres": 1e-3,
}


def length_scale(unit: str, where: str) -> float:
    """Factor that converts lengths in ``unit`` to metres.

    Parameters
    ----------
    unit : str
        Unit as written in the file (``"mm"``, ``"m"``, ...; case and blanks ignored).
    where : str
        File and field, for the error message.

    Returns
    -------
    float
        Metres per ``unit``.

    Raises
    ------
    RecordingError
        If the unit is not a length unit.
    """
    key = unit.strip()
    key = key if key in LENGTH_UNITS else key.lower()
    try:
        return LENGTH_UNITS[key]
    except KeyError:
        raise RecordingError(
            f"{where}: unknown length unit {unit!r}; expected one of {listing(LENGTH_UNITS, 4)}"
        ) from None


@dataclass(frozen=True)
class MarkerMap:
    """Which labelled marker is which point of the model.

    Parameters
    ----------
    x0, x1, x2, x3, x4 : str
        Labels of the markers at the five masses, from the insertion (``x0``) to the
        origin end of the belly (``x4``).
    origin : str, optional
        Label of a marker on the origin bone (the model's ground). When given, every
        marker is taken relative to it (so that motion of the whole limb cancels) and the
        line of action, unless ``axis`` is given, runs from ``x0`` to ``origin``.
    axis : sequence of 3 floats, optional
        Direction of the line of action in the file's coordinates, pointing from the
        insertion towards the origin. Default: from ``x0`` to ``origin`` (or to ``x4``
        without an origin marker) at the reference frame.
    reference_frame : int
        Frame (0-based) whose positions define zero displacement.

    Examples
    --------
    >>> MarkerMap.from_string("x0=INS,x1=B1,x2=B2,x3=B3,x4=B4,origin=ORI").origin
    'ORI'
    """

    x0: str
    x1: str
    x2: str
    x3: str
    x4: str
    origin: str | None = None
    axis: tuple[float, float, float] | None = None
    reference_frame: int = 0

    def __post_init__(self) -> None:
        labels = self.labels
        for name, label in zip((*POSITIONS, "origin"), labels, strict=False):
            if not isinstance(label, str) or not label:
                raise ParameterError(f"MarkerMap.{name} must be a marker label, got {label!r}")
        if self.origin is not None and (not isinstance(self.origin, str) or not self.origin):
            raise ParameterError(f"MarkerMap.origin must be a marker label, got {self.origin!r}")
        dupes = sorted({lab for lab in labels if labels.count(lab) > 1})
        if dupes:
            raise ParameterError(f"MarkerMap names marker(s) {dupes} more than once")
        if self.axis is not None:
            axis = np.asarray(self.axis, dtype=float)
            if axis.shape != (3,) or not np.all(np.isfinite(axis)) or not np.any(axis):
                raise ParameterError(
                    f"MarkerMap.axis must be 3 finite numbers, not all zero, got {self.axis!r}"
                )
            object.__setattr__(self, "axis", tuple(float(a) for a in axis))
        if isinstance(self.reference_frame, bool) or not isinstance(
            self.reference_frame, (int, np.integer)
        ):
            raise ParameterError(
                f"MarkerMap.reference_frame must be an int, got {self.reference_frame!r}"
            )

    @property
    def labels(self) -> list[str]:
        """Marker labels used: ``x0..x4`` then the origin (if any)."""
        out = [self.x0, self.x1, self.x2, self.x3, self.x4]
        return out if self.origin is None else [*out, self.origin]

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, object]) -> MarkerMap:
        """Build from a mapping such as ``{"x0": "INS", ..., "origin": "ORI"}``."""
        known = {*POSITIONS, "origin", "axis", "reference_frame"}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise ParameterError(
                f"marker map has unknown key(s) {unknown}; expected {sorted(known)}"
            )
        missing = [n for n in POSITIONS if n not in mapping]
        if missing:
            raise ParameterError(f"marker map lacks {missing}; it must name x0..x4")
        return cls(**mapping)  # type: ignore[arg-type]

    @classmethod
    def from_string(cls, text: str) -> MarkerMap:
        """Parse ``"x0=INS,x1=B1,...,origin=ORI"`` (as given on the command line).

        ``axis=ax:ay:az`` and ``reference_frame=N`` are accepted too.
        """
        mapping: dict[str, object] = {}
        for item in text.split(","):
            key, sep, value = item.partition("=")
            key, value = key.strip(), value.strip()
            if not sep or not key or not value:
                raise ParameterError(f"marker map item {item!r} must look like x0=LABEL")
            if key == "axis":
                try:
                    mapping[key] = tuple(float(v) for v in value.split(":"))
                except ValueError:
                    raise ParameterError(f"marker map axis {value!r} must be ax:ay:az") from None
            elif key == "reference_frame":
                try:
                    mapping[key] = int(value)
                except ValueError:
                    raise ParameterError(
                        f"marker map reference_frame {value!r} must be an integer"
                    ) from None
            else:
                mapping[key] = value
        return cls.from_mapping(mapping)


def project_markers(
    positions: Mapping[str, object],
    markers: MarkerMap,
    *,
    source: str = "recording",
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Project 3-D marker trajectories onto the line of action as displacements.

    Parameters
    ----------
    positions : mapping of str to array_like, shape (N, 3)
        Marker label to trajectory in m (NaN marks a missing sample).
    markers : MarkerMap
        Which marker is which point, the origin marker, the axis and the reference frame.
    source : str
        Name of the recording, for error messages.

    Returns
    -------
    displacements : dict of str to numpy.ndarray
        ``x0..x4`` in m, ``x_k(t) = (r_k(t) - r_k(t_ref)) . e`` where ``r_k`` is the position
        (relative to the origin marker, if any) and ``e`` the unit vector of the line of
        action pointing towards the origin. So positive x points towards the origin and a
        pull on the insertion gives negative displacements (the sign convention of the documentation). A missing
        sample stays NaN.
    axis : numpy.ndarray, shape (3,)
        The unit vector ``e`` used.

    Raises
    ------
    MappingError
        If a named marker is absent, the reference frame is out of range or a marker
        needed there is missing, or the line of action has zero length (its ``field``
        names the part of the mapping to change).
    RecordingError
        If a trajectory has the wrong shape.
    """
    if not isinstance(markers, MarkerMap):
        raise ParameterTypeError(f"markers must be a MarkerMap, got {type(markers).__name__}")
    missing = [lab for lab in markers.labels if lab not in positions]
    if missing:
        raise MappingError(
            f"{source}: marker(s) {listing(missing, 2)} not in the file (it has "
            f"{listing(positions, 2)})",
            field="markers",
        )
    traj: dict[str, np.ndarray] = {}
    for lab in markers.labels:
        arr = np.asarray(positions[lab], dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise RecordingError(
                f"{source}: marker {lab!r} must have shape (N, 3), got {arr.shape}"
            )
        traj[lab] = arr
    n = traj[markers.x0].shape[0]
    ref = int(markers.reference_frame)
    if not -n <= ref < n:
        raise MappingError(
            f"{source}: reference frame {ref} is out of range for {n} frame(s)",
            field="reference_frame",
        )
    if markers.origin is not None:
        base = traj[markers.origin]
        rel = {lab: traj[lab] - base for lab in markers.labels[:5]}
    else:
        rel = {lab: traj[lab] for lab in markers.labels[:5]}
    for lab in markers.labels:
        if np.isnan(traj[lab][ref]).any():
            present = np.flatnonzero(~np.isnan(traj[lab]).any(axis=1))
            first = f"; its first frame present is {int(present[0])}" if present.size else ""
            raise MappingError(
                f"{source}, frame {ref}: marker {lab!r} is missing at the reference frame{first}",
                field="reference_frame",
            )
    if markers.axis is not None:
        axis = np.asarray(markers.axis, dtype=float)
    elif markers.origin is not None:
        axis = -rel[markers.x0][ref]  # from x0 to the origin marker
    else:
        axis = traj[markers.x4][ref] - traj[markers.x0][ref]
    norm = float(np.linalg.norm(axis))
    if not norm > 0:
        raise MappingError(
            f"{source}, frame {ref}: the line of action has zero length "
            "(x0 coincides with the origin marker); give the axis",
            field="axis",
        )
    e = axis / norm
    out = {
        name: (rel[lab] - rel[lab][ref]) @ e
        for name, lab in zip(POSITIONS, markers.labels[:5], strict=True)
    }
    return out, e


def literal_marker_map(
    labels: list[str],
    *,
    axis: tuple[float, float, float] | None = None,
    reference_frame: int = 0,
) -> MarkerMap | None:
    """The marker map of a file whose markers are labelled ``x0..x4``, if it is one.

    Parameters
    ----------
    labels : list of str
        The file's marker labels.
    axis : sequence of 3 floats, optional
        Line of action (default: from ``x0`` to ``x4`` at the reference frame).
    reference_frame : int
        Frame (0-based) of zero displacement.

    Returns
    -------
    MarkerMap or None
        ``MarkerMap("x0", ..., "x4")`` (no origin marker) if every one of ``x0..x4`` is a
        label, else None.
    """
    if not all(name in labels for name in POSITIONS):
        return None
    return MarkerMap(*POSITIONS, axis=axis, reference_frame=reference_frame)


def marker_columns(
    positions: Mapping[str, np.ndarray],
    markers: MarkerMap | None,
    *,
    source: str = "recording",
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, object]]:
    """Recording columns for 3-D markers: ``x0..x4`` if mapped, and every coordinate.

    Parameters
    ----------
    positions : mapping of str to numpy.ndarray, shape (N, 3)
        Marker label to trajectory in m.
    markers : MarkerMap or None
        Which markers are ``x0..x4``; without it, the markers labelled ``x0..x4`` if the
        file has them (:func:`literal_marker_map`), else no displacements.
    source : str
        Name of the recording, for error messages.

    Returns
    -------
    displacements : dict of str to numpy.ndarray
        ``x0..x4`` in m (empty without a marker map).
    coordinates : dict of str to numpy.ndarray
        ``<label>_X``, ``<label>_Y``, ``<label>_Z`` in m (file coordinates) for every
        marker, in file order.
    metadata : dict
        ``marker_map``, ``line_of_action`` (unit vector) and ``reference_frame`` when
        mapped.
    """
    disp: dict[str, np.ndarray] = {}
    meta: dict[str, object] = {}
    if markers is None:
        markers = literal_marker_map(list(positions))
    if markers is not None:
        disp, e = project_markers(positions, markers, source=source)
        meta["marker_map"] = ",".join(
            f"{k}={v}" for k, v in zip((*POSITIONS, "origin"), markers.labels, strict=False)
        )
        meta["line_of_action"] = " ".join(repr(float(v)) for v in e)
        meta["reference_frame"] = int(markers.reference_frame)
    coords: dict[str, np.ndarray] = {}
    for label, xyz in positions.items():
        for j, axis in enumerate("XYZ"):
            coords[f"{label}_{axis}"] = np.asarray(xyz, dtype=float)[:, j]
    return disp, coords, meta

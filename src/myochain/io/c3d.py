"""C3D motion-capture files, read through ezc3d (optional extra ``myochain[c3d]``).

Markers (``POINT`` data, usually in mm) are converted to m and, given a
:class:`~myochain.io.projection.MarkerMap`, projected onto the muscle's line of action.
Analog channels (``ANALOG`` data, sampled at a multiple of the marker rate) carry the
dynamometer force ``P_ext`` and the EMG; channels are named by their ``ANALOG:LABELS``.
ezc3d returns analog values already scaled (``ANALOG:SCALE``, ``GEN_SCALE``, ``OFFSET``),
in the units of ``ANALOG:UNITS``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._messages import listing
from .._validation import check_choice
from ..errors import MappingError, ParameterError, RecordingError
from ..signals import POSITIONS
from ._c3d_layout import check_c3d_layout
from .projection import MarkerMap, length_scale, marker_columns
from .recording import Recording

__all__ = [
    "read_c3d",
    "load_c3d",
    "c3d_recording",
    "C3DContents",
    "FORCE_UNITS",
    "VOLTAGE_UNITS",
    "SELF_MAPPED",
]

#: Force units of analog channels, with their factor to N.
FORCE_UNITS: dict[str, float] = {"N": 1.0, "kN": 1e3, "mN": 1e-3}
#: Voltage units (EMG), with their factor to V.
VOLTAGE_UNITS: dict[str, float] = {"V": 1.0, "mV": 1e-3, "uV": 1e-6, "µV": 1e-6}
#: Recording columns that an analog channel of the same label gives without a mapping.
SELF_MAPPED = ("P_ext", "emg1", "emg2", "emg3")


def _import_ezc3d() -> Any:
    try:
        import ezc3d
    except ImportError:
        raise ImportError(
            "reading C3D files needs ezc3d: pip install ezc3d (or '.[c3d]' in a clone of myochain)"
        ) from None
    return ezc3d


def _values(params: Mapping[str, Any], group: str, name: str) -> list[Any]:
    try:
        value = params[group][name]["value"]
    except KeyError:
        return []
    return list(np.asarray(value).ravel()) if not isinstance(value, list) else list(value)


def _flatten_parameters(params: Mapping[str, Any]) -> dict[str, str]:
    """Every C3D parameter as ``"c3d.GROUP.NAME"`` -> JSON text of its value."""
    out: dict[str, str] = {}
    for group, entries in params.items():
        if not isinstance(entries, Mapping):
            continue
        for name, entry in entries.items():
            if name == "__METADATA__" or not isinstance(entry, Mapping) or "value" not in entry:
                continue
            value = entry["value"]
            value = np.asarray(value).tolist() if isinstance(value, np.ndarray) else list(value)
            out[f"c3d.{group}.{name}"] = json.dumps(value)
    return out


def _channel_scale(column: str, unit: str, where: str, label: str) -> float:
    if column == "P_ext":
        if unit in FORCE_UNITS:
            return FORCE_UNITS[unit]
        raise MappingError(
            f"{where}, ANALOG:UNITS of channel {label!r}: P_ext needs a force "
            f"({', '.join(FORCE_UNITS)}), got {unit!r}; give its scale to N (N per "
            f"{unit or 'unit'})",
            field="scale",
        )
    return VOLTAGE_UNITS.get(unit, 1.0)


@dataclass(frozen=True)
class C3DContents:
    """What a C3D file holds, before any mapping.

    Attributes
    ----------
    source : str
        The file.
    labels : list of str
        Marker labels (``POINT:LABELS``).
    positions : dict of str to numpy.ndarray
        Label to trajectory, shape (n_frames, 3), in m; NaN where the file has NaN or marks
        the sample invalid (negative residual).
    residuals : numpy.ndarray or None
        Residuals, shape (n_markers, n_frames) (negative: invalid).
    point_rate : float
        Marker frame rate, Hz.
    point_units : str
        The unit the markers were read in.
    first_frame : int
        The header's first frame number.
    analog_labels, analog_units, analog_descriptions : list of str
        Of the analog channels (``ANALOG:LABELS``, ``UNITS``, ``DESCRIPTIONS``).
    analog_rate : float
        Analog sampling rate, Hz.
    analogs : numpy.ndarray or None
        Analog samples (scaled by ezc3d, in each channel's unit), shape
        (n_channels, ratio * n_frames).
    metadata : dict
        Every C3D parameter as ``c3d.GROUP.NAME`` (JSON text), ``point_units``.
    """

    source: str
    labels: list[str]
    positions: dict[str, np.ndarray]
    residuals: np.ndarray | None
    point_rate: float
    point_units: str
    first_frame: int
    analog_labels: list[str]
    analog_units: list[str]
    analog_descriptions: list[str]
    analog_rate: float
    analogs: np.ndarray | None
    metadata: dict[str, Any]

    @property
    def n_frames(self) -> int:
        """Number of marker frames."""
        if self.positions:
            return int(next(iter(self.positions.values())).shape[0])
        if self.analogs is not None and self.analogs.size:
            return int(self.analogs.shape[1] // self.ratio)
        return 0

    @property
    def ratio(self) -> int:
        """Analog samples per marker frame."""
        if not self.analog_labels:
            return 1
        return max(int(round(self.analog_rate / self.point_rate)), 1)


def load_c3d(path: str | os.PathLike[str], *, point_units: str | None = None) -> C3DContents:
    """Read a C3D file's markers (in m) and analog channels, unmapped.

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    point_units : str, optional
        As for :func:`read_c3d`.

    Returns
    -------
    C3DContents

    Raises
    ------
    RecordingError
        If the file is not C3D, ezc3d cannot read it, or its data disagree with its
        header; the message names the file and the field.
    ImportError
        If ezc3d is not installed.
    """
    where = os.fspath(path)
    # The native reader may crash or hang on a file whose declared layout does not fit
    # in its bytes: check the header and the parameter section first.
    layout = check_c3d_layout(where)
    ezc3d = _import_ezc3d()
    try:
        c3d = ezc3d.c3d(where, extract_forceplat_data=False)
    except Exception as exc:  # any failure of the native reader means an unreadable file
        raise RecordingError(f"{where}: ezc3d cannot read the file: {exc}") from None
    params = c3d["parameters"]
    metadata: dict[str, Any] = {"format": "C3D"}
    metadata.update(_flatten_parameters(params))

    # -- markers --------------------------------------------------------------------
    labels = [str(v).strip() for v in _values(params, "POINT", "LABELS")]
    points = np.asarray(c3d["data"]["points"], dtype=float)
    n_frames = points.shape[2] if points.ndim == 3 else 0
    if points.ndim != 3 or points.shape[1] != len(labels):
        raise RecordingError(
            f"{where}, POINT:LABELS: {len(labels)} label(s) for data of shape {points.shape}"
        )
    if n_frames != layout.n_frames:
        raise RecordingError(
            f"{where}: the header declares {layout.n_frames} frame(s), ezc3d read {n_frames}"
        )
    if np.isinf(points[:3]).any():
        j, k = np.argwhere(np.isinf(points[:3]).any(axis=0))[0]
        raise RecordingError(f"{where}, POINT data, frame {k + 1}, marker {labels[j]!r}: infinite")
    file_units = [str(v).strip() for v in _values(params, "POINT", "UNITS")]
    unit = point_units or (file_units[0] if file_units and file_units[0] else "mm")
    metadata["point_units"] = unit
    if point_units is None and not (file_units and file_units[0]):
        metadata["point_units_assumed"] = True
    scale = length_scale(unit, f"{where}, POINT:UNITS")
    point_rate = float(c3d["header"]["points"]["frame_rate"])
    if n_frames and not (np.isfinite(point_rate) and point_rate > 0):
        raise RecordingError(f"{where}, header: point frame rate {point_rate} Hz is not positive")
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)
    residuals = residuals.reshape(len(labels), n_frames) if residuals.size else None
    positions: dict[str, np.ndarray] = {}
    for j, lab in enumerate(labels):
        xyz = scale * points[:3, j, :].T
        if residuals is not None:
            xyz[residuals[j] < 0] = np.nan
        if lab in positions:
            raise RecordingError(f"{where}, POINT:LABELS: duplicated marker label {lab!r}")
        positions[lab] = xyz

    # -- analog -----------------------------------------------------------------------
    alabels = [str(v).strip() for v in _values(params, "ANALOG", "LABELS")]
    aunits = [str(v).strip() for v in _values(params, "ANALOG", "UNITS")]
    aunits += [""] * (len(alabels) - len(aunits))
    adesc = [str(v).strip() for v in _values(params, "ANALOG", "DESCRIPTIONS")]
    adesc += [""] * (len(alabels) - len(adesc))
    analogs = np.asarray(c3d["data"]["analogs"], dtype=float)
    analogs = analogs.reshape(analogs.shape[-2], analogs.shape[-1]) if analogs.size else None
    analog_rate = float(c3d["header"]["analogs"]["frame_rate"]) if alabels else point_rate
    if alabels and not (np.isfinite(analog_rate) and analog_rate > 0):
        raise RecordingError(f"{where}, ANALOG:RATE: {analog_rate} Hz is not positive")
    ratio = int(round(analog_rate / point_rate)) if alabels else 1
    if alabels and (analogs is None or analogs.shape != (len(alabels), ratio * n_frames)):
        raise RecordingError(
            f"{where}, ANALOG: {len(alabels)} channel(s) at {ratio} sample(s) per frame "
            f"for data of shape {None if analogs is None else analogs.shape}"
        )
    if alabels and np.isinf(analogs).any():
        j, k = np.argwhere(np.isinf(analogs))[0]
        raise RecordingError(
            f"{where}, ANALOG data, sample {k + 1}, channel {alabels[j]!r}: infinite"
        )
    dupes = sorted({lab for lab in alabels if alabels.count(lab) > 1})
    if dupes:
        raise RecordingError(
            f"{where}, ANALOG:LABELS: duplicated channel label(s) {listing(dupes)}"
        )
    return C3DContents(
        source=where,
        labels=labels,
        positions=positions,
        residuals=residuals,
        point_rate=point_rate,
        point_units=unit,
        first_frame=int(c3d["header"]["points"]["first_frame"]),
        analog_labels=alabels,
        analog_units=aunits[: len(alabels)],
        analog_descriptions=adesc[: len(alabels)],
        analog_rate=analog_rate,
        analogs=analogs,
        metadata=metadata,
    )


def read_c3d(
    path: str | os.PathLike[str],
    markers: MarkerMap | None = None,
    analog: Mapping[str, str] | None = None,
    *,
    rate: Literal["points", "analog"] = "points",
    point_units: str | None = None,
    analog_scale: Mapping[str, float] | None = None,
    require: tuple[str, ...] = (),
) -> Recording:
    """Read a C3D file into a :class:`~myochain.io.Recording`.

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    markers : MarkerMap, optional
        Which markers are ``x0..x4`` (and the origin): the recording then has the model's
        displacements ``x0..x4`` in m, positive towards the origin. Without it, markers
        labelled ``x0..x4`` are used if the file has them.
    analog : mapping of str to str, optional
        Recording column to analog channel label, e.g. ``{"P_ext": "Force", "emg1":
        "EMG.BF"}``. ``P_ext`` must be a force channel (N, kN or mN, converted to N) unless
        ``analog_scale`` gives its factor; EMG in V, mV or uV is converted to V. A channel
        labelled ``P_ext``, ``emg1``, ``emg2`` or ``emg3`` gives that column without an
        entry (:data:`SELF_MAPPED`).
    rate : {"points", "analog"}
        Time base: the marker frame rate (each analog channel averaged over the samples of
        a frame) or the analog rate (markers interpolated linearly between frames).
    point_units : str, optional
        Marker unit if the file's ``POINT:UNITS`` is missing or wrong; the file's unit by
        default, and mm (the rule in motion capture) if it has none.
    analog_scale : mapping of str to float, optional
        Factor to SI for a mapped column, overriding the unit (e.g. N per V of a
        dynamometer's amplifier).
    require : tuple of str
        Columns that must be present.

    Returns
    -------
    Recording
        ``t`` in s from 0; ``x0..x4`` (if mapped), the mapped analog columns (SI),
        ``<label>_X/_Y/_Z`` (m) and ``<label>_residual`` for every marker (NaN where the
        marker is invalid), and every unmapped analog channel as ``analog.<label>`` (its
        own unit). Metadata: every C3D parameter as ``c3d.GROUP.NAME`` (JSON text), the
        rates, the first frame, the units used.

    Raises
    ------
    RecordingError
        If the file is not C3D or ezc3d cannot read it, or a unit cannot be converted; the
        message names the file and the field.
    MappingError
        If a mapped marker or channel is absent, or ``P_ext`` is not in a force unit and
        has no scale (its ``field`` names the part of the mapping to change).
    ImportError
        If ezc3d is not installed.
    """
    check_choice(rate, "rate", ("points", "analog"))
    contents = load_c3d(path, point_units=point_units)
    return c3d_recording(
        contents, markers, analog, rate=rate, analog_scale=analog_scale, require=require
    )


def c3d_recording(
    contents: C3DContents,
    markers: MarkerMap | None = None,
    analog: Mapping[str, str] | None = None,
    *,
    rate: Literal["points", "analog"] = "points",
    analog_scale: Mapping[str, float] | None = None,
    require: tuple[str, ...] = (),
) -> Recording:
    """The recording of a C3D file's contents, with its marker and channel maps.

    Parameters
    ----------
    contents : C3DContents
        From :func:`load_c3d`.
    markers : MarkerMap, optional
        As for :func:`read_c3d`.
    analog : mapping of str to str, optional
        As for :func:`read_c3d`.
    rate : {"points", "analog"}
        As for :func:`read_c3d`.
    analog_scale : mapping of str to float, optional
        As for :func:`read_c3d`.
    require : tuple of str
        Columns that must be present.

    Returns
    -------
    Recording
        As :func:`read_c3d` returns it.
    """
    check_choice(rate, "rate", ("points", "analog"))
    where = contents.source
    alabels, aunits, analogs = contents.analog_labels, contents.analog_units, contents.analogs
    n_frames, ratio, point_rate = contents.n_frames, contents.ratio, contents.point_rate
    positions = dict(contents.positions)
    residuals = contents.residuals
    metadata = dict(contents.metadata)
    mapping = dict(analog or {})
    for col, lab in mapping.items():
        if not isinstance(col, str) or not isinstance(lab, str) or col in ("t", *POSITIONS):
            raise ParameterError(
                f"analog must map column names (not t or x0..x4) to channel labels, "
                f"got {col!r}: {lab!r}"
            )
    for col in SELF_MAPPED:
        if col not in mapping and col in alabels and col not in mapping.values():
            mapping[col] = col
    scales = dict(analog_scale or {})
    unmapped = [col for col in scales if col not in mapping]
    if unmapped:
        raise MappingError(
            f"{where}: a scale is given for {listing(unmapped)}, which no analog channel gives",
            field="analog",
        )
    missing = [lab for lab in mapping.values() if lab not in alabels]
    if missing:
        raise MappingError(
            f"{where}: analog channel(s) {listing(missing, 2)} not in the file (it has "
            f"{listing(alabels, 2)})",
            field="analog",
        )
    by_label = {lab: j for j, lab in enumerate(alabels)}
    mapped_labels = set(mapping.values())
    analog_cols: dict[str, np.ndarray] = {}
    for col, lab in mapping.items():
        j = by_label[lab]
        factor = scales.get(col)
        if factor is None:
            factor = _channel_scale(col, aunits[j], where, lab)
        else:
            metadata[f"analog_scale.{col}"] = float(factor)
        analog_cols[col] = float(factor) * analogs[j]  # type: ignore[index]
        metadata[f"analog_channel.{col}"] = lab
    for lab, j in by_label.items():
        if lab not in mapped_labels:
            analog_cols[f"analog.{lab}"] = analogs[j]  # type: ignore[index]

    # -- common time base ------------------------------------------------------------
    frame_t = np.arange(n_frames) / point_rate
    if rate == "points":
        t = frame_t
        analog_cols = {k: v.reshape(n_frames, ratio).mean(axis=1) for k, v in analog_cols.items()}
    else:
        t = np.arange(ratio * n_frames) / contents.analog_rate
        positions = {
            lab: np.column_stack([np.interp(t, frame_t, xyz[:, a]) for a in range(3)])
            for lab, xyz in positions.items()
        }
        if residuals is not None:
            residuals = np.repeat(residuals, ratio, axis=1)
    columns, coords, meta = marker_columns(positions, markers, source=where)
    metadata.update(meta)
    columns.update(analog_cols)
    columns.update(coords)
    if residuals is not None:
        for j, lab in enumerate(contents.labels):
            columns[f"{lab}_residual"] = residuals[j]
    metadata.update(
        {
            "markers": json.dumps(contents.labels),
            "analog_channels": json.dumps(alabels),
            "rate_hz": 1.0 / (t[1] - t[0]) if t.size > 1 else point_rate,
            "point_rate_hz": point_rate,
            "analog_rate_hz": contents.analog_rate,
            "first_frame": contents.first_frame,
            "length_unit": "m",
        }
    )
    rec = Recording(t, columns, metadata=metadata, source=where)
    rec.require(require)
    return rec

"""One entry point for every recording format, chosen by the file's extension."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping

from .._messages import listing
from ..errors import MappingError, RecordingError
from ..signals import POSITIONS
from .mapping import RecordingMapping
from .projection import MarkerMap
from .recording import Recording, read_recording

__all__ = ["read_any", "READERS", "recording_format"]

#: File extensions understood by :func:`read_any`, with the reader's name.
READERS: dict[str, str] = {".csv": "read_recording", ".trc": "read_trc", ".c3d": "read_c3d"}


def recording_format(path: str | os.PathLike[str]) -> str:
    """The format of a recording file, from its extension.

    Parameters
    ----------
    path : path-like
        The recording file; only its extension is looked at.

    Returns
    -------
    str
        ``"CSV"``, ``"TRC"`` or ``"C3D"``.

    Raises
    ------
    RecordingError
        If the extension is none of ``.csv``, ``.trc``, ``.c3d`` (any case).
    """
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in READERS:
        raise RecordingError(
            f"{os.fspath(path)}: unknown recording format {ext or '(no extension)'!r}; "
            f"expected one of {', '.join(READERS)}"
        )
    return ext[1:].upper()


def read_any(
    path: str | os.PathLike[str],
    mapping: RecordingMapping | Mapping[str, object] | str | os.PathLike[str] | None = None,
    *,
    markers: MarkerMap | None = None,
    analog: Mapping[str, str] | None = None,
    analog_scale: Mapping[str, float] | None = None,
    require: tuple[str, ...] = (),
) -> Recording:
    """Read a recording in CSV, TRC or C3D, chosen by the file extension.

    Parameters
    ----------
    path : path-like
        ``.csv`` (a header row, then one row per sample, SI), ``.trc`` or ``.c3d`` file.
    mapping : RecordingMapping, dict or path-like, optional
        For TRC and C3D: which markers are ``x0..x4``, the axis and reference frame, which
        analog channels are ``P_ext`` and ``emg1..emg3`` and their scales
        (:class:`~myochain.io.mapping.RecordingMapping`, its content, or a mapping file).
        What does not apply to the file's format is not used (a CSV file has its columns;
        a TRC file has no analog channels).
    markers : MarkerMap, optional
        For TRC and C3D: which markers are ``x0..x4``; replaces the mapping's markers.
    analog : mapping of str to str, optional
        For C3D: recording column to analog channel label (e.g. ``{"P_ext": "Force"}``);
        each entry replaces the mapping's.
    analog_scale : mapping of str to float, optional
        For C3D: factor to SI of a mapped column; each entry replaces the mapping's.
    require : tuple of str
        Columns that must be present.

    Returns
    -------
    Recording
        For TRC and C3D, metadata ``mapping`` holds the mapping used (JSON text).

    Raises
    ------
    RecordingError
        If the extension is unknown, or the reader refuses the file.
    MappingError
        If the file lacks what the mapping names, or lacks a required column that a
        mapping would give (``x0..x4`` of a file whose markers are not so labelled,
        ``P_ext`` of a C3D file); its ``field`` names the part of the mapping to set.
    """
    kind = recording_format(path)
    where = os.fspath(path)
    if kind == "CSV":
        return read_recording(path, require=("t", *require))
    m = RecordingMapping.coerce(mapping)
    if markers is not None:
        m = m.updated(RecordingMapping.from_marker_map(markers))
    if analog or analog_scale:
        m = m.updated(RecordingMapping(analog=dict(analog or {}), scale=dict(analog_scale or {})))
    if kind == "TRC":
        from .trc import load_trc, trc_recording

        contents = load_trc(path)
        rec = trc_recording(contents, m.marker_map(contents.labels, where))
        channels: list[str] = []
    else:
        from .c3d import c3d_recording, load_c3d

        c3d = load_c3d(path)
        rec = c3d_recording(c3d, m.marker_map(c3d.labels, where), m.analog, analog_scale=m.scale)
        contents, channels = c3d, c3d.analog_labels  # type: ignore[assignment]
    if m.to_dict():
        rec.metadata["mapping"] = json.dumps(m.to_dict())
    _check_required(rec, kind, contents.labels, channels, require)
    return rec


def _check_required(
    rec: Recording, kind: str, labels: list[str], channels: list[str], require: tuple[str, ...]
) -> None:
    """Say which part of the mapping gives a required column that is missing."""
    missing = [n for n in require if n not in rec]
    where = rec.source
    if not missing:
        return
    if any(n in POSITIONS for n in missing):
        raise MappingError(
            f"{where}: no markers labelled x0..x4 (it has {len(labels)}: {listing(labels, 2)})",
            field="markers",
        )
    if kind == "TRC":
        raise MappingError(
            f"{where}: a TRC file holds markers only, no {listing(missing)}; use the C3D file "
            "(its analog channels) or a CSV file with the column",
            field="format",
        )
    raise MappingError(
        f"{where}: no analog channel gives {listing(missing)} (it has {len(channels)}: "
        f"{listing(channels, 2)})",
        field="analog",
    )

"""TRC marker files (OpenSim's "track row column" text format).

The layout, as OpenSim documents it::

    PathFileType  4  (X/Y/Z)  walk.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    100.00    100.00      3          2           mm     100.00        1                   3
    Frame#  Time  R.ASIS              L.ASIS
                  X1      Y1    Z1    X2      Y2    Z2
    1       0.00  -1.2    3.4   950   1.1     2.2   948
    ...

Fields are separated by tabs (some exporters write commas; both are read). An empty cell is
a missing sample. Lengths are converted to m from the ``Units`` field.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass

import numpy as np

from .._messages import listing
from .._text import decode_utf8
from ..errors import MyochainWarning, RecordingError
from .projection import MarkerMap, length_scale, marker_columns
from .recording import Recording

__all__ = [
    "read_trc",
    "load_trc",
    "trc_recording",
    "TRCContents",
    "TRC_HEADER_FIELDS",
    "TRCWarning",
    "rebuilt_time",
    "printed_resolution",
]


class TRCWarning(MyochainWarning):
    """A TRC file disagrees with its own header in a way that can be read past."""


#: The fields of the second and third header lines, in order.
TRC_HEADER_FIELDS = (
    "DataRate",
    "CameraRate",
    "NumFrames",
    "NumMarkers",
    "Units",
    "OrigDataRate",
    "OrigDataStartFrame",
    "OrigNumFrames",
)


def _split(line: str, delimiter: str) -> list[str]:
    return [c.strip() for c in line.rstrip("\r\n").split(delimiter)]


def _number(cell: str, where: str, line: int, field: str) -> float:
    if cell == "" or cell.lower() == "nan":
        return math.nan
    try:
        return float(cell)
    except ValueError:
        raise RecordingError(
            f"{where}, line {line}, field {field}: cannot read {cell!r} as a number"
        ) from None


def _header_int(header: dict[str, str], key: str, where: str) -> int:
    text = header.get(key, "")
    try:
        value = float(text)
    except ValueError:
        raise RecordingError(
            f"{where}, line 3, field {key}: expected a number, got {text!r}"
        ) from None
    if not value.is_integer() or value < 0:
        raise RecordingError(f"{where}, line 3, field {key}: expected a count, got {text!r}")
    return int(value)


def printed_resolution(cells: list[str]) -> float | None:
    """The finest step in which decimal numbers are printed: ``0.008`` -> 0.001.

    Parameters
    ----------
    cells : list of str
        The numbers as printed.

    Returns
    -------
    float or None
        ``10**-d`` for the most decimals ``d`` of any cell; None if a cell is printed in
        exponent notation (its resolution is relative, not absolute).
    """
    decimals = 0
    for cell in cells:
        if "e" in cell or "E" in cell:
            return None
        _, dot, frac = cell.partition(".")
        if dot:
            decimals = max(decimals, len(frac))
    return 10.0**-decimals


def rebuilt_time(
    t: np.ndarray, frames: np.ndarray, rate: float, cells: list[str]
) -> tuple[np.ndarray, str]:
    """Exact sample times from the frame numbers and the data rate, when the printed
    times agree with them to within their printed resolution.

    Exporters print ``Time`` rounded (OpenSim's 120 Hz files to 1 ms: 0.000, 0.008, 0.017,
    ...), which makes the rounded times non-uniform by up to one printed digit. When every
    printed time lies within half a printed digit of ``Time[0] + (Frame# - Frame#[0]) /
    DataRate``, those exact times replace the printed ones.

    Parameters
    ----------
    t : numpy.ndarray
        The printed times, s.
    frames : numpy.ndarray
        The ``Frame#`` column.
    rate : float
        ``DataRate``, Hz.
    cells : list of str
        The ``Time`` cells as printed.

    Returns
    -------
    t : numpy.ndarray
        The rebuilt times, or ``t`` itself when they disagree (or already agree exactly).
    note : str
        What was done, for the metadata (empty when nothing was).
    """
    step = printed_resolution(cells)
    exact = t[0] + (frames - frames[0]) / rate
    dev = float(np.max(np.abs(t - exact)))
    if step is None or dev == 0.0:
        return t, ""
    tol = 0.5 * step * (1 + 1e-9) + 4 * np.finfo(float).eps * float(np.max(np.abs(t)))
    if dev > tol:
        return t, ""
    return exact, (
        f"rebuilt as Time[0] + (Frame# - Frame#[0]) / DataRate; the Time column, printed to "
        f"{step:g} s, agrees within {dev:.3g} s (half its resolution is {0.5 * step:g} s)"
    )


def read_trc(
    path: str | os.PathLike[str],
    markers: MarkerMap | None = None,
    *,
    require: tuple[str, ...] = (),
) -> Recording:
    """Read a TRC marker file into a :class:`~myochain.io.Recording`.

    Parameters
    ----------
    path : path-like
        The ``.trc`` file (tab- or comma-separated).
    markers : MarkerMap, optional
        Which markers are ``x0..x4`` (and the origin); with it the recording has the
        model's displacements ``x0..x4`` in m, projected on the line of action and positive
        towards the origin (:func:`~myochain.io.projection.project_markers`). Without it,
        markers labelled ``x0..x4`` are used if the file has them.
    require : tuple of str
        Columns that must be present.

    Returns
    -------
    Recording
        ``t`` from the ``Time`` column (s), rebuilt from ``Frame#`` and ``DataRate``
        when the printed times are rounded (:func:`rebuilt_time`; metadata ``time`` then
        says so); columns ``x0..x4`` (if mapped), ``frame`` (the
        ``Frame#`` numbers) and ``<label>_X``, ``<label>_Y``, ``<label>_Z`` for every marker
        in m; metadata: every header field (prefixed ``trc.``), ``markers`` (labels in file
        order), ``units`` of the file and ``rate_hz``.

    Raises
    ------
    RecordingError
        If the file is not TRC, a header field is missing or not a number, the marker
        count disagrees with the data or the file has more frames than ``NumFrames`` (fewer
        is read, with a :class:`TRCWarning`), a row has the wrong number of fields,
        a cell is not a number, or the unit is not a length; the message gives the file,
        line and field.
    """
    return trc_recording(load_trc(path), markers, require=require)


@dataclass(frozen=True)
class TRCContents:
    """What a TRC file holds, before any marker map.

    Attributes
    ----------
    source : str
        The file.
    t : numpy.ndarray
        Sample times, s (rebuilt from the frame numbers when printed rounded).
    frames : numpy.ndarray
        The ``Frame#`` column.
    labels : list of str
        Marker labels in file order.
    positions : dict of str to numpy.ndarray
        Label to trajectory, shape (N, 3), in m (NaN where a cell is empty).
    rate : float
        ``DataRate``, Hz.
    units : str
        The file's length unit.
    metadata : dict
        Every header field (``trc.<field>``), ``markers``, ``units``, ``rate_hz``.
    """

    source: str
    t: np.ndarray
    frames: np.ndarray
    labels: list[str]
    positions: dict[str, np.ndarray]
    rate: float
    units: str
    metadata: dict[str, object]


def load_trc(path: str | os.PathLike[str]) -> TRCContents:
    """Read a TRC file's header, times and marker trajectories (in m).

    Parameters
    ----------
    path : path-like
        The ``.trc`` file.

    Returns
    -------
    TRCContents

    Raises
    ------
    RecordingError
        As :func:`read_trc`.
    """
    where = os.fspath(path)
    with open(path, "rb") as fh:
        raw = fh.read()
    lines = decode_utf8(raw, where, RecordingError, "TRC", encoding="utf-8-sig").splitlines()
    if len(lines) < 5:
        raise RecordingError(
            f"{where}: a TRC file needs 5 header lines, found {len(lines)} line(s)"
        )
    first = lines[0]
    delimiter = "\t" if "\t" in first else ","
    cells = _split(first, delimiter)
    if cells[0] != "PathFileType":
        raise RecordingError(
            f"{where}, line 1: not a TRC file (expected 'PathFileType', got {cells[0]!r})"
        )
    metadata: dict[str, object] = {
        "format": "TRC",
        "trc.PathFileType": cells[1] if len(cells) > 1 else "",
        "trc.coordinates": cells[2] if len(cells) > 2 else "",
        "trc.path": cells[3] if len(cells) > 3 else "",
    }
    names = [c for c in _split(lines[1], delimiter) if c]
    values = _split(lines[2], delimiter)[: len(names)]
    missing = [f for f in ("DataRate", "NumFrames", "NumMarkers", "Units") if f not in names]
    if missing:
        raise RecordingError(
            f"{where}, line 2: header field(s) {listing(missing)} missing; "
            f"it has {len(names)} field(s): {listing(names)}"
        )
    if len(values) < len(names):
        raise RecordingError(
            f"{where}, line 3: {len(values)} header value(s) for {len(names)} field(s): "
            f"{listing(names)}"
        )
    header = dict(zip(names, values, strict=True))
    for key, value in header.items():
        metadata[f"trc.{key}"] = value
    rate = _number(header["DataRate"], where, 3, "DataRate")
    if not (rate > 0 and math.isfinite(rate)):
        raise RecordingError(f"{where}, line 3, field DataRate: must be positive, got {rate!r}")
    n_frames = _header_int(header, "NumFrames", where)
    n_markers = _header_int(header, "NumMarkers", where)
    scale = length_scale(header["Units"], f"{where}, line 3, field Units")

    labels_row = _split(lines[3], delimiter)
    if labels_row[:2] != ["Frame#", "Time"]:
        raise RecordingError(
            f"{where}, line 4: expected 'Frame#' and 'Time' first, got {listing(labels_row[:2])}"
        )
    labels = [c for c in labels_row[2:] if c]
    if len(labels) != n_markers:
        raise RecordingError(
            f"{where}, line 4: {len(labels)} marker label(s) but NumMarkers = {n_markers}"
        )
    dupes = sorted({lab for lab in labels if labels.count(lab) > 1})
    if dupes:
        raise RecordingError(f"{where}, line 4: duplicated marker label(s) {listing(dupes)}")
    for j, lab in enumerate(labels):
        pos = 2 + 3 * j
        if pos >= len(labels_row) or labels_row[pos] != lab:
            raise RecordingError(
                f"{where}, line 4: marker {lab!r} must head columns {pos + 1}-{pos + 3} "
                "(three coordinates per marker)"
            )
    width = 2 + 3 * n_markers
    fields = ["Frame#", "Time"] + [f"{lab}/{a}" for lab in labels for a in "XYZ"]
    rows: list[list[float]] = []
    time_cells: list[str] = []
    line_of_row: list[int] = []
    for i in range(5, len(lines)):
        text = lines[i]
        if not text.strip(delimiter + " \t"):
            continue
        row = _split(text, delimiter)
        if len(row) < width or any(row[width:]):
            raise RecordingError(
                f"{where}, line {i + 1}: {len(row)} fields, expected {width} "
                f"(Frame#, Time and 3 x {n_markers} coordinates)"
            )
        rows.append([_number(c, where, i + 1, f) for c, f in zip(row[:width], fields, strict=True)])
        time_cells.append(row[1])
        line_of_row.append(i + 1)
    if not rows:
        raise RecordingError(f"{where}: header but no data rows")
    if len(rows) > n_frames:
        raise RecordingError(
            f"{where}, line 3, field NumFrames: says {n_frames} frame(s), the file has {len(rows)}"
        )
    if len(rows) < n_frames:  # a cut file: read what is there, and say so
        metadata["truncated"] = f"NumFrames says {n_frames}, the file has {len(rows)} frame(s)"
        warnings.warn(
            TRCWarning(
                f"{where}: NumFrames says {n_frames} frame(s), the file has {len(rows)}; "
                "reading those (the file may be cut short)"
            ),
            stacklevel=2,
        )
    data = np.array(rows, dtype=float)
    for col, field in ((0, "Frame#"), (1, "Time")):
        bad = ~np.isfinite(data[:, col])
        if bad.any():
            k = int(np.argmax(bad))
            raise RecordingError(f"{where}, line {line_of_row[k]}, field {field}: missing")
    t = data[:, 1]
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0)) + 1
        raise RecordingError(
            f"{where}, line {line_of_row[k]}, field Time: {float(t[k])!r} does not follow "
            f"{float(t[k - 1])!r}"
        )
    t, note = rebuilt_time(t, data[:, 0], rate, time_cells)
    if note:
        metadata["time"] = note
    positions = {lab: scale * data[:, 2 + 3 * j : 5 + 3 * j] for j, lab in enumerate(labels)}
    metadata.update(
        {"markers": ",".join(labels), "units": header["Units"], "rate_hz": rate, "length_unit": "m"}
    )
    return TRCContents(where, t, data[:, 0], labels, positions, rate, header["Units"], metadata)


def trc_recording(
    contents: TRCContents, markers: MarkerMap | None = None, *, require: tuple[str, ...] = ()
) -> Recording:
    """The recording of a TRC file's contents, with a marker map.

    Parameters
    ----------
    contents : TRCContents
        From :func:`load_trc`.
    markers : MarkerMap, optional
        As for :func:`read_trc`.
    require : tuple of str
        Columns that must be present.

    Returns
    -------
    Recording
        As :func:`read_trc` returns it.
    """
    columns, coords, meta = marker_columns(contents.positions, markers, source=contents.source)
    columns["frame"] = contents.frames
    columns.update(coords)
    metadata = {**contents.metadata, **meta}
    rec = Recording(contents.t, columns, metadata=metadata, source=contents.source)
    rec.require(require)
    return rec

"""Recordings as CSV files: a header row, then one row per sample.

A header row with ``t, x0, x1, x2, x3, x4, P_ext`` (SI: s, m, N), optional
``emg1..emg3``; any other column is kept. An empty cell or ``nan`` marks a missing
sample. The files are plain CSV (``pandas.read_csv(path)`` reads them with no options);
their metadata is in a JSON sidecar ``<file>.csv.json`` (:mod:`myochain.io.sidecar`).
Files written by earlier versions, with ``# key: value`` lines before the header, are
still read (those lines become the metadata).
"""

from __future__ import annotations

import codecs
import contextlib
import csv
import io
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from .._messages import listing
from .._text import decode_utf8
from ..errors import ParameterTypeError, RecordingError, SignalNameError
from ..signals import POSITIONS
from .atomic import atomic_write, atomic_write_text
from .timegrid import rebuilt_grid

__all__ = ["Recording", "as_recording", "read_recording", "write_csv"]


def _float_column(values: Any, what: str) -> np.ndarray:
    """``values`` as floats, or a RecordingError naming the column."""
    try:
        return np.array(values, dtype=float)  # a copy: the caller's arrays stay theirs
    except (TypeError, ValueError) as exc:
        raise RecordingError(f"{what} must be numeric: {exc}") from None


@dataclass
class Recording:
    """A sampled recording: time, markers, external force, EMG and any other column.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times in s.
    columns : mapping of str to array_like
        Every other column (SI units), in file order; NaN marks a missing sample.
    metadata : dict, optional
        Free-form metadata (kept on writing).
    source : str, optional
        Where the recording came from (file name), used in error messages.
    """

    t: np.ndarray
    columns: dict[str, np.ndarray]
    metadata: dict[str, Any] = field(default_factory=dict)
    source: str | None = None

    def __post_init__(self) -> None:
        self.t = _float_column(self.t, f"{self._where}: t")
        if self.t.ndim != 1:
            raise RecordingError(f"{self._where}: t must be 1-D, got shape {self.t.shape}")
        cols: dict[str, np.ndarray] = {}
        for name, values in dict(self.columns).items():
            if name == "t":
                continue
            arr = _float_column(values, f"{self._where}: column {name!r}")
            if arr.shape != self.t.shape:
                raise RecordingError(
                    f"{self._where}: column {name!r} has shape {arr.shape}, expected {self.t.shape}"
                )
            cols[name] = arr
        self.columns = cols

    @property
    def _where(self) -> str:
        return self.source or "recording"

    # -- access ------------------------------------------------------------------------
    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        try:
            return self.columns[name]
        except KeyError:
            raise SignalNameError(
                f"{self._where} has no column {name!r}; it has {len(self.columns) + 1}: "
                f"{listing(['t', *self.columns])}"
            ) from None

    def __contains__(self, name: object) -> bool:
        return name == "t" or name in self.columns

    def keys(self) -> list[str]:
        """Column names, ``t`` first."""
        return ["t", *self.columns]

    def __len__(self) -> int:
        return int(self.t.size)

    def require(self, names: Iterable[str]) -> None:
        """Raise :class:`RecordingError` naming every required column that is missing."""
        missing = [n for n in names if n not in self]
        if missing:
            raise RecordingError(
                f"{self._where} lacks required column(s) {listing(missing, 5)}; it has "
                f"{len(self.columns) + 1}: {listing(self.keys())}"
            )

    @property
    def markers(self) -> np.ndarray:
        """Marker displacements ``x0..x4`` as a 5 x N array in m."""
        self.require(POSITIONS)
        return np.vstack([self.columns[n] for n in POSITIONS])

    @property
    def P_ext(self) -> np.ndarray:
        """External force in N."""
        self.require(["P_ext"])
        return self.columns["P_ext"]

    @property
    def emg(self) -> dict[str, np.ndarray]:
        """EMG columns ``emg1..emg3`` that are present (any unit)."""
        return {n: self.columns[n] for n in ("emg1", "emg2", "emg3") if n in self.columns}

    @property
    def dt(self) -> float:
        """Sampling interval in s (checks that ``t`` is uniform)."""
        from .._validation import check_time_grid

        return check_time_grid(self.t, f"{self._where}: t")[1]

    def to_pandas(self):  # noqa: ANN201
        """The recording as a DataFrame, ``t`` first (SI units)."""
        import pandas as pd

        df = pd.DataFrame({"t": self.t, **self.columns})
        df.attrs.update(self.metadata)
        return df

    def write_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the recording to CSV (all columns, full precision, metadata in a sidecar)."""
        write_csv(path, {"t": self.t, **self.columns}, metadata=self.metadata)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], **kwargs: Any) -> Recording:
        """Build a recording from a mapping (or DataFrame) with a ``t`` column."""
        if "t" not in data:
            raise RecordingError("a recording needs a 't' column (s)")
        return cls(
            np.asarray(data["t"], dtype=float),
            {k: data[k] for k in data.keys() if k != "t"},
            **kwargs,
        )


def as_recording(recording: object, name: str = "recording") -> Recording:
    """A recording of any form a function of myochain takes: one convention for the API.

    Parameters
    ----------
    recording : Recording, mapping of str to array_like, or pandas.DataFrame
        A :class:`Recording` is returned as it is; a mapping or DataFrame needs a ``t``
        column (s) and is copied into one.
    name : str
        The caller's parameter name, for the error message.

    Returns
    -------
    Recording

    Raises
    ------
    TypeError
        If ``recording`` is none of these.
    RecordingError
        If a mapping lacks ``t`` or its columns are malformed.
    """
    if isinstance(recording, Recording):
        return recording
    if hasattr(recording, "keys") and hasattr(recording, "__getitem__"):
        if "t" not in recording.keys():
            raise RecordingError(
                f"{name} needs a 't' column (s); it has {listing(str(k) for k in recording.keys())}"
            )
        return Recording.from_mapping(recording)
    raise ParameterTypeError(
        f"{name} must be a Recording, a mapping of column names to arrays or a pandas "
        f"DataFrame (with a 't' column in s), got {type(recording).__name__}"
    )


def _parse(cell: str, where: str, line: int, column: str) -> float:
    cell = cell.strip()
    if cell == "" or cell.lower() in ("nan", "na"):
        return math.nan
    try:
        return float(cell)
    except ValueError:
        raise RecordingError(
            f"{where}, line {line}, column {column!r}: cannot read {cell!r} as a number"
        ) from None


def read_recording(
    path: str | os.PathLike[str],
    *,
    require: Iterable[str] = ("t",),
) -> Recording:
    """Read a recording CSV: a header row with ``t`` (s), then one row per sample (SI).

    Parameters
    ----------
    path : path-like
        The CSV file. Its sidecar ``<path>.json`` (:mod:`myochain.io.sidecar`), when present
        and matching, gives the metadata; ``# key: value`` lines before the header (files
        of earlier versions) do too.
    require : iterable of str
        Columns that must be present (``t`` always is).

    Returns
    -------
    Recording
        With every column of the file. Time stamps printed rounded (uneven by up to one
        printed digit) are taken as the uniform grid they are a rounding of, and the
        metadata ``time`` says so (:func:`myochain.io.timegrid.rebuilt_grid`).

    Raises
    ------
    RecordingError
        On a missing or duplicated column, a row of the wrong length, a cell that is not a
        number, or a time column with missing or infinite values; the message says where.

    Notes
    -----
    The cells are parsed by pandas' C parser; only when it fails or the file has quoted
    cells, rows of another length or blank rows is the file read again cell by cell, which
    finds the line and column of the problem.
    """
    where = os.fspath(path)
    with open(path, "rb") as fh:
        raw = fh.read()
    text = decode_utf8(raw, where, RecordingError, "a CSV recording", encoding="utf-8-sig")
    metadata: dict[str, Any] = {}
    n0 = 0  # lines before the header
    start = 0  # characters before the current line
    while True:
        # Lines end at \n, \r or \r\n only (str.splitlines would also split at \x85,
        # \u2028, ... inside cells).
        eol = _EOL.search(text, start)
        end = eol.end() if eol else len(text)
        line = text[start:end]
        if not line:
            raise RecordingError(f"{where}: no header row found")
        if not (line.startswith("#") or not line.strip()):
            break
        comment = line.lstrip("#").strip()
        if ":" in comment:
            key, _, value = comment.partition(":")
            metadata[key.strip()] = value.strip()
        n0 += 1
        start = end
    try:
        header = _header(next(csv.reader([line])), where, n0)
    except csv.Error as exc:
        raise RecordingError(f"{where}: malformed CSV: {exc}") from None
    bom = len(codecs.BOM_UTF8) if raw.startswith(codecs.BOM_UTF8) else 0
    cols = _fast_columns(raw[bom + len(text[:end].encode("utf-8")) :], header)
    if cols is None:
        try:
            body = io.StringIO(text[end:], newline="")
            cols = _careful_columns(csv.reader(body), header, where, n0 + 2)
        except csv.Error as exc:  # e.g. a field beyond csv.field_size_limit (unclosed quote)
            raise RecordingError(f"{where}: malformed CSV: {exc}") from None
    t = cols.pop("t")
    if not np.all(np.isfinite(t)):
        k = int(np.argmax(~np.isfinite(t)))
        raise RecordingError(f"{where}, data row {k + 1}: time 't' is missing or not finite")
    for name, values in cols.items():
        if np.isinf(values).any():
            k = int(np.argmax(np.isinf(values)))
            raise RecordingError(f"{where}, data row {k + 1}, column {name!r}: infinite value")
    from .sidecar import read_sidecar_document

    side = read_sidecar_document(path, header, int(t.size))
    if side is not None and isinstance(side.get("metadata"), dict):
        metadata.update(side["metadata"])
    t, note = rebuilt_grid(t)
    if note:
        metadata["time"] = note
    rec = Recording(t, cols, metadata=metadata, source=where)
    rec.require(require)
    return rec


def _header(names: list[str], where: str, n0: int) -> list[str]:
    header = [h.strip() for h in names]
    line = f"{where}, line {n0 + 1}"
    if any(not h for h in header):
        k = header.index("")
        raise RecordingError(
            f"{line}: empty column name (field {k + 1}) in a header of {len(header)} "
            f"field(s): {listing(header)}"
        )
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise RecordingError(f"{line}: duplicated column(s) {listing(dupes)}")
    if "t" not in header:
        hint = ""
        if len(header) == 1 and "\t" in header[0]:
            hint = "; the line is tab-separated: a TRC file? (name it .trc)"
        elif header[0] == "PathFileType":
            hint = "; this is a TRC file (name it .trc)"
        raise RecordingError(
            f"{line}: no 't' column; header has {len(header)} field(s): {listing(header)}{hint}"
        )
    return header


#: A line ending, as the csv module sees them.
_EOL = re.compile("\r\n|\r|\n")

#: Cells read as a missing sample (any case), as by the cell-by-cell reader.
_MISSING = ["", "nan", "NaN", "NAN", "Nan", "nAn", "naN", "NAn", "nAN", "na", "NA", "Na", "nA"]


def _fast_columns(body: bytes, header: list[str]) -> dict[str, np.ndarray] | None:
    """The columns parsed by pandas, or None when the careful reader must decide."""
    if b'"' in body or body.count(b"\r") != body.count(b"\r\n"):
        return None  # quoted cells and lone \r line endings: the csv module's business
    import pandas as pd

    try:
        frame = pd.read_csv(
            io.BytesIO(body),
            header=None,
            names=header,
            dtype=float,
            na_values=_MISSING,
            keep_default_na=False,
            skipinitialspace=True,
            skip_blank_lines=True,
            encoding="utf-8",
            engine="c",
        )
    except (ValueError, TypeError, pd.errors.ParserError):
        return None
    n = len(frame)
    # Every row must have exactly len(header) fields (pandas pads short rows with NaN) and
    # no row may be blank but for its commas (the careful reader skips those).
    if n == 0 or body.count(b",") != (len(header) - 1) * n:
        return None
    data = frame.to_numpy(dtype=float, copy=True)
    if np.isnan(data).all(axis=1).any():
        return None
    return {h: data[:, j] for j, h in enumerate(header)}


def _careful_columns(
    reader: Any, header: list[str], where: str, first_line: int
) -> dict[str, np.ndarray]:
    rows: list[list[float]] = []
    for i, row in enumerate(reader, start=first_line):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise RecordingError(
                f"{where}, line {i}: {len(row)} fields, expected {len(header)} ({listing(header)})"
            )
        rows.append([_parse(c, where, i, h) for c, h in zip(row, header, strict=True)])
    if not rows:
        raise RecordingError(f"{where}: header but no data rows")
    data = np.array(rows, dtype=float)
    return {h: data[:, j] for j, h in enumerate(header)}


def write_csv(
    path: str | os.PathLike[str],
    table: Mapping[str, Any],
    *,
    metadata: Mapping[str, Any] | None = None,
    units: Mapping[str, str] | None = None,
) -> None:
    """Write columns to a plain CSV file at full precision, completely or not at all.

    Parameters
    ----------
    path : path-like
        Output file: one header row, then one row per sample; ``pandas.read_csv(path)``
        reads it with no options and gets the same values.
    table : mapping of str to array_like, or DataFrame
        Columns of equal length, written in order. NaN is written as an empty cell;
        every value is written with the shortest text that reads back to the same float.
    metadata : mapping, optional
        Written to the sidecar ``<path>.json`` with the columns, their units and the row
        count (:mod:`myochain.io.sidecar`). Without it no sidecar is written, and an
        earlier sidecar of ``path`` is removed so that it cannot describe the new file.
    units : mapping of str to str, optional
        Units, for the sidecar, of columns the signal naming does not know
        (:func:`myochain.io.sidecar.sidecar_document`).
    """
    names = [str(k) for k in table.keys()]
    broken = [n for n in names if "\n" in n or "\r" in n]
    if broken:
        raise RecordingError(f"column names must not contain line breaks, got {broken}")
    cols = [_float_column(table[k], f"column {str(k)!r}").ravel() for k in table.keys()]
    if cols and any(c.size != cols[0].size for c in cols):
        sizes = {n: c.size for n, c in zip(names, cols, strict=True)}
        raise RecordingError(f"columns must have equal length, got {sizes}")
    rows = cols[0].size if cols else 0

    def write(fh: IO[str]) -> None:
        csv.writer(fh, lineterminator="\n").writerow(names)
        if cols:
            import pandas as pd

            frame = pd.DataFrame(dict(enumerate(cols)), copy=False)
            # pandas writes floats as repr() does: the shortest text that reads back exactly.
            frame.to_csv(fh, header=False, index=False, na_rep="", lineterminator="\n")

    from .sidecar import sidecar_document, sidecar_path

    atomic_write(path, write)
    side = sidecar_path(path)
    if metadata is None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(side)
    else:
        atomic_write_text(side, sidecar_document(path, names, rows, metadata, units))

"""Recordings in the CSV schema of DESIGN.md section 7.

A header row with ``t, x0, x1, x2, x3, x4, P_ext`` (SI: s, m, N), optional
``emg1..emg3``; any other column is kept. An empty cell or ``nan`` marks a missing
sample. Lines starting with ``#`` before the header are metadata (``# key: value``).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from ..errors import RecordingError, SignalNameError
from ..signals import POSITIONS
from .atomic import atomic_write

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
                f"{self._where} has no column {name!r}; it has {['t', *self.columns]}"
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
                f"{self._where} lacks required column(s) {missing}; it has {self.keys()}"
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
        """Write the recording to CSV (all columns, full precision, metadata as comments)."""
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
                f"{name} needs a 't' column (s); it has {[str(k) for k in recording.keys()]}"
            )
        return Recording.from_mapping(recording)
    raise TypeError(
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
    """Read a recording CSV (DESIGN.md section 7).

    Parameters
    ----------
    path : path-like
        The CSV file: a header row, then one row per sample (SI units).
    require : iterable of str
        Columns that must be present (``t`` always is).

    Returns
    -------
    Recording
        With every column of the file.

    Raises
    ------
    RecordingError
        On a missing or duplicated column, a row of the wrong length, a cell that is not a
        number, or a time column with missing or infinite values; the message says where.
    """
    where = os.fspath(path)
    metadata: dict[str, Any] = {}
    try:
        # utf-8-sig: spreadsheet programs start their UTF-8 CSV files with a byte-order mark.
        # readlines() with newline="" splits at \n, \r and \r\n only (str.splitlines would
        # also split inside cells at \x85, \u2028, ...) and keeps the endings for csv.
        with open(path, encoding="utf-8-sig", newline="") as fh:
            lines = fh.readlines()
    except UnicodeDecodeError as exc:
        raise RecordingError(
            f"{where}: not UTF-8 text (byte {exc.start}); expected a CSV recording"
        ) from None
    n0 = 0
    while n0 < len(lines) and (lines[n0].startswith("#") or not lines[n0].strip()):
        text = lines[n0].lstrip("#").strip()
        if ":" in text:
            key, _, value = text.partition(":")
            metadata[key.strip()] = value.strip()
        n0 += 1
    if n0 >= len(lines):
        raise RecordingError(f"{where}: no header row found")
    try:
        return _read_rows(csv.reader(lines[n0:]), where, n0, metadata, require)
    except csv.Error as exc:  # e.g. a field beyond csv.field_size_limit (unclosed quote)
        raise RecordingError(f"{where}: malformed CSV: {exc}") from None


def _read_rows(
    reader: Any, where: str, n0: int, metadata: dict[str, Any], require: Iterable[str]
) -> Recording:
    header = [h.strip() for h in next(reader)]
    if any(not h for h in header):
        raise RecordingError(f"{where}, line {n0 + 1}: empty column name in header {header}")
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise RecordingError(f"{where}, line {n0 + 1}: duplicated column(s) {dupes}")
    if "t" not in header:
        raise RecordingError(f"{where}, line {n0 + 1}: no 't' column in header {header}")
    rows: list[list[float]] = []
    for i, row in enumerate(reader, start=n0 + 2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise RecordingError(
                f"{where}, line {i}: {len(row)} fields, expected {len(header)} ({header})"
            )
        rows.append([_parse(c, where, i, h) for c, h in zip(row, header, strict=True)])
    if not rows:
        raise RecordingError(f"{where}: header but no data rows")
    data = np.array(rows, dtype=float)
    cols = {h: data[:, j] for j, h in enumerate(header)}
    t = cols.pop("t")
    if not np.all(np.isfinite(t)):
        k = int(np.argmax(~np.isfinite(t)))
        raise RecordingError(f"{where}, data row {k + 1}: time 't' is missing or not finite")
    for name, values in cols.items():
        if np.isinf(values).any():
            k = int(np.argmax(np.isinf(values)))
            raise RecordingError(f"{where}, data row {k + 1}, column {name!r}: infinite value")
    rec = Recording(t, cols, metadata=metadata, source=where)
    rec.require(require)
    return rec


def write_csv(
    path: str | os.PathLike[str],
    table: Mapping[str, Any],
    *,
    metadata: Mapping[str, Any] | None = None,
) -> None:
    """Write columns to CSV at full precision, completely or not at all.

    Parameters
    ----------
    path : path-like
        Output file.
    table : mapping of str to array_like, or DataFrame
        Columns of equal length, written in order. NaN is written as an empty cell.
    metadata : mapping, optional
        Written as ``# key: value`` lines before the header.
    """
    names = [str(k) for k in table.keys()]
    broken = [n for n in names if "\n" in n or "\r" in n]
    if broken:
        raise RecordingError(f"column names must not contain line breaks, got {broken}")
    cols = [_float_column(table[k], f"column {str(k)!r}").ravel() for k in table.keys()]
    if cols and any(c.size != cols[0].size for c in cols):
        sizes = {n: c.size for n, c in zip(names, cols, strict=True)}
        raise RecordingError(f"columns must have equal length, got {sizes}")

    def write(fh: IO[str]) -> None:
        for key, value in (metadata or {}).items():
            # One comment line per item: a line break inside would end the comment and
            # make the rest of the value the header row.
            text = f"{key}: {value}".replace("\r\n", "\n").replace("\r", "\n")
            fh.write("# " + text.replace("\n", "\\n") + "\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(names)
        if cols:
            data = np.column_stack(cols)
            for row in data:
                w.writerow(["" if math.isnan(v) else repr(float(v)) for v in row])

    atomic_write(path, write)

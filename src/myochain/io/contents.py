"""What a recording file holds: markers, analog channels, columns, rates and gaps.

:func:`inspect_file` lists what a CSV, TRC or C3D file holds, so that its mapping
(:class:`~myochain.io.mapping.RecordingMapping`: which markers are ``x0..x4``, which
channel is ``P_ext``) can be written without another program. ``myochain inspect FILE``
prints it.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..signals import unit_of
from .projection import literal_marker_map
from .readers import recording_format

__all__ = ["inspect_file", "FileContents", "MarkerInfo", "ChannelInfo"]


@dataclass(frozen=True)
class MarkerInfo:
    """One marker of a TRC or C3D file and its gaps.

    Attributes
    ----------
    label : str
        The marker's label.
    missing : int
        Frames without a position (empty cell, NaN, or marked invalid).
    invalid : int
        Of those, frames that a C3D file marks invalid (negative residual); 0 for TRC.
    longest_gap : int
        The longest run of missing frames.
    first_present : int or None
        First frame (0-based) with a position; None if the marker is never seen.
    """

    label: str
    missing: int
    invalid: int
    longest_gap: int
    first_present: int | None


@dataclass(frozen=True)
class ChannelInfo:
    """An analog channel of a C3D file, or a column of a CSV file.

    Attributes
    ----------
    label : str
        The channel's label (column name).
    unit : str
        Its unit as the file gives it (``""`` when it gives none).
    rate : float
        Samples per second, Hz.
    missing : int
        Samples that are NaN.
    minimum, maximum : float
        Range of the finite samples, in ``unit`` (NaN if there are none).
    description : str
        The C3D channel's description (``ANALOG:DESCRIPTIONS``).
    """

    label: str
    unit: str
    rate: float
    missing: int
    minimum: float
    maximum: float
    description: str = ""


@dataclass(frozen=True)
class FileContents:
    """What a recording file holds (from :func:`inspect_file`).

    Attributes
    ----------
    source : str
        The file.
    format : str
        ``"CSV"``, ``"TRC"`` or ``"C3D"``.
    n_frames : int
        Marker frames (rows of a CSV file).
    rate : float
        Marker frame rate (CSV: sample rate), Hz; NaN if the time column is not uniform.
    duration : float
        Time from the first to the last frame, s.
    first_frame : int or None
        Number of the first frame as the file gives it (TRC ``Frame#``, C3D header).
    length_unit : str
        Unit of the marker coordinates in the file (``""`` for CSV).
    markers : list of MarkerInfo
        Markers with their gaps (TRC, C3D).
    analog : list of ChannelInfo
        Analog channels (C3D).
    columns : list of ChannelInfo
        Columns other than ``t`` (CSV), with units from the sidecar or the schema.
    notes : list of str
        What else a user should know (time rebuilt from frame numbers, skipped frames,
        a truncated file, which command wrote a CSV file).
    """

    source: str
    format: str
    n_frames: int
    rate: float
    duration: float
    first_frame: int | None = None
    length_unit: str = ""
    markers: list[MarkerInfo] = field(default_factory=list)
    analog: list[ChannelInfo] = field(default_factory=list)
    columns: list[ChannelInfo] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def has_model_markers(self) -> bool:
        """True if the file's markers (CSV: columns) are labelled ``x0..x4``."""
        names = [m.label for m in self.markers] + [c.label for c in self.columns]
        return literal_marker_map(names) is not None

    def to_dict(self) -> dict[str, Any]:
        """Everything as JSON types (NaN as None).

        Returns
        -------
        dict
        """

        def clean(value: Any) -> Any:
            if isinstance(value, float) and not np.isfinite(value):
                return None
            if isinstance(value, dict):
                return {k: clean(v) for k, v in value.items()}
            if isinstance(value, list):
                return [clean(v) for v in value]
            return value

        out = clean(asdict(self))
        out["has_model_markers"] = self.has_model_markers
        return out

    def to_pandas(self):  # noqa: ANN201 - pandas.DataFrame, imported here
        """One row per marker, analog channel and column.

        Returns
        -------
        pandas.DataFrame
            Columns ``kind`` (marker, analog, column), ``label``, ``unit``, ``rate`` (Hz),
            ``missing``, ``invalid``, ``longest_gap``, ``first_present``, ``minimum``,
            ``maximum``.
        """
        import pandas as pd

        rows = [
            {"kind": "marker", "unit": self.length_unit, "rate": self.rate, **asdict(m)}
            for m in self.markers
        ]
        rows += [{"kind": "analog", **asdict(c)} for c in self.analog]
        rows += [{"kind": "column", **asdict(c)} for c in self.columns]
        return pd.DataFrame(rows)

    def plot(self, ax: Any = None) -> Any:
        """Bar chart of the fraction of frames missing per marker (CSV: per column).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; a new figure otherwise.

        Returns
        -------
        matplotlib.axes.Axes
        """
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(6, 0.25 * max(len(self.markers), 4) + 1))
        items = self.markers or self.columns
        labels = [i.label for i in items]
        frac = [i.missing / max(self.n_frames, 1) for i in items]
        ax.barh(range(len(labels)), frac)
        ax.set_yticks(range(len(labels)), labels)
        ax.invert_yaxis()
        ax.set_xlabel("fraction of frames missing")
        ax.set_title(os.path.basename(self.source))
        return ax

    def __str__(self) -> str:
        return self.summary()

    def summary(self) -> str:
        """The contents as the command line prints them.

        Returns
        -------
        str
            A header line, then a table of the markers (label, missing frames, frames
            marked invalid, longest gap, first frame present), of the analog channels
            (label, unit, range, description) or of the columns (CSV), and how to map
            the file.
        """
        name = self.source
        rate = f"{self.rate:g} Hz" if np.isfinite(self.rate) else "a non-uniform rate"
        head = f"{name}: {self.format}, {self.n_frames} frames at {rate} ({self.duration:g} s)"
        if self.first_frame is not None:
            head += f", first frame {self.first_frame}"
        if self.length_unit:
            head += f", markers in {self.length_unit}"
        lines = [head]
        lines += [f"  note: {n}" for n in self.notes]
        if self.format != "CSV":
            lines.append(f"{len(self.markers)} marker(s):")
            lines += _table(
                ["label", "missing", "invalid", "longest gap", "first present"],
                [
                    [
                        m.label,
                        m.missing,
                        m.invalid,
                        m.longest_gap,
                        "never" if m.first_present is None else m.first_present,
                    ]
                    for m in self.markers
                ],
            )
        if self.format == "C3D":
            if self.analog:
                ratio = self.analog[0].rate / self.rate if self.rate > 0 else float("nan")
                lines.append(
                    f"{len(self.analog)} analog channel(s) at {self.analog[0].rate:g} Hz "
                    f"({ratio:g} sample(s) per frame):"
                )
                lines += _table(
                    ["label", "unit", "min", "max", "description"],
                    [
                        [c.label, c.unit or "-", _g(c.minimum), _g(c.maximum), c.description]
                        for c in self.analog
                    ],
                )
            else:
                lines.append("no analog channels")
        if self.format == "CSV":
            lines.append(f"{len(self.columns) + 1} column(s):")
            lines += _table(
                ["column", "unit", "missing", "min", "max"],
                [["t", "s", 0, "", ""]]
                + [
                    [c.label, c.unit or "-", c.missing, _g(c.minimum), _g(c.maximum)]
                    for c in self.columns
                ],
            )
        lines.append(self._advice())
        return "\n".join(lines)

    def _advice(self) -> str:
        if self.format == "CSV":
            return (
                "x0..x4 columns present; no mapping needed"
                if self.has_model_markers
                else "a CSV recording needs columns t, x0..x4 (m) and P_ext (N)"
            )
        if self.has_model_markers:
            text = "markers x0..x4 found: no --markers needed"
        else:
            text = "map the markers: --markers x0=LABEL,x1=LABEL,x2=LABEL,x3=LABEL,x4=LABEL[,origin=LABEL]"
        if self.format == "C3D":
            labels = [c.label for c in self.analog]
            if "P_ext" not in labels:
                text += "; --analog P_ext=CHANNEL [--scale P_ext=N_PER_UNIT]"
        else:
            text += "; a TRC file has no force channel (P_ext)"
        return text


def _g(value: float) -> str:
    return f"{value:.4g}" if np.isfinite(value) else "-"


def _table(header: list[str], rows: list[list[object]]) -> list[str]:
    cells = [header] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[j]) for r in cells) for j in range(len(header))]
    out = []
    for row in cells:
        text = "  ".join(
            c.ljust(w) if j == 0 or j == len(row) - 1 else c.rjust(w)
            for j, (c, w) in enumerate(zip(row, widths, strict=True))
        )
        out.append("  " + text.rstrip())
    return out


def _gaps(missing: np.ndarray) -> tuple[int, int | None]:
    """Longest run of True and the first False index."""
    longest = run = 0
    for m in missing:
        run = run + 1 if m else 0
        longest = max(longest, run)
    present = np.flatnonzero(~missing)
    return longest, (int(present[0]) if present.size else None)


def _marker_info(label: str, xyz: np.ndarray, residual: np.ndarray | None) -> MarkerInfo:
    missing = np.isnan(xyz).any(axis=1)
    invalid = int(np.count_nonzero(residual < 0)) if residual is not None else 0
    longest, first = _gaps(missing)
    return MarkerInfo(label, int(missing.sum()), invalid, longest, first)


def _channel_info(
    label: str, unit: str, rate: float, values: np.ndarray, desc: str = ""
) -> ChannelInfo:
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (np.nan, np.nan)
    return ChannelInfo(label, unit, rate, int(np.isnan(values).sum()), lo, hi, desc)


def _rate(t: np.ndarray) -> float:
    if t.size < 2:
        return float("nan")
    d = np.diff(t)
    if np.all(d > 0) and np.ptp(d) <= 1e-6 * np.mean(d):
        return float((t.size - 1) / (t[-1] - t[0]))
    return float("nan")


def inspect_file(path: str | os.PathLike[str]) -> FileContents:
    """List what a recording file holds, without any mapping.

    Parameters
    ----------
    path : path-like
        A ``.csv``, ``.trc`` or ``.c3d`` file.

    Returns
    -------
    FileContents
        Markers with their gaps, analog channels with units and rates, the CSV columns
        with their units (from the sidecar, else the schema's), the frame count, rate and
        duration.

    Raises
    ------
    RecordingError
        If the file cannot be read (as by :func:`~myochain.io.read_any`).

    Examples
    --------
    >>> print(inspect_file("trial.c3d"))  # doctest: +SKIP
    trial.c3d: C3D, 500 frames at 100 Hz (4.99 s), first frame 1, markers in mm
    ...
    """
    kind = recording_format(path)
    where = os.fspath(path)
    if kind == "CSV":
        return _inspect_csv(where)
    if kind == "TRC":
        from .trc import load_trc

        trc = load_trc(path)
        notes = [str(trc.metadata[k]) for k in ("time", "truncated") if k in trc.metadata]
        skipped = int(trc.frames[-1] - trc.frames[0] + 1) - trc.frames.size
        if skipped > 0:
            notes.append(f"the Frame# column skips {skipped} frame number(s)")
        return FileContents(
            source=where,
            format="TRC",
            n_frames=int(trc.t.size),
            rate=float(trc.rate),
            duration=float(trc.t[-1] - trc.t[0]),
            first_frame=int(trc.frames[0]),
            length_unit=trc.units,
            markers=[_marker_info(lab, trc.positions[lab], None) for lab in trc.labels],
            notes=notes,
        )
    from .c3d import load_c3d

    c3d = load_c3d(path)
    n = c3d.n_frames
    markers = [
        _marker_info(lab, c3d.positions[lab], None if c3d.residuals is None else c3d.residuals[j])
        for j, lab in enumerate(c3d.labels)
    ]
    analog = [
        _channel_info(
            lab, c3d.analog_units[j], c3d.analog_rate, c3d.analogs[j], c3d.analog_descriptions[j]
        )
        for j, lab in enumerate(c3d.analog_labels)
        if c3d.analogs is not None
    ]
    notes = []
    if c3d.metadata.get("point_units_assumed"):
        notes.append("the file gives no POINT:UNITS; markers taken in mm")
    return FileContents(
        source=where,
        format="C3D",
        n_frames=n,
        rate=c3d.point_rate,
        duration=(n - 1) / c3d.point_rate if n else 0.0,
        first_frame=c3d.first_frame,
        length_unit=c3d.point_units,
        markers=markers,
        analog=analog,
        notes=notes,
    )


def _inspect_csv(where: str) -> FileContents:
    from .recording import read_recording
    from .sidecar import read_sidecar_document

    rec = read_recording(where)
    doc = read_sidecar_document(where, rec.keys(), len(rec)) or {}
    units = doc.get("units") if isinstance(doc.get("units"), dict) else {}
    rate = _rate(rec.t)
    columns = [
        _channel_info(name, str(units.get(name, unit_of(name))), rate, values)
        for name, values in rec.columns.items()
    ]
    notes = []
    wrote = rec.metadata.get("myochain")
    if wrote:
        notes.append(f"written by myochain {wrote}")
    return FileContents(
        source=where,
        format="CSV",
        n_frames=len(rec),
        rate=rate,
        duration=float(rec.t[-1] - rec.t[0]) if len(rec) else 0.0,
        columns=columns,
        notes=notes,
    )

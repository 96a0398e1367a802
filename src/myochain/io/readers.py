"""One entry point for every recording format, chosen by the file's extension."""

from __future__ import annotations

import os
from collections.abc import Mapping

from ..errors import RecordingError
from .projection import MarkerMap
from .recording import Recording, read_recording

__all__ = ["read_any", "READERS"]

#: File extensions understood by :func:`read_any`, with the reader's name.
READERS: dict[str, str] = {".csv": "read_recording", ".trc": "read_trc", ".c3d": "read_c3d"}


def read_any(
    path: str | os.PathLike[str],
    *,
    markers: MarkerMap | None = None,
    analog: Mapping[str, str] | None = None,
) -> Recording:
    """Read a recording in CSV, TRC or C3D, chosen by the file extension.

    Parameters
    ----------
    path : path-like
        ``.csv`` (a header row, then one row per sample, SI), ``.trc`` or ``.c3d`` file.
    markers : MarkerMap, optional
        For TRC and C3D: which markers are ``x0..x4`` (ignored for CSV, which has them).
    analog : mapping of str to str, optional
        For C3D: recording column to analog channel label (e.g. ``{"P_ext": "Force"}``).

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        If the extension is unknown, or the reader refuses the file.
    """
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".csv":
        return read_recording(path)
    if ext == ".trc":
        from .trc import read_trc

        return read_trc(path, markers)
    if ext == ".c3d":
        from .c3d import read_c3d

        return read_c3d(path, markers, analog)
    raise RecordingError(
        f"{os.fspath(path)}: unknown recording format {ext!r}; expected one of {list(READERS)}"
    )

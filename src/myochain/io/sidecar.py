"""Metadata of a CSV file in a JSON sidecar, ``<file>.csv.json``.

The CSV files that myochain writes are plain (one header row, then one row per sample), so
that ``pandas.read_csv(path)``, spreadsheets, R's ``read.csv`` and plotting tools read them
with no options. What describes the file goes beside it, in ``<file>.csv.json``::

    {
      "format": "myochain-csv-sidecar",
      "version": 1,
      "csv": "sim.csv",
      "rows": 50001,
      "columns": ["t", "P_ext", "x0", ...],
      "units": {"t": "s", "P_ext": "N", "x0": "m", ...},
      "metadata": {"myochain": "simulate", ...}
    }

:func:`myochain.io.read_recording` reads the sidecar when it is present and matches the
file (same columns, same number of rows); a sidecar that does not match (the CSV was
changed by another program) is ignored with a :class:`SidecarWarning`.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import MyochainWarning
from ..signals import unit_of

__all__ = [
    "SIDECAR_SUFFIX",
    "SIDECAR_FORMAT",
    "SidecarWarning",
    "sidecar_path",
    "sidecar_document",
    "read_sidecar_document",
]

#: Appended to the CSV file's name: ``sim.csv`` -> ``sim.csv.json``.
SIDECAR_SUFFIX = ".json"
#: The ``format`` field of a sidecar.
SIDECAR_FORMAT = "myochain-csv-sidecar"


class SidecarWarning(MyochainWarning):
    """A sidecar exists but does not describe its CSV file; it is ignored."""


def sidecar_path(path: str | os.PathLike[str]) -> str:
    """The sidecar's path for a CSV file: ``<path>.json``.

    Parameters
    ----------
    path : path-like
        The CSV file.

    Returns
    -------
    str
    """
    return os.fspath(path) + SIDECAR_SUFFIX


def sidecar_document(
    path: str | os.PathLike[str],
    columns: Sequence[str],
    rows: int,
    metadata: Mapping[str, Any],
    units: Mapping[str, str] | None = None,
) -> str:
    """The JSON text of the sidecar of a CSV file.

    Parameters
    ----------
    path : path-like
        The CSV file (its base name is recorded).
    columns : sequence of str
        The header of the CSV file.
    rows : int
        Its number of data rows.
    metadata : mapping
        Free-form metadata (anything :func:`myochain.io.to_jsonable` accepts).
    units : mapping of str to str, optional
        Units of columns the signal naming does not know (e.g. a marker ``disp`` and its
        derivatives); a known signal keeps its own unit.

    Returns
    -------
    str
    """
    from .jsonio import to_jsonable

    given = units or {}
    known = {c: u for c in columns if (u := unit_of(c) or given.get(c, ""))}
    doc = {
        "format": SIDECAR_FORMAT,
        "version": 1,
        "csv": os.path.basename(os.fspath(path)),
        "rows": int(rows),
        "columns": list(columns),
        "units": known,
        "metadata": to_jsonable(dict(metadata)),
    }
    return json.dumps(doc, indent=2, allow_nan=True) + "\n"


def read_sidecar_document(
    path: str | os.PathLike[str], columns: Sequence[str], rows: int
) -> dict[str, Any] | None:
    """The whole sidecar of a CSV file (units too), if it exists and matches the file.

    Parameters
    ----------
    path : path-like
        The CSV file.
    columns : sequence of str
        The header read from the file.
    rows : int
        The number of data rows read.

    Returns
    -------
    dict or None
        The sidecar's content (``units``, ``metadata``, ...); None without a sidecar,
        or (with a :class:`SidecarWarning`) when it is unreadable or describes other
        columns or another number of rows.
    """
    side = sidecar_path(path)
    if not os.path.isfile(side):
        return None
    try:
        with open(side, encoding="utf-8") as fh:
            doc = json.load(fh)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        _ignored(side, f"unreadable ({exc})")
        return None
    if not isinstance(doc, dict) or doc.get("format") != SIDECAR_FORMAT:
        _ignored(side, f"not a {SIDECAR_FORMAT} file")
        return None
    if doc.get("columns") != list(columns) or doc.get("rows") != rows:
        _ignored(
            side,
            f"it describes {len(doc.get('columns') or [])} column(s) and {doc.get('rows')} "
            f"row(s), the file has {len(columns)} and {rows}",
        )
        return None
    return doc


def _ignored(side: str, why: str) -> None:
    warnings.warn(
        SidecarWarning(
            f"{side}: metadata ignored: {why}",
            hint="delete or rewrite the sidecar",
            cli_hint="delete or rewrite the sidecar",
        ),
        stacklevel=5,
    )

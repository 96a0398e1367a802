"""A TRC file split by hand, independently of myochain's reader (for the tests)."""

from __future__ import annotations

import pathlib

import numpy as np


def split_trc(path: pathlib.Path) -> dict:
    """Header fields, marker labels, data rows (as text) and coordinates (mm, NaN for an
    empty cell) of a TRC file."""
    lines = path.read_text().splitlines()
    sep = "\t" if "\t" in lines[0] else ","
    names = [c for c in lines[1].split(sep) if c]
    header = dict(zip(names, lines[2].split(sep)[: len(names)], strict=True))
    labels = [c for c in lines[3].split(sep)[2:] if c]
    rows = [line.split(sep) for line in lines[5:] if line.strip(sep + " \t")]

    def number(cell: str) -> float:
        return float(cell) if cell.strip() else np.nan

    xyz = {
        lab: np.array([[number(r[2 + 3 * j + a]) for a in range(3)] for r in rows])
        for j, lab in enumerate(labels)
    }
    return {"header": header, "labels": labels, "rows": rows, "xyz": xyz, "frames": len(rows)}

"""Reading a recording CSV: ``read_recording`` (pandas' C parser, with the cell-by-cell
reader as fallback) against the cell-by-cell reader alone and against ``pandas.read_csv``.

A 200 000-row file with ``t, x0..x4, P_ext`` (7 columns of random doubles, some missing)
written by ``write_csv``. Prints the wall time of each reader (best of ``REPEATS``), the
speed-up of ``read_recording`` over the cell-by-cell reader, and checks that all three
give identical values (NaN where a cell is empty).

Run: ``python benchmarks/bench_io.py [rows]``
"""

from __future__ import annotations

import csv
import io
import os
import sys
import tempfile
import time

import numpy as np
import pandas as pd

from myochain.io import read_recording, write_csv
from myochain.io.recording import _careful_columns

REPEATS = 3


def best(func):
    t, out = np.inf, None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = func()
        t = min(t, time.perf_counter() - t0)
    return t, out


def careful(path: str) -> dict[str, np.ndarray]:
    """The cell-by-cell reader on its own (what read_recording did before)."""
    with open(path, encoding="utf-8-sig", newline="") as fh:
        reader = csv.reader(io.StringIO(fh.read(), newline=""))
    header = next(reader)
    return _careful_columns(reader, header, path, 2)


def main(rows: int = 200_000) -> int:
    rng = np.random.default_rng(7)
    table = {"t": np.arange(rows) * 1e-3}
    for name in ("x0", "x1", "x2", "x3", "x4", "P_ext"):
        col = rng.normal(0.0, 1e-3, rows)
        col[rng.random(rows) < 0.001] = np.nan
        table[name] = col
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "rec.csv")
        write_csv(path, table)
        size = os.path.getsize(path) / 1e6
        t_fast, rec = best(lambda: read_recording(path))
        t_slow, slow = best(lambda: careful(path))
        t_pd, frame = best(lambda: pd.read_csv(path))
    for name, values in table.items():
        for got in (rec[name], slow[name], frame[name].to_numpy()):
            np.testing.assert_array_equal(got, values, err_msg=name)
    print(f"{rows} rows x {len(table)} columns ({size:.1f} MB), best of {REPEATS}")
    print(f"  read_recording (pandas parser)  {t_fast:7.3f} s")
    print(f"  cell-by-cell reader             {t_slow:7.3f} s")
    print(f"  pandas.read_csv alone           {t_pd:7.3f} s")
    print(f"  speed-up over cell-by-cell      {t_slow / t_fast:7.1f}x (identical values)")
    return 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:])))

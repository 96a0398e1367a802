"""Plain CSV files with a JSON sidecar: any reader opens them, myochain's reader is fast
and still says where a file is wrong, and files are written completely or not at all."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pandas as pd
import pytest

from myochain.errors import RecordingError
from myochain.io import atomic as atomic_module
from myochain.io import read_recording, write_csv
from myochain.io.recording import _careful_columns
from myochain.io.sidecar import SidecarWarning, sidecar_path

EXTREMES = [0.0, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 0.1, 1 / 3]


def _table(rows: int = 50, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    out = {"t": np.arange(rows) * 1e-3}
    for k in range(3):
        col = rng.normal(size=rows) * 10.0 ** rng.integers(-12, 6, rows)
        col[rng.random(rows) < 0.1] = np.nan
        out[f"x{k}"] = col
    out["x0"][: len(EXTREMES)] = EXTREMES
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pandas_reads_the_same_values_with_no_options(tmp_path, seed):
    table = _table(seed=seed)
    path = tmp_path / "r.csv"
    write_csv(path, table, metadata={"myochain": "test"})
    frame = pd.read_csv(path)
    assert list(frame.columns) == list(table)
    for name, values in table.items():
        np.testing.assert_array_equal(frame[name].to_numpy(), values)
        np.testing.assert_array_equal(read_recording(path)[name], values)
    assert np.signbit(frame["x0"][1])  # -0.0 stays negative


def test_sidecar_holds_metadata_units_and_shape(tmp_path):
    path = tmp_path / "r.csv"
    write_csv(path, _table(), metadata={"noise_sd_m": 2e-5, "seed": 3, "K": np.array([1.0, 2.0])})
    doc = json.loads((tmp_path / "r.csv.json").read_text())
    assert doc["rows"] == 50 and doc["columns"] == ["t", "x0", "x1", "x2"]
    assert doc["units"] == {"t": "s", "x0": "m", "x1": "m", "x2": "m"}
    rec = read_recording(path)
    assert rec.metadata == {"noise_sd_m": 2e-5, "seed": 3, "K": [1.0, 2.0]}


def test_a_sidecar_that_does_not_match_is_ignored(tmp_path):
    path = tmp_path / "r.csv"
    write_csv(path, _table(), metadata={"a": 1})
    frame = pd.read_csv(path).iloc[:10]  # another program rewrites the CSV
    frame.to_csv(path, index=False)
    with pytest.warns(SidecarWarning, match="describes 4 column.*50 row.*has 4 and 10"):
        rec = read_recording(path)
    assert rec.metadata == {}


def test_writing_without_metadata_removes_an_old_sidecar(tmp_path):
    path = tmp_path / "r.csv"
    write_csv(path, _table(), metadata={"a": 1})
    write_csv(path, _table(seed=4))
    assert not os.path.exists(sidecar_path(path))


def test_commented_files_of_earlier_versions_still_read(tmp_path):
    path = tmp_path / "old.csv"
    path.write_text("# myochain: simulate\n# units: SI\nt,x0\n0,1.5\n0.1,\n")
    rec = read_recording(path)
    assert rec.metadata == {"myochain": "simulate", "units": "SI"}
    np.testing.assert_array_equal(rec["x0"], [1.5, np.nan])


# Files on which the fast path must give up and the careful reader decide, with the
# careful reader's own result or message.
ODD = {
    "spaces and missing spellings": "t, x0 ,x1\n0, 1.5 ,nan\n1,NA, -2e-3 \n2,,Nan\n",
    "windows line endings and a BOM": "\ufefft,x0\r\n0,1\r\n1,2\r\n",
    "blank rows": "t,x0\n0,1\n\n,\n1,2\n",
    "quoted cells": 't,x0\n0,"1.5"\n"1",2\n',
    "old mac line endings": "t,x0\r0,1\r1,2\r",
}


@pytest.mark.parametrize("text", list(ODD.values()), ids=list(ODD))
def test_fast_and_careful_readers_agree(tmp_path, text):
    path = tmp_path / "odd.csv"
    path.write_bytes(text.encode("utf-8"))
    rec = read_recording(path)
    import csv
    import io

    body = text.lstrip("\ufeff")
    reader = csv.reader(io.StringIO(body, newline=""))
    header = [h.strip() for h in next(reader)]
    expected = _careful_columns(reader, header, str(path), 2)
    for name, values in expected.items():
        np.testing.assert_array_equal(rec[name], values)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,x0,x1\n0,1,2\n1,abc,3\n", r"line 3, column 'x0': cannot read 'abc' as a number"),
        ("t,x0,x1\n0,1,2\n1,3\n2,4,5\n", r"line 3: 2 fields, expected 3"),
        ("t,x0,x1\n0,1,2\n1,3,4,5\n", r"line 3: 4 fields, expected 3"),
        ("t,x0\n0,1\n,2\n", r"data row 2: time 't' is missing"),
        ("t,x0\n0,1\n1,inf\n", r"data row 2, column 'x0': infinite value"),
        ("t,x0\n", r"header but no data rows"),
        ("# only a comment\n", r"no header row found"),
    ],
)
def test_errors_still_name_the_line_and_column(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(RecordingError, match=match):
        read_recording(path)


def test_atomic_write_leaves_the_umask_alone_and_syncs(tmp_path, monkeypatch):
    def no_umask(mask):
        raise AssertionError("the process-wide umask must not be touched")

    synced: list[str] = []
    real_fsync = os.fsync

    def fsync(fd):
        synced.append("dir" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file")
        real_fsync(fd)

    real_replace = os.replace

    def replace(a, b):
        synced.append("rename")
        real_replace(a, b)

    monkeypatch.setattr(os, "umask", no_umask)
    monkeypatch.setattr(atomic_module.os, "fsync", fsync)
    monkeypatch.setattr(atomic_module.os, "replace", replace)
    path = tmp_path / "r.csv"
    write_csv(path, _table())
    # The file is on disk before the rename, the rename before the directory is synced.
    assert synced[:3] == ["file", "rename", "dir"]


def test_atomic_write_keeps_the_mode_of_an_existing_file(tmp_path):
    # (A new file gets the mode of a plain open(): test_foundation_recording.py.)
    path = tmp_path / "r.csv"
    write_csv(path, _table())
    os.chmod(path, 0o640)
    write_csv(path, _table(seed=5))
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
    assert not list(tmp_path.glob(".tmp-*"))

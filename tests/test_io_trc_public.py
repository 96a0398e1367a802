"""The TRC reader on two files written by other software (OpenSim, pyomeca; Apache-2.0,
see tests/data/README.md): the reader must agree with each file's own header and numbers.

The expected values are read from the file's text here, with a plain split of its lines,
independently of the reader.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
from _trc_text import split_trc

from myochain.io import read_trc
from myochain.io.trc import TRCWarning

DATA = pathlib.Path(__file__).parent / "data"
OPENSIM = DATA / "opensim-init100.trc"
PYOMECA = DATA / "pyomeca-markers.trc"


def _read(path):
    if path == PYOMECA:  # its header says 652 frames; the published file holds 93
        with pytest.warns(TRCWarning, match="NumFrames says 652"):
            return read_trc(path)
    return read_trc(path)


@pytest.mark.parametrize("path", [OPENSIM, PYOMECA], ids=["opensim", "pyomeca"])
def test_header_and_values_agree_with_the_file(path):
    raw = split_trc(path)
    rec = _read(path)
    labels = rec.metadata["markers"].split(",")
    assert labels == raw["labels"]
    assert len(labels) == int(raw["header"]["NumMarkers"])
    assert rec.metadata["rate_hz"] == float(raw["header"]["DataRate"])
    assert rec.metadata["units"] == raw["header"]["Units"] == "mm"
    assert len(rec) == len(raw["rows"])
    # First and last values of every coordinate: the file's number in mm, read in m.
    # Tolerance: one rounding of the product (value * 1e-3), 1 ulp of the result.
    for row, k in ((raw["rows"][0], 0), (raw["rows"][-1], len(rec) - 1)):
        assert rec["frame"][k] == float(row[0])
        for j, lab in enumerate(labels):
            for a, axis in enumerate("XYZ"):
                cell = row[2 + 3 * j + a].strip()
                got = rec[f"{lab}_{axis}"][k]
                if cell == "":
                    assert np.isnan(got)
                else:
                    assert got == pytest.approx(float(cell) * 1e-3, rel=2.3e-16, abs=0)


def test_rounded_times_are_rebuilt_from_frames_and_rate():
    raw = split_trc(OPENSIM)
    rec = read_trc(OPENSIM)
    printed = np.array([float(r[1]) for r in raw["rows"]])
    frames = np.array([float(r[0]) for r in raw["rows"]])
    # Printed to 1 ms at 120 Hz, the times step 8 or 9 ms: not uniform as printed.
    assert set(np.round(np.diff(printed), 3)) == {0.008, 0.009}
    # Rebuilt: Time[0] + (Frame# - Frame#[0]) / 120 Hz, each within half a printed digit.
    np.testing.assert_allclose(rec.t, printed[0] + (frames - frames[0]) / 120.0, rtol=0, atol=0)
    assert np.max(np.abs(rec.t - printed)) <= 0.0005
    assert rec.dt == pytest.approx(1 / 120, rel=1e-12)  # uniform now (checked by dt)
    assert "rebuilt" in rec.metadata["time"] and "0.001 s" in rec.metadata["time"]


def test_exact_times_are_kept_as_printed():
    rec = _read(PYOMECA)  # 100 Hz printed as 0, 0.01, ...: already exact to rounding
    raw = split_trc(PYOMECA)
    np.testing.assert_array_equal(rec.t, [float(r[1]) for r in raw["rows"]])


def test_times_off_by_more_than_their_resolution_are_not_rebuilt(tmp_path):
    text = OPENSIM.read_text().replace("\n105\t0.033\t", "\n105\t0.036\t", 1)
    bad = tmp_path / "jitter.trc"
    bad.write_text(text)
    rec = read_trc(bad)
    assert "time" not in rec.metadata
    assert rec.t[4] == 0.036

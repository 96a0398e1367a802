"""TRC reader: fixtures written by hand per the documented TRC layout (tests/data/README.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from myochain.errors import RecordingError
from myochain.io import MarkerMap, read_any, read_trc

DATA = Path(__file__).parent / "data"
TRC = DATA / "muscle_markers.trc"
MAP = MarkerMap("INS", "B1", "B2", "B3", "B4", origin="ORI")


def test_header_count_rate_units():
    rec = read_trc(TRC)
    assert len(rec) == 5
    assert rec.metadata["markers"] == "INS,B1,B2,B3,B4,ORI"
    assert rec.metadata["rate_hz"] == 100.0
    assert rec.metadata["units"] == "mm"
    assert rec.metadata["trc.NumMarkers"] == "6"
    assert rec.metadata["trc.OrigDataStartFrame"] == "1"
    np.testing.assert_allclose(rec.t, [0.0, 0.01, 0.02, 0.03, 0.04], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(rec["frame"], [1, 2, 3, 4, 5])
    assert rec.dt == pytest.approx(0.01, rel=1e-12)


def test_values_converted_from_mm():
    rec = read_trc(TRC)
    # Frame 1 as written in the file: INS at (-20, 840, 50) mm, ORI at (100, 1000, 50) mm.
    assert rec["INS_X"][0] == pytest.approx(-0.020, abs=1e-12)
    assert rec["INS_Y"][0] == pytest.approx(0.840, abs=1e-12)
    assert rec["ORI_Z"][4] == pytest.approx(0.070, abs=1e-12)  # 50 + 5 * 4 mm
    # B2 is missing in frame 4 (empty cells): NaN, not zero.
    assert np.isnan(rec["B2_X"][3]) and np.isnan(rec["B2_Z"][3])
    assert np.isfinite(rec["B2_X"][[0, 1, 2, 4]]).all()
    # Every marker's three coordinates are kept.
    assert sum(k.endswith(("_X", "_Y", "_Z")) for k in rec.keys()) == 18


def test_projection_onto_line_of_action():
    rec = read_trc(TRC, MAP)
    f = np.arange(5)
    for k in range(5):
        expected = -0.5e-3 * f * (5 - k) / 5  # documented in tests/data/README.md, m
        got = rec[f"x{k}"]
        if k == 2:
            assert np.isnan(got[3])
            got, expected = np.delete(got, 3), np.delete(expected, 3)
        # 4 decimals in mm in the file: 1e-7 m rounding, projected.
        np.testing.assert_allclose(got, expected, rtol=0, atol=2e-7)
    # Sign convention: a pulled muscle has x0 < x1 < ... < x4 < 0.
    last = [rec[f"x{k}"][4] for k in range(5)]
    assert all(a < b for a, b in zip(last, last[1:], strict=False)) and last[-1] < 0
    e = np.array([float(v) for v in rec.metadata["line_of_action"].split()])
    np.testing.assert_allclose(e, [0.6, 0.8, 0.0], atol=1e-6)


def test_read_any_dispatches_and_csv_round_trip(tmp_path):
    rec = read_any(TRC, markers=MAP)
    out = tmp_path / "rec.csv"
    rec.write_csv(out)
    back = read_any(out)
    assert back.keys() == rec.keys()
    for name in rec.columns:
        np.testing.assert_array_equal(back[name], rec[name])
    assert back.metadata["trc.DataRate"] == "100.00"


def test_comma_separated_variant():
    rec = read_trc(DATA / "two_markers_comma.trc")
    assert rec.metadata["markers"] == "TIP,BASE"
    assert rec.metadata["rate_hz"] == 200.0
    assert rec.metadata["units"] == "m"
    np.testing.assert_array_equal(rec["TIP_Z"], [0.3, 0.35, 0.4])
    assert np.isnan(rec["TIP_Y"][2])
    np.testing.assert_array_equal(rec["BASE_X"], [1.5, 1.5, 1.5])


def _write(tmp_path, text):
    p = tmp_path / "bad.trc"
    p.write_text(text)
    return p


GOOD = TRC.read_text()


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda s: s.replace("PathFileType", "Something", 1), r"line 1: not a TRC file"),
        (
            lambda s: s.replace("\t5\t6\tmm", "\t5\t7\tmm", 1),
            r"line 4: 6 marker label\(s\) but NumMarkers = 7",
        ),
        (
            lambda s: s.replace("\t5\t6\tmm", "\t4\t6\tmm", 1),
            r"NumFrames: says 4 frame\(s\), the file has 5",
        ),
        (
            lambda s: s.replace("\tmm\t", "\tfurlong\t", 1),
            r"line 3, field Units: unknown length unit",
        ),
        (
            lambda s: s.replace("840.0000", "84O.0000", 1),
            r"line 7, field INS/Y: cannot read '84O.0000'",
        ),
        (lambda s: s.rstrip("\n") + "\t1.0\n", r"line 11: 21 fields, expected 20"),
        (
            lambda s: s.replace("\n3\t0.020\t", "\n3\t0.005\t", 1),
            r"line 9, field Time: 0.005 does not follow",
        ),
        (lambda s: "\n".join(s.splitlines()[:3]), r"needs 5 header lines"),
    ],
)
def test_malformed_files_say_where(tmp_path, edit, match):
    with pytest.raises(RecordingError, match=match):
        read_trc(_write(tmp_path, edit(GOOD)))


def test_missing_mapped_marker_is_named():
    with pytest.raises(RecordingError, match=r"marker\(s\) 'NOPE' not in the file"):
        read_trc(TRC, MarkerMap("INS", "B1", "B2", "B3", "NOPE", origin="ORI"))

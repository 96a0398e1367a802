"""Recording CSV (DESIGN.md section 7): every column kept, NaN as missing, errors say where."""

import numpy as np
import pytest

from myochain import Recording, RecordingError, read_recording, write_csv


def test_round_trip_keeps_every_column_and_metadata(tmp_path):
    t = np.arange(5) * 1e-3
    cols = {f"x{k}": np.linspace(0, 1, 5) * (k + 1) * 1e-3 for k in range(5)}
    cols["P_ext"] = np.array([0.0, 1.0, 2.0, np.nan, 4.0])
    cols["emg1"] = np.ones(5)
    cols["trial_note_code"] = np.arange(5.0)
    rec = Recording(t, cols, metadata={"subject": "S01"})
    path = tmp_path / "rec.csv"
    rec.write_csv(path)
    back = read_recording(path, require=["x0", "P_ext"])
    assert back.keys() == ["t", *cols]
    for name, values in cols.items():
        np.testing.assert_array_equal(back[name], values)  # full precision, NaN kept
    assert back.metadata == {"subject": "S01"}
    assert back.markers.shape == (5, 5)
    assert set(back.emg) == {"emg1"}
    assert back.dt == pytest.approx(1e-3)


def test_full_precision(tmp_path):
    v = np.array([1 / 3, np.pi * 1e-7, 2.0**-40])
    write_csv(tmp_path / "a.csv", {"t": np.arange(3.0), "x0": v})
    np.testing.assert_array_equal(read_recording(tmp_path / "a.csv")["x0"], v)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,x0\n0,1\n1,abc\n", r"line 3, column 'x0'.*'abc'"),
        ("t,x0\n0,1\n1,2,3\n", r"line 3: 3 fields, expected 2"),
        ("x0,x1\n0,1\n", "no 't' column"),
        ("t,x0,x0\n0,1,2\n", "duplicated column"),
        ("t,x0\n", "no data rows"),
        ("", "no header"),
        ("t,x0\n0,1\n,2\n", "time 't' is missing"),
        ("t,x0\n0,inf\n", "infinite"),
    ],
)
def test_malformed_files_say_where(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(RecordingError, match=match):
        read_recording(path)


def test_required_columns(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("t,x0\n0,1\n1,2\n")
    with pytest.raises(RecordingError, match=r"lacks required column\(s\) \['P_ext'\]"):
        read_recording(path, require=["P_ext"])


def test_writer_is_atomic(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("old")
    with pytest.raises(RecordingError, match="equal length"):
        write_csv(path, {"t": np.arange(3.0), "x0": np.arange(2.0)})
    assert path.read_text() == "old"


def test_written_files_have_the_usual_permissions(tmp_path):
    # Same mode as a file made by open(): 0o666 less the umask (not mkstemp's private 0600).
    import os

    umask = os.umask(0)
    os.umask(umask)
    write_csv(tmp_path / "a.csv", {"t": np.arange(3.0)})
    with open(tmp_path / "b.csv", "w") as fh:
        fh.write("t\n")
    assert (
        os.stat(tmp_path / "a.csv").st_mode & 0o777 == os.stat(tmp_path / "b.csv").st_mode & 0o777
    )

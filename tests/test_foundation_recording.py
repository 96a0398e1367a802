"""Recording CSV (docs/conventions.rst): every column kept, NaN as missing, errors say where."""

import numpy as np
import pandas as pd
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
    with pytest.raises(
        RecordingError, match=r"lacks required column\(s\) 'P_ext'; it has 2: 't', 'x0'"
    ):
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


def test_recording_copies_the_arrays_it_is_given():
    t = np.arange(5) * 0.01
    x0 = np.linspace(0.0, 1e-3, 5)
    rec = Recording(t, {"x0": x0})
    x0[2] = 7.0  # the caller changes its array afterwards
    t[0] = -1.0
    assert rec["x0"][2] == pytest.approx(0.5e-3) and rec.t[0] == 0.0
    rec["x0"][0] = 9.0  # and the recording's arrays are not the caller's
    assert x0[0] == 0.0


@pytest.mark.parametrize("form", ["mapping", "DataFrame"])
def test_recordings_from_mappings_and_frames_copy_too(form):
    from myochain.io import as_recording

    data = {"t": np.arange(4) * 0.1, "x0": np.ones(4), "P_ext": np.zeros(4)}
    source = data if form == "mapping" else pd.DataFrame(data)
    rec = as_recording(source)
    data["x0"][1] = 3.0
    if form == "DataFrame":
        source.loc[1, "x0"] = 3.0
    np.testing.assert_array_equal(rec["x0"], np.ones(4))
    frame = rec.to_pandas()
    frame.loc[0, "x0"] = -1.0  # a table made from the recording is the caller's
    assert rec["x0"][0] == 1.0

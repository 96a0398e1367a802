"""C3D reader, checked against files written by ezc3d's own writer in the test."""

from __future__ import annotations

import json

import ezc3d  # the [test] extra installs it: no skip
import numpy as np
import pytest

from myochain.errors import MappingError, ParameterError, RecordingError
from myochain.io import MarkerMap, read_any, read_c3d

LABELS = ("INS", "B1", "B2", "B3", "B4", "ORI")
POINT_RATE, RATIO = 100.0, 10
N = 8
MAP = MarkerMap(*LABELS[:5], origin="ORI")


def _points_mm() -> np.ndarray:
    """Markers on the line (1, 0, 0) -> origin at x = 300 mm; x_k moves by -0.1 k f mm."""
    pts = np.zeros((3, len(LABELS), N))
    f = np.arange(N)
    for j in range(5):
        pts[0, j] = 100.0 + 40.0 * j - 0.1 * (5 - j) * f  # away from the origin: negative x
        pts[1, j] = 20.0 + 0.5 * f  # off-axis motion, removed by the projection
        pts[2, j] = -5.0
    pts[0, 5], pts[1, 5], pts[2, 5] = 300.0, 20.0, -5.0
    return pts


def _analogs() -> np.ndarray:
    n = N * RATIO
    k = np.arange(n)
    force = 30.0 * (k >= 3 * RATIO)  # N, a step at frame 3
    emg = 0.5 * np.sin(0.3 * k)  # mV
    aux = 0.001 * k  # V
    return np.vstack([force, emg, aux])[None]


@pytest.fixture(scope="module")
def c3d_path(tmp_path_factory):
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [POINT_RATE]
    c["parameters"]["POINT"]["LABELS"]["value"] = LABELS
    c.add_parameter("POINT", "UNITS", ["mm"])
    c.add_parameter("SUBJECTS", "NAMES", ["S01"])
    pts = np.ones((4, len(LABELS), N))
    pts[:3] = _points_mm()
    c["data"]["points"] = pts
    c["parameters"]["ANALOG"]["RATE"]["value"] = [POINT_RATE * RATIO]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Force", "EMG1", "Aux")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N", "mV", "V")
    c["data"]["analogs"] = _analogs()
    path = tmp_path_factory.mktemp("c3d") / "trial.c3d"
    c.write(str(path))
    return path


def test_markers_count_rate_units_values(c3d_path):
    rec = read_c3d(c3d_path)
    assert json.loads(rec.metadata["markers"]) == list(LABELS)
    assert rec.metadata["point_rate_hz"] == POINT_RATE
    assert rec.metadata["analog_rate_hz"] == POINT_RATE * RATIO
    assert rec.metadata["point_units"] == "mm"
    assert len(rec) == N
    np.testing.assert_allclose(rec.t, np.arange(N) / POINT_RATE, rtol=0, atol=1e-15)
    pts = _points_mm() * 1e-3  # what the writer was given, in m
    for j, lab in enumerate(LABELS):
        for a, ax in enumerate("XYZ"):
            # C3D stores float32: compare to 1e-7 of the value.
            np.testing.assert_allclose(rec[f"{lab}_{ax}"], pts[a, j], rtol=1e-7, atol=1e-10)
    # Unused parameters are kept.
    assert json.loads(rec.metadata["c3d.SUBJECTS.NAMES"]) == ["S01"]


def test_analog_channels_mapped_averaged_and_kept(c3d_path):
    rec = read_c3d(c3d_path, MAP, {"P_ext": "Force", "emg1": "EMG1"})
    want = _analogs()[0].reshape(3, N, RATIO).mean(axis=2)
    np.testing.assert_allclose(rec.P_ext, want[0], rtol=1e-7, atol=1e-9)  # N
    np.testing.assert_allclose(rec.emg["emg1"], 1e-3 * want[1], rtol=1e-6, atol=1e-12)  # mV -> V
    np.testing.assert_allclose(rec["analog.Aux"], want[2], rtol=1e-6, atol=1e-12)  # kept, V
    assert rec.metadata["analog_channel.P_ext"] == "Force"


def test_projection_and_sign(c3d_path):
    rec = read_c3d(c3d_path, MAP)
    f = np.arange(N)
    for k in range(5):
        # float32 coordinates of about 0.3 m are stored to about 3e-8 m.
        np.testing.assert_allclose(rec[f"x{k}"], -1e-4 * (5 - k) * f, rtol=0, atol=3e-8)
    end = rec.markers[:, -1]
    assert np.all(np.diff(end) > 0) and end[-1] < 0  # x0 < x1 < ... < x4 < 0


def test_analog_time_base(c3d_path):
    rec = read_c3d(c3d_path, MAP, {"P_ext": "Force"}, rate="analog")
    assert len(rec) == N * RATIO
    np.testing.assert_allclose(rec.P_ext, _analogs()[0, 0], rtol=1e-7, atol=1e-9)
    # Markers interpolated linearly: half-way between frames 0 and 1 at sample 5.
    assert rec["x0"][5] == pytest.approx(-0.5 * 1e-4 * 5, abs=3e-8)


def test_read_any_and_csv_round_trip(c3d_path, tmp_path):
    rec = read_any(c3d_path, markers=MAP, analog={"P_ext": "Force"})
    rec.write_csv(tmp_path / "trial.csv")
    back = read_any(tmp_path / "trial.csv")
    assert back.keys() == rec.keys()
    np.testing.assert_array_equal(back.P_ext, rec.P_ext)
    assert back.metadata["c3d.SUBJECTS.NAMES"] == rec.metadata["c3d.SUBJECTS.NAMES"]


def test_errors_name_file_and_field(c3d_path, tmp_path):
    with pytest.raises(MappingError, match=r"trial.c3d: analog channel\(s\) 'Nope' not in"):
        read_c3d(c3d_path, analog={"P_ext": "Nope"})
    with pytest.raises(
        RecordingError, match=r"ANALOG:UNITS of channel 'EMG1': P_ext needs a force"
    ):
        read_c3d(c3d_path, analog={"P_ext": "EMG1"})
    rec = read_c3d(c3d_path, analog={"P_ext": "Aux"}, analog_scale={"P_ext": 100.0})
    assert rec.P_ext[1] == pytest.approx(100.0 * 0.001 * (RATIO + (RATIO - 1) / 2), rel=1e-6)
    with pytest.raises(MappingError, match="scale is given for 'emg1', which no analog"):
        read_c3d(c3d_path, analog={"P_ext": "Force"}, analog_scale={"emg1": 2.0})
    with pytest.raises(ParameterError, match="analog must map column names"):
        read_c3d(c3d_path, analog={"x0": "Force"})
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"not a c3d file at all")
    with pytest.raises(RecordingError, match=r"bad.c3d, byte 2: not a C3D file"):
        read_c3d(bad)
    truncated = tmp_path / "truncated.c3d"
    truncated.write_bytes(c3d_path.read_bytes()[:600])
    with pytest.raises(RecordingError, match=r"truncated.c3d: ezc3d cannot read the file"):
        read_c3d(truncated)


def test_invalid_marker_frames_are_missing(tmp_path):
    # A residual of -1 marks an invalid sample in C3D; ezc3d's writer stores it as given.
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A",)
    c.add_parameter("POINT", "UNITS", ["m"])
    c["data"]["points"] = np.ones((4, 1, 3))
    c["data"]["meta_points"] = {
        "residuals": np.array([[[0.0, -1.0, 0.0]]]),
        "camera_masks": np.zeros((7, 1, 3), dtype=bool),
    }
    path = tmp_path / "gap.c3d"
    c.write(str(path))
    rec = read_c3d(path)
    assert rec.metadata["point_units"] == "m"
    np.testing.assert_array_equal(rec["A_residual"], [0.0, -1.0, 0.0])
    for ax in "XYZ":
        assert np.isnan(rec[f"A_{ax}"][1])
        assert rec[f"A_{ax}"][0] == 1.0 and rec[f"A_{ax}"][2] == 1.0

"""The mapping of a lab's files (RecordingMapping), the literal x0..x4 rule, and the
helpers that keep messages on one short line."""

from __future__ import annotations

import pickle

import ezc3d
import numpy as np
import pandas as pd
import pytest

from myochain._messages import listing, one_line
from myochain.cli import main
from myochain.errors import MappingError, ParameterError
from myochain.io import MarkerMap, RecordingMapping, read_any

FULL = {"x0": "A", "x1": "B", "x2": "C", "x3": "D", "x4": "E", "origin": "O"}


def test_from_dict_options_and_round_trip(tmp_path):
    m = RecordingMapping.from_dict(
        {"markers": FULL, "axis": [0, 0, 2], "reference_frame": 3,
         "analog": {"P_ext": "Fz"}, "scale": {"P_ext": -250}, "description": "study"}
    )  # fmt: skip
    assert m.axis == (0.0, 0.0, 2.0) and m.reference_frame == 3 and m.scale == {"P_ext": -250.0}
    m.save(tmp_path / "m.json")
    assert RecordingMapping.load(tmp_path / "m.json").to_dict() == m.to_dict()
    opts = RecordingMapping.from_options(
        markers="x0=A,x1=B,x2=C,x3=D,x4=E,origin=O", axis="0,0,2", reference_frame="3",
        analog="P_ext=Fz", scale="P_ext=-250",
    )  # fmt: skip
    assert opts.to_dict() == {k: v for k, v in m.to_dict().items() if k != "description"}
    # The axis and frame may be given inside --markers, as MarkerMap.from_string reads them.
    inside = RecordingMapping.from_options(markers="x0=A,axis=1:0:0,reference_frame=2")
    assert inside.axis == (1.0, 0.0, 0.0) and inside.reference_frame == 2


def test_command_line_entries_replace_the_file_entries_one_by_one():
    study = RecordingMapping.from_dict({"markers": FULL, "analog": {"P_ext": "Fz", "emg1": "E1"}})
    over = study.updated(RecordingMapping.from_options(markers="x0=Z", analog="emg1=E9"))
    assert over.markers == {**FULL, "x0": "Z"} and over.analog == {"P_ext": "Fz", "emg1": "E9"}
    assert study.markers["x0"] == "A"  # frozen: the study's mapping is unchanged


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"marker": FULL}, "unknown key(s) 'marker'"),
        ({"markers": {"x9": "A"}}, "markers has unknown key(s) 'x9'"),
        ({"axis": [0, 0, 0]}, "axis must be 3 numbers, not all 0"),
        ({"axis": [1, 2]}, "axis must be 3 numbers"),
        ({"reference_frame": 1.5}, "reference_frame must be an integer"),
        ({"analog": {"x0": "Fz"}}, "x0..x4 come from markers"),
        ({"scale": {"P_ext": 0}}, "scale of 'P_ext' must not be 0"),
        ({"scale": {"P_ext": "a lot"}}, "scale of 'P_ext' must be a number"),
    ],
)
def test_malformed_entries_are_named(data, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace(")", r"\)")):
        RecordingMapping.from_dict(data, source="study.json")


def test_malformed_files_are_named(tmp_path):
    bad = tmp_path / "study.json"
    bad.write_text('{"markers": {"x0": "A",}}')
    with pytest.raises(ParameterError, match=r"study.json, line 1, column 24: not valid JSON"):
        RecordingMapping.load(bad)
    pytest.importorskip("tomllib", reason="TOML needs Python 3.11 (tomllib)")
    toml = tmp_path / "study.toml"
    toml.write_text("[markers\nx0 = 'A'\n")
    with pytest.raises(ParameterError, match="study.toml: not valid TOML"):
        RecordingMapping.load(toml)


def test_incomplete_markers_and_stray_axis():
    with pytest.raises(MappingError, match="names 'x0', 'x1' but not 'x2', 'x3', 'x4'") as exc:
        RecordingMapping(markers={"x0": "A", "x1": "B"}).marker_map(["A", "B"], "f.c3d")
    assert exc.value.field == "markers"
    with pytest.raises(MappingError, match="an axis or reference frame needs markers x0..x4"):
        RecordingMapping(axis=(0, 0, 1)).marker_map(["A", "B"], "f.c3d")
    assert RecordingMapping().marker_map(["A"], "f.c3d") is None


def test_mapping_error_keeps_its_field_through_pickling():
    err = pickle.loads(pickle.dumps(MappingError("f.c3d: no P_ext", field="analog")))
    assert isinstance(err, MappingError) and err.field == "analog" and str(err) == "f.c3d: no P_ext"


def _literal_c3d(path, n=40):
    """A C3D file whose markers are labelled x0..x4 and whose force channel is P_ext (N)."""
    t = np.arange(n) / 100.0
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("x0", "x1", "x2", "x3", "x4", "other")
    c.add_parameter("POINT", "UNITS", ["mm"])
    pts = np.ones((4, 6, n))
    for k in range(5):  # along +z from x0 (z = 0) to x4 (z = 200 mm), x_k moves by k mm
        pts[:3, k] = np.array([[10.0], [20.0], [50.0 * k]]) + np.outer([0, 0, 1], k * t)
    pts[:3, 5] = 300.0
    c["data"]["points"] = pts
    c["parameters"]["ANALOG"]["RATE"]["value"] = [100.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("P_ext", "emg1")
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N", "V")
    c["data"]["analogs"] = np.vstack([5.0 + t, np.sin(t)])[None]
    c.write(str(path))
    return t


def test_files_labelled_x0_to_x4_need_no_mapping(tmp_path, capsys):
    t = _literal_c3d(tmp_path / "literal.c3d")
    rec = read_any(tmp_path / "literal.c3d")
    for k in range(5):
        # The line of action runs from x0 to x4 (exactly +z), so x_k = k t mm; float32
        # storage of z below 256 mm: half an ulp (2**-17 mm) at the frame and at frame 0.
        np.testing.assert_allclose(rec[f"x{k}"], 1e-3 * k * t, rtol=0, atol=2 * 2.0**-17 * 1e-3)
    np.testing.assert_allclose(rec.P_ext, 5.0 + t, rtol=2.0**-24)
    assert rec.metadata["marker_map"].startswith("x0=x0,x1=x1") and "analog.P_ext" not in rec
    out = tmp_path / "k.csv"
    assert main(["smooth", str(tmp_path / "literal.c3d"), "--out", str(out), "--noise-sd",
                 "1e-5", "--intensity", "1", "--quiet"]) == 0  # fmt: skip
    np.testing.assert_array_equal(pd.read_csv(out)["x4"], rec["x4"])
    capsys.readouterr()


def test_read_any_takes_a_mapping_file_and_explicit_maps(tmp_path):
    _literal_c3d(tmp_path / "literal.c3d")
    RecordingMapping(markers={"x0": "x0", "x1": "x1", "x2": "x2", "x3": "x3", "x4": "other"},
                     scale={"P_ext": 2.0}).save(tmp_path / "m.json")  # fmt: skip
    rec = read_any(tmp_path / "literal.c3d", tmp_path / "m.json")
    assert (
        rec.metadata["marker_map"].endswith("x4=other") and rec.metadata["analog_scale.P_ext"] == 2
    )
    # Keywords replace the file's entries.
    rec = read_any(
        tmp_path / "literal.c3d", tmp_path / "m.json", markers=MarkerMap(*"x0 x1 x2 x3 x4".split())
    )
    assert rec.metadata["marker_map"].endswith("x4=x4")


def test_listing_cuts_long_lists_and_long_items():
    assert listing(range(153)) == "'0', '1', '2', ... (150 more)"
    assert listing("abcd") == "'a', 'b', 'c', 'd'"  # one more than kept: shown, not counted
    assert listing([]) == "none"
    assert listing(["x" * 100]) == repr("x" * 29) + "..."


def test_one_line_keeps_start_and_end_within_the_limit():
    text = "f.c3d: " + "word " * 80 + "set --markers"
    line = one_line(text, 120)
    assert len(line) <= 120 and line.startswith("f.c3d: word") and line.endswith("set --markers")
    path = "/a/very/long/folder/name/that/goes/on/and/on/trial.c3d"
    short = one_line(f"{path}: x " * 3, 60, paths=[path])
    assert short == "trial.c3d: x trial.c3d: x trial.c3d: x"
    assert one_line("a\nb   c") == "a b c"

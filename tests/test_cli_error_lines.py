"""Every command that reads a recording answers a bad file or a bad mapping with one line
of at most 200 characters on stderr, exit status 2, naming what to change: a header of
hundreds of fields, a file of another format under a CSV name, a marker or channel that
the file lacks, a recording without the columns a command needs, a malformed mapping
file. The files live in pytest's temporary folders, whose long paths the line must fit.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
from _lab_files import MAPPING, write_c3d, write_mapping

from myochain.cli import main
from myochain.io import write_csv

MASSES = "5e-5,0.01187,0.076,0.01187,1.1e-4"
LIMIT = 200


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("a_folder_with_a_rather_long_name_as_labs_have_them")
    out = {}
    names = ",".join(["PathFileType", "4", "(X/Y/Z)"] + [f"Marker{k}/X" for k in range(150)])
    (d / "huge.csv").write_text(names + "\n" + ",".join(["1"] * 153) + "\n")
    out["huge.csv"] = d / "huge.csv"
    opensim = pathlib.Path(__file__).parent / "data" / "opensim-init100.trc"
    (d / "trc_as.csv").write_text(opensim.read_text())
    out["trc_as.csv"] = d / "trc_as.csv"
    lines = opensim.read_text().splitlines()
    fields = lines[1].split("\t")
    lines[1] = "\t".join(["Rate"] + fields[1:] + [f"Extra{k}" for k in range(145)])
    lines[2] = "\t".join(lines[2].split("\t") + ["0"] * 145)
    (d / "huge_header.trc").write_text("\n".join(lines) + "\n")
    out["huge_header.trc"] = d / "huge_header.trc"
    t = np.arange(50) * 0.01
    x = 1e-3 * np.outer(np.arange(1, 6), np.sin(t))
    write_c3d(d / "trial.c3d", t, x, 10.0 * t)
    out["trial.c3d"] = d / "trial.c3d"
    out["study.json"] = write_mapping(d / "study.json")
    out["bad_key.json"] = write_mapping(d / "bad_key.json", **{f"k{i}": 1 for i in range(60)})
    write_csv(d / "forces.csv", {"t": t, **{f"f{k}": 0 * t for k in range(1, 5)}})
    out["forces.csv"] = d / "forces.csv"
    out["dir"] = d
    return out


def _argv(command, path, files, *extra):
    d = files["dir"]
    tail = {
        "inspect": [],
        "smooth": ["--out", str(d / "k.csv")],
        "identify": ["--masses", MASSES, "--out", str(d / "p.json")],
        "invert": ["--out", str(d / "f.csv")],
        "verify": ["--forces", str(files["forces.csv"])],
    }[command]
    return [command, str(path), *tail, *extra]


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert len(lines[0]) <= LIMIT, f"{len(lines[0])} characters: {lines[0]}"
    return lines[0]


READING = ["inspect", "smooth", "identify", "invert", "verify"]
MAPPED = ["smooth", "identify", "invert", "verify"]
NEED_FORCE = ["identify", "invert", "verify"]
M = MAPPING["markers"]
MARKERS = ",".join(f"{k}={v}" for k, v in M.items())


@pytest.mark.parametrize("command", READING)
@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("huge.csv", "no 't' column; header has 153 field(s): 'PathFileType', '4', '(X/Y/Z)', "
         "... (150 more)"),
        ("trc_as.csv", "tab-separated: a TRC file? (name it .trc)"),
        ("huge_header.trc", "header field(s) 'DataRate' missing; it has 153 field(s): 'Rate', "
         "'CameraRate', 'NumFrames', ... (150 more)"),
    ],
)  # fmt: skip
def test_a_huge_or_foreign_header(command, name, expected, files, capsys):
    assert main(_argv(command, files[name], files)) == 2
    line = _one_line(capsys)
    assert line.startswith(f"myochain {command}: error: ") and expected in line


@pytest.mark.parametrize("command", MAPPED)
@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--markers", MARKERS.replace("RFA1", "RFA9")],
         "marker(s) 'RFA9' not in the file (it has 'RFA1', 'RFA2', ... (44 more)); see "
         "`myochain inspect"),
        (["--mapping", "study.json", "--analog", "P_ext=Force.Fz9"],
         "channel(s) 'Force.Fz9' not in the file (it has 'Force.Fz', 'EMG.BF', ... (3 more)); "
         "see `myochain inspect"),
        (["--mapping", "bad_key.json"], "unknown key(s) 'k0', 'k1', 'k2', ... (57 more)"),
        (["--markers", MARKERS, "--reference-frame", "80"],
         "reference frame 80 is out of range for 50 frame(s); set --reference-frame"),
        (["--markers", MARKERS, "--axis", "0,0,0"], "axis must be 3 numbers, not all 0"),
        ([], "no markers labelled x0..x4 (it has 46: 'RFA1', 'RFA2', ... (44 more)); see "
         "`myochain inspect"),
    ],
    ids=["marker", "channel", "mapping-file", "reference-frame", "axis", "no-markers"],
)  # fmt: skip
def test_a_wrong_mapping(command, options, expected, files, capsys):
    options = [str(files[o]) if o in files else o for o in options]
    assert main(_argv(command, files["trial.c3d"], files, *options)) == 2
    line = _one_line(capsys)
    assert expected in line, line
    if "see `myochain inspect" in expected:  # ... and which option sets it
        assert line.endswith(("set --markers", "set --analog", "in study.json)")), line


@pytest.mark.parametrize("command", NEED_FORCE)
def test_a_missing_channel(command, files, capsys):
    # Markers mapped, but nothing says which channel is P_ext (none is labelled so).
    assert main(_argv(command, files["trial.c3d"], files, "--markers", MARKERS)) == 2
    line = _one_line(capsys)
    assert "no analog channel gives 'P_ext' (it has 5: 'Force.Fz', 'EMG.BF', ... (3 more))" in line
    assert line.endswith("set --analog"), line


@pytest.mark.parametrize("command", MAPPED)
def test_options_that_cannot_apply(command, files, capsys):
    # --analog for a TRC file, --markers for a CSV file.
    trc = files["dir"] / "ok.trc"
    trc.write_text(files["trc_as.csv"].read_text())
    assert main(_argv(command, trc, files, "--analog", "P_ext=Fz")) == 2
    assert "a TRC file has no analog channels" in _one_line(capsys)
    assert main(_argv(command, files["forces.csv"], files, "--markers", MARKERS)) == 2
    assert "markers, axis and reference frame apply to C3D and TRC" in _one_line(capsys)


def test_batch_lines(files, tmp_path, capsys):
    folder = tmp_path / "trials_of_a_study_with_a_long_descriptive_folder_name"
    folder.mkdir()
    for k in range(3):
        (folder / f"subject{k:02d}_trial_with_a_long_name.c3d").write_bytes(
            files["trial.c3d"].read_bytes()
        )
    # A malformed mapping file: one line, status 2, before any trial runs.
    argv = ["batch", str(folder), "--pattern", "*.c3d", "--quiet"]
    assert main([*argv, "--mapping", str(files["bad_key.json"])]) == 2
    assert "unknown key(s) 'k0', 'k1', 'k2', ... (57 more)" in _one_line(capsys)
    # A marker the trials lack: every trial fails, one line each, status 1.
    assert main([*argv, "--markers", MARKERS.replace("RFA1", "RFA9")]) == 1
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 3 and all(len(s) <= LIMIT and "FAILED" in s for s in lines), lines
    assert all("marker(s) 'RFA9' not in the file" in s for s in lines), lines

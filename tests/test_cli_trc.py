"""The commands on the public TRC files of ``tests/data`` (OpenSim and pyomeca; Apache-2.0,
see tests/data/README.md). ``inspect`` must agree with each file's own header, ``smooth``
must project the markers named by ``--markers`` as a plain computation from the file's
numbers does, and the commands that need a force must say in one line that a TRC file
has none.
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from _trc_text import split_trc

from myochain.cli import main

DATA = pathlib.Path(__file__).parent / "data"
FILES = {
    "opensim": (
        DATA / "opensim-init100.trc",
        {"x0": "R.Wrist", "x1": "R.Elbow", "x2": "R.Scapula", "x3": "V.Sacral",
         "x4": "L.Shoulder", "origin": "R.Shoulder"},
    ),
    "pyomeca": (
        DATA / "pyomeca-markers.trc",
        {"x0": "LARMl", "x1": "EPICl", "x2": "ARMp_do", "x3": "ARMp_up", "x4": "DELT",
         "origin": "ACRO_tip"},
    ),
}  # fmt: skip
MASSES = "5e-5,0.01187,0.076,0.01187,1.1e-4"


def _projected(raw: dict, markers: dict) -> np.ndarray:
    """x0..x4 (m): positions relative to the origin marker, projected on the unit vector
    from x0 to the origin marker at frame 0, from frame 0."""
    o = raw["xyz"][markers["origin"]]
    rel = [1e-3 * (raw["xyz"][markers[f"x{k}"]] - o) for k in range(5)]
    e = -rel[0][0] / np.linalg.norm(rel[0][0])
    return np.vstack([(r - r[0]) @ e for r in rel])


def _mapping(markers: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in markers.items())


@pytest.mark.filterwarnings("ignore:.*NumFrames says 652")  # the published pyomeca file is cut
@pytest.mark.parametrize("name", list(FILES))
def test_inspect_agrees_with_the_header(name, capsys):
    path, _ = FILES[name]
    raw = split_trc(path)
    assert main(["inspect", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["format"] == "TRC"
    assert [m["label"] for m in data["markers"]] == raw["labels"]
    assert len(data["markers"]) == int(raw["header"]["NumMarkers"])
    assert data["rate"] == float(raw["header"]["DataRate"])
    assert data["length_unit"] == raw["header"]["Units"] == "mm"
    assert data["n_frames"] == raw["frames"]
    # Both files have every coordinate of every frame.
    assert all(m["missing"] == 0 and m["first_present"] == 0 for m in data["markers"])
    assert main(["inspect", str(path)]) == 0
    text = capsys.readouterr().out
    assert f"{len(raw['labels'])} marker(s):" in text and "--markers x0=LABEL" in text


@pytest.mark.filterwarnings("ignore:.*NumFrames says 652")
@pytest.mark.parametrize("name", list(FILES))
def test_smooth_projects_the_named_markers(name, tmp_path, capsys):
    path, markers = FILES[name]
    out = tmp_path / "kin.csv"
    argv = ["smooth", str(path), "--markers", _mapping(markers), "--out", str(out),
            "--noise-sd", "5e-4", "--intensity", "10", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    frame = pd.read_csv(out)
    want = _projected(split_trc(path), markers)
    for k in range(5):
        # The same arithmetic in double, in another order, on coordinates below 2 m
        # (1 ulp = 2.2e-16 m): within 2 ulp (measured: 1.7e-16 m at most).
        np.testing.assert_allclose(frame[f"x{k}"], want[k], rtol=0, atol=4.5e-16)
    assert {"v0", "a4", "sd_a4", "frame"} <= set(frame.columns)
    side = json.loads((tmp_path / "kin.csv.json").read_text())["metadata"]
    assert side["marker_map"] == _mapping(markers)
    capsys.readouterr()


@pytest.mark.filterwarnings("ignore:.*NumFrames says 652")
@pytest.mark.parametrize("command", ["identify", "invert", "verify"])
def test_commands_that_need_a_force_say_a_trc_file_has_none(command, tmp_path, capsys):
    path, markers = FILES["opensim"]
    extra = {
        "identify": ["--masses", MASSES, "--out", str(tmp_path / "p.json")],
        "invert": ["--out", str(tmp_path / "f.csv")],
        "verify": ["--forces", str(tmp_path / "f.csv")],
    }[command]
    assert main([command, str(path), "--markers", _mapping(markers), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err.rstrip("\n")) <= 200, err
    assert "a TRC file holds markers only, no 'P_ext'" in err and "C3D" in err


def test_inspect_imports_no_model_library():
    # inspect only reads: python-control, scipy and matplotlib stay out (the C3D reader's
    # ezc3d and numpy are all a C3D file needs; the TRC reader needs numpy alone).
    heavy = ("control", "scipy", "matplotlib", "pandas")
    path = FILES["opensim"][0]
    code = (
        "import sys; from myochain.cli import main; "
        f"status = main(['inspect', {str(path)!r}]); "
        f"print(status, ','.join(m for m in {heavy!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "0", out.stdout[-300:]

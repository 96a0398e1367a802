"""Bad input to the analysis, kinematics, identification, force and batch commands.

Every refusal: exit status 2, one line on stderr naming the problem, no traceback, and no
output file (or only a complete one) left behind.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from myochain import Muscle, read_recording, write_csv
from myochain.cli import main
from myochain.identification import simulate_protocol, stepwise_protocol

MASSES = "5e-5,0.01187,0.076,0.01187,1.1e-4"


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """A small noisy recording of a stepwise protocol and damaged variants of it."""
    d = tmp_path_factory.mktemp("cli")
    rec = simulate_protocol(
        Muscle(),
        stepwise_protocol((10.0, 20.0), step_duration=0.5, rate=500.0),
        noise_sd=2e-5,
        rng=1,
    )
    tab = {"t": rec.t, **rec.columns}
    n = rec.t.size

    def w(name: str, **changes) -> None:
        write_csv(d / name, {**tab, **changes})

    w("good.csv")
    t = rec.t.copy()
    t[5], t[6] = t[6], t[5]
    w("unsorted.csv", t=t)
    t = rec.t.copy()
    t[6] = t[5]
    w("dup.csv", t=t)
    t = rec.t.copy()
    t[7:] += 0.5e-3
    w("nonuniform.csv", t=t)
    write_csv(d / "one.csv", {k: v[:1] for k, v in tab.items()})
    write_csv(d / "two.csv", {k: v[:2] for k, v in tab.items()})
    write_csv(d / "nox3.csv", {k: v for k, v in tab.items() if k != "x3"})
    write_csv(d / "noP.csv", {k: v for k, v in tab.items() if k != "P_ext"})
    p = tab["P_ext"].copy()
    p[10] = np.nan
    w("pnan.csv", P_ext=p)
    w("x2nan.csv", x2=np.full(n, np.nan))
    text = (d / "good.csv").read_text()
    (d / "trunc.csv").write_text(text[:-30])
    (d / "header.csv").write_text(text.split("\n")[0] + "\n")
    (d / "empty.csv").write_text("")
    (d / "bad.json").write_text('{"K": [1,')
    (d / "neg.json").write_text(json.dumps({"K": [-1] * 5, "L": [1] * 5, "m": [1] * 5}))
    (d / "short.json").write_text(json.dumps({"K": [1] * 4, "L": [1] * 5, "m": [1] * 5}))
    zeros = {f"f{k}": np.zeros(n) for k in range(1, 5)}
    write_csv(d / "forces.csv", {"t": rec.t, **zeros})
    write_csv(d / "forces_short.csv", {"t": rec.t[:10], **{k: v[:10] for k, v in zeros.items()}})
    write_csv(d / "forces_nof4.csv", {"t": rec.t, **{k: v for k, v in zeros.items() if k != "f4"}})
    return d


def _run(argv, files: Path, capsys, monkeypatch) -> tuple[int, str]:
    monkeypatch.chdir(files)
    for p in files.glob("o_*"):
        p.unlink()
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse: usage and one 'error:' line
        status = exc.code
        err = capsys.readouterr().err
        return status, err.strip().splitlines()[-1] + "\n"
    return status, capsys.readouterr().err


def _assert_refused(status: int, err: str, needle: str, files: Path) -> None:
    assert status == 2, err
    assert "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("myochain "), err
    assert needle in err, err
    assert not list(files.glob("o_*")), "output written by a refused command"
    assert not list(files.glob(".tmp-*")), "temporary file left behind"


BAD_RECORDINGS = [
    ("unsorted.csv", "strictly increasing"),
    ("dup.csv", "strictly increasing"),
    ("nonuniform.csv", "uniformly sampled"),
    ("one.csv", "at least"),
    ("nox3.csv", "x3"),
    ("trunc.csv", "line"),
    ("header.csv", "header"),
    ("empty.csv", "header"),
    ("absent.csv", "absent.csv"),
]


def _commands(rec: str) -> dict[str, list[str]]:
    return {
        # A stationary model: the default (select) takes non-uniform times.
        "smooth": ["smooth", rec, "--model", "white-jerk", "--out", "o_s.csv"],
        "identify": ["identify", rec, "--masses", MASSES, "--method", "paper", "--out", "o_i.json"],
        "invert": ["invert", rec, "--out", "o_inv.csv"],
    }


@pytest.mark.parametrize(
    ("command", "rec", "needle"),
    [
        (command, rec, needle)
        for command in ("smooth", "identify", "invert")
        for rec, needle in BAD_RECORDINGS
        # smooth smooths the markers a recording has (below)
        if (command, rec) != ("smooth", "nox3.csv")
    ],
)
def test_bad_recordings_are_refused(files, capsys, monkeypatch, command, rec, needle) -> None:
    status, err = _run(_commands(rec)[command], files, capsys, monkeypatch)
    _assert_refused(status, err, needle, files)


def test_smooth_takes_the_markers_a_recording_has(files, capsys, monkeypatch) -> None:
    # Without x3, smooth smooths x0, x1, x2 and x4 (invert and identify refuse, above).
    status, err = _run(_commands("nox3.csv")["smooth"], files, capsys, monkeypatch)
    assert status == 0, err
    cols = read_recording(files / "o_s.csv").keys()
    assert {"xs0", "xs1", "xs2", "xs4", "a4"} <= set(cols) and "xs3" not in cols


@pytest.mark.parametrize(
    ("rec", "needle"),
    [("nox3.csv", "x3"), ("pnan.csv", "P_ext"), ("trunc.csv", "line"), ("absent.csv", "absent")],
)
def test_verify_bad_recordings(files, capsys, monkeypatch, rec, needle) -> None:
    argv = ["verify", rec, "--forces", "forces.csv", "--json", "o_v.json"]
    status, err = _run(argv, files, capsys, monkeypatch)
    _assert_refused(status, err, needle, files)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["identify", "noP.csv", "--masses", MASSES, "--out", "o_i.json"], "P_ext"),
        (["identify", "pnan.csv", "--masses", MASSES, "--out", "o_i.json"], "P_ext"),
        (["identify", "two.csv", "--masses", MASSES, "--out", "o_i.json"], "too few"),
        (["identify", "good.csv", "--masses", "1,2,3,4", "--out", "o_i.json"], "--masses"),
        (["identify", "good.csv", "--masses", "1,2,3,4,-1", "--out", "o_i.json"], "masses"),
        (["identify", "good.csv", "--masses", "a,b,c,d,e", "--out", "o_i.json"], "--masses"),
        (["identify", "good.csv", "--masses", "nan,1,1,1,1", "--out", "o_i.json"], "masses"),
        (["identify", "good.csv", "--params", "neg.json", "--out", "o_i.json"], "K[0]"),
        (["identify", "good.csv", "--params", "bad.json", "--out", "o_i.json"], "JSON"),
        (["identify", "good.csv", "--params", "short.json", "--out", "o_i.json"], "K must"),
        (["identify", "good.csv", "--masses", MASSES, "--per", "x", "--out", "o_i.json"], "per"),
        (["identify", "good.csv", "--out", "o_i.json"], "--masses"),
        (["invert", "pnan.csv", "--out", "o_inv.csv"], "P_ext"),
        (["invert", "x2nan.csv", "--out", "o_inv.csv"], "x2"),
        (["invert", "good.csv", "--params", "neg.json", "--out", "o_inv.csv"], "K[0]"),
        (["invert", "good.csv", "--noise-sd", "-1", "--out", "o_inv.csv"], "--noise-sd"),
        (["invert", "good.csv", "--noise-sd", "nan", "--out", "o_inv.csv"], "--noise-sd"),
        (["invert", "good.csv", "--span", "0", "--out", "o_inv.csv"], "--span"),
        (["invert", "good.csv", "--alpha", "2", "--out", "o_inv.csv"], "alpha"),
        (["invert", "good.csv", "--model", "exact", "--out", "o_inv.csv"], "--model"),
        (
            ["verify", "good.csv", "--forces", "forces_short.csv", "--json", "o_v.json"],
            "forces_short",
        ),
        (["verify", "good.csv", "--forces", "forces_nof4.csv", "--json", "o_v.json"], "f4"),
        (["verify", "good.csv", "--forces", "absent.csv", "--json", "o_v.json"], "absent"),
        (["verify", "good.csv", "--forces", "forces.csv", "--max-lag", "-1"], "--max-lag"),
        (["smooth", "x2nan.csv", "--out", "o_s.csv"], "x2"),
        (["smooth", "good.csv", "--noise-sd", "0", "--out", "o_s.csv"], "--noise-sd"),
        (["smooth", "good.csv", "--intensity", "nan", "--out", "o_s.csv"], "--intensity"),
        (["smooth", "good.csv", "--model", "spline", "--out", "o_s.csv"], "--model"),
        (["analyze", "--pairs", "x9:P_ext", "--json", "o_a.json"], "x9"),
        (["analyze", "--pairs", "x0", "--json", "o_a.json"], "x0"),
        (["analyze", "--pairs", "x0:P4", "--json", "o_a.json"], "P4"),
        (["analyze", "--pairs", "", "--json", "o_a.json"], "pair"),
        (["analyze", "--params", "neg.json", "--json", "o_a.json"], "K[0]"),
        (["analyze", "--params", "bad.json", "--json", "o_a.json"], "JSON"),
        (["batch", "nodir", "--out", "o_b.csv"], "nodir"),
        (["batch", ".", "--pattern", "*.nope", "--out", "o_b.csv"], "*.nope"),
        (["batch", ".", "--steps", "bogus", "--out", "o_b.csv"], "bogus"),
        (["batch", ".", "--jobs", "0", "--out", "o_b.csv"], "--jobs"),
        (["batch", ".", "--markers", "x0=A", "--out", "o_b.csv"], "x1"),
        (["batch", ".", "--analog", "P_ext", "--out", "o_b.csv"], "P_ext"),
        (["batch", ".", "--params", "bad.json", "--out", "o_b.csv"], "JSON"),
    ],
)
def test_bad_options_are_refused(files, capsys, monkeypatch, argv, needle) -> None:
    status, err = _run(argv, files, capsys, monkeypatch)
    _assert_refused(status, err, needle, files)


def test_identify_all_nan_marker_is_refused_cleanly(files, capsys, monkeypatch) -> None:
    """An all-NaN marker: one line, no 'Mean of empty slice' RuntimeWarnings first (found
    by this suite in segmentation.py and paper.py)."""
    argv = ["identify", "x2nan.csv", "--masses", MASSES, "--method", "paper", "--out", "o_i.json"]
    status, err = _run(argv, files, capsys, monkeypatch)
    _assert_refused(status, err, "x2", files)


@pytest.mark.parametrize(
    "argv",
    [
        ["smooth", "good.csv", "--out", "o_s.csv", "--plot", "o_fig.xyz"],
        ["invert", "good.csv", "--out", "o_inv.csv", "--plot", "o_fig.xyz"],
        ["analyze", "--json", "o_a.json", "--bode", "o_fig.xyz"],
    ],
)
def test_bad_figure_format(files, capsys, monkeypatch, argv) -> None:
    """An unknown figure format is refused in one line; the main output, if the command
    wrote it before failing, is complete (readable to its end)."""
    status, err = _run(argv, files, capsys, monkeypatch)
    assert status == 2 and err.count("\n") == 1 and "xyz" in err and "Traceback" not in err
    assert not (files / "o_fig.xyz").exists()
    out = files / argv[argv.index("--out" if "--out" in argv else "--json") + 1]
    if out.exists():
        if out.suffix == ".csv":
            assert len(read_recording(out)) == len(read_recording(files / "good.csv"))
        else:
            json.loads(out.read_text())


def test_verify_unsorted_recording_blames_the_recording(files, capsys, monkeypatch) -> None:
    """With forces on the same (unsorted) time stamps, the recording's grid is refused."""
    rec = read_recording(files / "unsorted.csv")
    zeros = {f"f{k}": np.zeros(len(rec)) for k in range(1, 5)}
    write_csv(files / "forces_uns.csv", {"t": rec.t, **zeros})
    argv = ["verify", "unsorted.csv", "--forces", "forces_uns.csv", "--json", "o_v.json"]
    status, err = _run(argv, files, capsys, monkeypatch)
    _assert_refused(status, err, "strictly increasing", files)


def test_batch_reports_a_crashing_trial_in_a_subprocess(files, tmp_path) -> None:
    """batch over a folder with a damaged CSV: that trial is reported, the others run,
    status 1, no traceback (the installed entry point, as a user runs it)."""
    d = tmp_path / "trials"
    d.mkdir()
    (d / "a.csv").write_bytes((files / "good.csv").read_bytes())
    (d / "b.csv").write_bytes((files / "trunc.csv").read_bytes())
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from myochain.cli import main; sys.exit(main())",
            "batch",
            str(d),
            "--out",
            str(tmp_path / "o_b.csv"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "b.csv" in proc.stderr + proc.stdout
    assert (tmp_path / "o_b.csv").exists()


def test_batch_survives_a_truncated_c3d(files, tmp_path) -> None:
    """A C3D cut inside its parameter section (ezc3d segfaulted on it before read_c3d checked
    the header): the trial is reported, the batch ends with status 1 or 2, no traceback."""
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B")
    c["data"]["points"] = np.ones((4, 2, 5))
    d = tmp_path / "trials"
    d.mkdir()
    c.write(str(d / "ok.c3d"))
    data = (d / "ok.c3d").read_bytes()
    (d / "cut.c3d").write_bytes(data[: (data[0] - 1) * 512 + 8])
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from myochain.cli import main; sys.exit(main())",
            "batch",
            str(d),
            "--pattern",
            "*.c3d",
            "--out",
            str(tmp_path / "o_b.csv"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode in (1, 2), f"status {proc.returncode}: {proc.stderr[-300:]}"
    assert "Traceback" not in proc.stderr


def test_batch_with_corrupted_trc(tmp_path, capsys, monkeypatch) -> None:
    """A truncated TRC among good ones: reported by name, the others run, status 1."""
    good = (Path(__file__).parent / "data" / "muscle_markers.trc").read_text()
    d = tmp_path / "trials"
    d.mkdir()
    (d / "good.trc").write_text(good)
    (d / "cut.trc").write_text(good[: len(good) // 2 - 7])
    (d / "garbage.trc").write_bytes(b"\x00\xff" * 100)
    markers = "x0=INS,x1=B1,x2=B2,x3=B3,x4=B4,origin=ORI"
    argv = ["batch", str(d), "--pattern", "*.trc", "--markers", markers, "--quiet"]
    monkeypatch.chdir(tmp_path)
    status = main([*argv, "--out", "o_b.csv"])
    captured = capsys.readouterr()
    assert status == 1
    assert "Traceback" not in captured.err
    table = read_recording_table(tmp_path / "o_b.csv")
    assert table == {"good": "True", "cut": "False", "garbage": "False"}


def read_recording_table(path: Path) -> dict[str, str]:
    """name -> ok column of a batch results CSV."""
    import csv

    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))]
    head = rows[0]
    return {r[head.index("name")]: r[head.index("ok")] for r in rows[1:]}

"""``myochain smooth`` on a recording CSV."""

from __future__ import annotations

import json

import numpy as np
import pytest

from myochain.cli import main
from myochain.io import read_recording, write_csv


@pytest.fixture
def recording(tmp_path):  # noqa: ANN001, ANN201
    rng = np.random.default_rng(5)
    N = 400
    t = np.arange(N) * 1e-3
    # Smooth markers with known derivatives: x_k = c_k sin(2 pi 3 t), plus 0.02 mm noise.
    table = {"t": t}
    for k in range(5):
        x = (k + 1) * 1e-3 * np.sin(2 * np.pi * 3 * t)
        table[f"x{k}"] = x + rng.normal(scale=2e-5, size=N)
    table["x1"][100:120] = np.nan
    table["P_ext"] = np.zeros(N)
    path = tmp_path / "rec.csv"
    write_csv(path, table)
    return path, t


def test_smooth_writes_kinematics_csv_and_plot(recording, tmp_path, capsys) -> None:  # noqa: ANN001
    path, t = recording
    out = tmp_path / "out" / "kin.csv"
    fig = tmp_path / "kin.png"
    status = main(["smooth", str(path), "--out", str(out), "--plot", str(fig)])
    assert status == 0
    assert fig.stat().st_size > 0
    # The default (select) says in one line what it chose and by which criterion.
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "process model: select"
    assert printed[1].startswith("chose ") and "by held-out prediction" in printed[1]
    rec = read_recording(out)
    given = read_recording(path)
    names = [f"{p}{k}" for p in ("xs", "v", "a") for k in range(5)]
    # The recording's own columns, unchanged, then the estimates and their sd.
    assert rec.keys() == [*given.keys(), *names, *(f"sd_{n}" for n in names)]
    for name in given.keys():
        np.testing.assert_array_equal(rec[name], given[name])
    assert rec.metadata["model"] == "select" and rec.metadata["derivatives"] == "estimated"
    assert "held-out log density" in rec.metadata["selected by"]
    # Reference: the closed-form derivative of the sine, 2 pi 3 c cos(2 pi 3 t); the
    # smoothed velocity is within 5 % of its amplitude away from the ends.
    v_true = 2 * np.pi * 3 * 1e-3 * np.cos(2 * np.pi * 3 * t)
    inner = slice(50, -50)
    assert np.max(np.abs(rec["v0"][inner] - v_true[inner])) < 0.05 * np.max(np.abs(v_true))
    assert np.all(np.isfinite(rec["xs1"]))  # the 20-sample gap is bridged
    # and its sd grows there: measured 1.44 times the sd away from the gap with the model
    # select picks for this smooth record (white snap; white jerk gives more).
    assert rec["sd_xs1"][110] > 1.3 * rec["sd_xs1"][300]
    assert rec["sd_xs1"][110] > rec["sd_xs1"][100] and rec["sd_xs1"][110] > rec["sd_xs1"][120]


def test_smooth_with_given_noise_and_model(recording, tmp_path) -> None:  # noqa: ANN001
    path, _ = recording
    out = tmp_path / "kin.csv"
    args = ["smooth", str(path), "--out", str(out), "--model", "constant-acceleration"]
    assert main([*args, "--noise-sd", "2e-5", "--intensity", "10"]) == 0
    meta = read_recording(out).metadata
    assert meta["model"] == "constant-acceleration"
    assert meta["noise_sd [m]"].split() == ["2e-05"] * 5
    assert meta["estimated"] == "none"


def test_smooth_adaptive(recording, tmp_path) -> None:  # noqa: ANN001
    path, t = recording
    out = tmp_path / "kin.csv"
    assert main(["smooth", str(path), "--out", str(out), "--model", "adaptive"]) == 0
    rec = read_recording(out)
    assert rec.metadata["model"] == "adaptive"
    # Reference: the closed-form velocity of the sine, within 5 % of its amplitude away
    # from the ends, as for the default.
    v_true = 2 * np.pi * 3 * 1e-3 * np.cos(2 * np.pi * 3 * t)
    assert np.max(np.abs(rec["v0"][50:-50] - v_true[50:-50])) < 0.05 * np.max(np.abs(v_true))


def test_smooth_reports_a_recording_without_markers(tmp_path, capsys) -> None:  # noqa: ANN001
    path = tmp_path / "bad.csv"
    write_csv(path, {"t": np.arange(20) * 1e-3})
    assert main(["smooth", str(path), "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert "myochain smooth: error:" in err and "no marker column" in err


@pytest.mark.parametrize("name", ["disp", "x0"])
def test_smooth_takes_a_record_of_one_displacement(tmp_path, name) -> None:  # noqa: ANN001
    # One displacement of any name (a record from outside the muscle chain): a 1.3 Hz
    # sine of 10 mm at 250 Hz with 0.01 mm noise; the acceleration's closed form is the
    # reference. Measured: 0.86 % RMSE of its RMS, the +-2 sd band covering every sample.
    rng = np.random.default_rng(3)
    t = np.arange(500) / 250.0
    w = 2 * np.pi * 1.3
    x = 0.01 * np.sin(w * t)
    path, out = tmp_path / "one.csv", tmp_path / "one_kin.csv"
    write_csv(path, {"t": t, name: x + 1e-5 * rng.standard_normal(t.size)})
    assert main(["smooth", str(path), "--out", str(out), "--quiet"]) == 0
    rec = read_recording(out)
    xs, v, a = ("xs0", "v0", "a0") if name == "x0" else (f"xs_{name}", f"v_{name}", f"a_{name}")
    assert set(rec.keys()) == {"t", name, xs, v, a, f"sd_{xs}", f"sd_{v}", f"sd_{a}"}
    a_true = -(w**2) * x
    err = rec[a] - a_true
    assert np.sqrt(np.mean(err**2)) <= 0.02 * np.sqrt(np.mean(a_true**2))
    assert np.mean(np.abs(err) <= 2 * rec[f"sd_{a}"]) >= 0.9
    # The sidecar gives every column its SI unit, whatever the marker's name.
    units = json.loads((tmp_path / "one_kin.csv.json").read_text(encoding="utf-8"))["units"]
    expected = {"t": "s", name: "m", xs: "m", v: "m/s", a: "m/s^2"}
    assert units == expected | {f"sd_{k}": u for k, u in expected.items() if k not in ("t", name)}


def test_default_takes_any_spacing_and_an_intensity_means_white_jerk(recording, tmp_path) -> None:  # noqa: ANN001
    path, t = recording
    rec = read_recording(path)
    table = {"t": t + 1e-4 * np.sin(t), **{k: rec[k] for k in rec.keys() if k != "t"}}
    jittered = tmp_path / "jittered.csv"
    write_csv(jittered, table)
    out = tmp_path / "kin.csv"
    # Non-uniform times: the default (select) smooths them with the adaptive model ...
    assert main(["smooth", str(jittered), "--out", str(out), "--quiet"]) == 0
    meta = read_recording(out).metadata
    assert meta["model"] == "select" and "intensity [m^2/s^7]" in meta  # the adaptive q_k
    # ... a stationary model refuses them, naming the spacing.
    assert main(["smooth", str(jittered), "--out", str(out), "--model", "white-jerk"]) == 2
    # An intensity without a model is white jerk's (m^2/s^5).
    assert main(["smooth", str(path), "--out", str(out), "--intensity", "10", "--quiet"]) == 0
    assert read_recording(out).metadata["model"] == "white-jerk"

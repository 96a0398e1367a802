"""Every command on C3D trials as a lab writes them (ezc3d's writer, in the test): markers
in mm along a tilted line of action with an origin marker and 40 unrelated markers, the
force as a voltage with a scale factor, three EMG channels in mV. The commands read them
through ``--mapping study.json`` (or the same options on the command line), and what they
read must be what was written, to the precision of C3D's float32 storage.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from _lab_files import (
    AXIS,
    CHANNELS,
    FORCE_SCALE,
    LABELS,
    MAPPING,
    NOISE,
    ORIGIN,
    OTHERS,
    P_RTOL,
    displacements,
    figure_c_trial,
    float32_projection_tolerance,
    write_c3d,
    write_mapping,
)

from myochain import Muscle, simulate
from myochain.cli import main
from myochain.signals import POSITIONS

#: Coordinates stay below 512 mm (origin near (120, 80, 60) mm, markers within 250 mm).
X_TOL = float32_projection_tolerance(512.0)


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    return figure_c_trial(tmp_path_factory.mktemp("lab"))


def _check_read(frame, trial):
    """x0..x4 and P_ext as written, EMG converted from mV to V."""
    x = displacements(trial["x"])
    for k, n in enumerate(POSITIONS):
        np.testing.assert_allclose(frame[n], x[k], rtol=0, atol=X_TOL, err_msg=n)
    np.testing.assert_allclose(frame["P_ext"], trial["P"], rtol=P_RTOL, atol=0)
    for k in range(3):
        # float32 of mV values, then 1e-3 V/mV: 2**-24 relative (atol for the zeros).
        np.testing.assert_allclose(
            frame[f"emg{k + 1}"], 1e-3 * trial["emg"][k], rtol=2.0**-24, atol=1e-15
        )


def test_inspect_lists_markers_channels_rates_and_gaps(trial, capsys):
    assert main(["inspect", trial["c3d"]]) == 0
    text = capsys.readouterr().out
    assert "C3D, 501 frames at 1000 Hz (0.5 s)" in text and "markers in mm" in text
    assert "46 marker(s)" in text and "5 analog channel(s) at 2000 Hz" in text
    assert main(["inspect", trial["c3d"], "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [m["label"] for m in data["markers"]] == [*LABELS, ORIGIN, *OTHERS]
    assert [c["label"] for c in data["analog"]] == list(CHANNELS)
    assert [c["unit"] for c in data["analog"]] == ["V", "mV", "mV", "mV", "V"]
    assert data["rate"] == 1000.0 and data["n_frames"] == 501 and data["duration"] == 0.5
    gaps = {m["label"]: m for m in data["markers"]}
    # As written: M03 NaN in frames 5-7, M07 marked invalid (residual -1) in frames 10-19.
    assert (gaps["M03"]["missing"], gaps["M03"]["invalid"], gaps["M03"]["longest_gap"]) == (3, 0, 3)
    assert (gaps["M07"]["missing"], gaps["M07"]["invalid"]) == (10, 10)
    assert gaps["M07"]["first_present"] == 0 and gaps["RFA1"]["missing"] == 0
    force = data["analog"][0]
    # Range in the file's unit (V): float32 of P / 250, to 2**-24 relative.
    assert force["maximum"] == pytest.approx(trial["P"].max() / FORCE_SCALE, rel=2.0**-23)


def test_smooth_reads_the_mapped_trial(trial, capsys):
    out = trial["dir"] / "kin.csv"
    fixed = ["--noise-sd", str(NOISE), "--intensity", "1e3"]  # no noise fit: fast
    assert main(["smooth", trial["c3d"], "--mapping", trial["study"], "--out", str(out),
                 *fixed, "--quiet"]) == 0  # fmt: skip
    frame = pd.read_csv(out)
    _check_read(frame, trial)
    for lab in (*LABELS, ORIGIN, *OTHERS):  # every marker kept, in m
        assert f"{lab}_X" in frame.columns and f"{lab}_residual" in frame.columns
    assert "analog.Aux" in frame.columns and "v0" in frame.columns
    side = json.loads((trial["dir"] / "kin.csv.json").read_text())["metadata"]
    assert json.loads(side["mapping"])["scale"] == {"P_ext": FORCE_SCALE}
    # The line of action found from x0 to the origin marker is the one written.
    e = np.array([float(v) for v in side["line_of_action"].split()])
    np.testing.assert_allclose(e, AXIS, atol=1e-6)  # float32 positions of ~0.25 m
    capsys.readouterr()


def test_options_on_the_command_line_replace_the_mapping_file(trial, tmp_path, capsys):
    # A wrong x0 and scale in the file, corrected on the command line; the axis given.
    bad = write_mapping(tmp_path / "bad.json", markers={**MAPPING["markers"], "x0": "M00"},
                        scale={"P_ext": 1.0})  # fmt: skip
    out = tmp_path / "kin.csv"
    argv = ["smooth", trial["c3d"], "--mapping", bad, "--markers", "x0=RFA1",
            "--scale", f"P_ext={FORCE_SCALE}", "--axis", ",".join(map(str, AXIS)),
            "--noise-sd", str(NOISE), "--intensity", "1e3", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    _check_read(pd.read_csv(out), trial)
    # Without the mapping file: every entry on the command line.
    m = MAPPING
    argv = ["smooth", trial["c3d"], "--markers",
            ",".join(f"{k}={v}" for k, v in m["markers"].items()),
            "--analog", ",".join(f"{k}={v}" for k, v in m["analog"].items()),
            "--scale", f"P_ext={FORCE_SCALE}", "--reference-frame", "0",
            "--noise-sd", str(NOISE), "--intensity", "1e3", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    _check_read(pd.read_csv(out), trial)
    capsys.readouterr()


def test_mapping_file_in_toml(trial, tmp_path, capsys):
    pytest.importorskip("tomllib", reason="TOML mapping files need Python 3.11 (tomllib)")
    m = MAPPING
    lines = ["[markers]", *(f'{k} = "{v}"' for k, v in m["markers"].items()), "[analog]",
             *(f'{k} = "{v}"' for k, v in m["analog"].items()), "[scale]",
             f"P_ext = {FORCE_SCALE}"]  # fmt: skip
    study = tmp_path / "study.toml"
    study.write_text("\n".join(lines) + "\n")
    out = tmp_path / "kin.csv"
    assert main(["smooth", trial["c3d"], "--mapping", str(study), "--noise-sd", str(NOISE),
                 "--intensity", "1e3", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    _check_read(pd.read_csv(out), trial)
    capsys.readouterr()


def test_batch_runs_a_folder_of_trials_with_one_mapping(tmp_path, capsys):
    trials = tmp_path / "trials"
    trials.mkdir()
    t = np.arange(301) * 2e-3
    written = {}
    for seed in (1, 2, 3):
        pr_load = 10.0 * seed * (t > 0.1)
        res = simulate(Muscle(), t, {"P_ext": pr_load})
        x = np.vstack([res[n] for n in POSITIONS])
        write_c3d(trials / f"s{seed}.c3d", t, x, pr_load)
        written[f"s{seed}"] = (x, pr_load)
    study = write_mapping(tmp_path / "study.json")
    out = tmp_path / "results.csv"
    assert main(["batch", str(trials), "--pattern", "*.c3d", "--mapping", study,
                 "--steps", "summary", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    table = pd.read_csv(out).set_index("name")
    assert list(table.index) == ["s1", "s2", "s3"] and table["ok"].all()
    for name, (x, P) in written.items():
        row = table.loc[name]
        assert row["summary.rate"] == pytest.approx(500.0, rel=1e-12)
        assert row["summary.P_ext_max"] == pytest.approx(P.max(), rel=P_RTOL)
        for k in range(5):
            assert row[f"summary.x{k}_min"] == pytest.approx(x[k].min() - x[k, 0], abs=X_TOL)
    capsys.readouterr()

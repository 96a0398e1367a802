"""``myochain identify`` on laboratory recordings: options, diagnostics, one line each."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _lab_recordings import MUSCLE_B, lab_recording

from myochain.cli import main

LEVELS = (5.0, 12.0, 20.0)


def _masses(m) -> str:
    return ",".join(repr(float(v)) for v in m)


@pytest.fixture(scope="module")
def lab_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("lab") / "lab.csv"
    lab_recording(MUSCLE_B, levels=LEVELS, seed=11).write_csv(path)
    return path


def _identify(path, out, masses, *extra):
    return main(["identify", str(path), "--out", str(out), "--masses", _masses(masses),
                 "--per", "none", "--quiet", *extra])  # fmt: skip


def test_clean_recording_says_nothing_and_reports_its_choices(lab_csv, tmp_path, capsys):
    out = tmp_path / "p.json"
    assert _identify(lab_csv, out, MUSCLE_B.m) == 0
    err = capsys.readouterr().err
    assert "warning" not in err, err
    data = json.loads(out.read_text())
    # Reference: the true parameters; the acceptance limits (K 1 %, L 5 %).
    np.testing.assert_allclose(data["K"], MUSCLE_B.K, rtol=0.01)
    np.testing.assert_allclose(data["L"], MUSCLE_B.L, rtol=0.05)
    assert data["diagnostics"]["verdict"] == "ok" and data["diagnostics"]["problems"] == []
    # a recording at rest, held steps, no drift: the choice the likelihood must make
    assert data["choices"]["hold"]["value"] == "zoh"
    assert data["choices"]["drift"]["value"] == "none"
    assert data["choices"]["initial_state"]["value"] in ("rest", "equilibrium")
    assert len(data["K_se"]) == 5 and all(v > 0 for v in data["L_se"])


def test_wrong_masses_warn_in_one_plain_line_each(lab_csv, tmp_path, capsys):
    out = tmp_path / "p.json"
    assert _identify(lab_csv, out, 2 * MUSCLE_B.m) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and all(ln.startswith("myochain identify: warning: ") for ln in lines), err
    assert "Warning:" not in err and "warnings.warn" not in err  # no raw Python text
    assert any("masses" in ln and "--masses" in ln for ln in lines), err
    # whole: not shortened in the middle to the line limit of the console
    assert all(" ... " not in ln for ln in lines if "masses" in ln), err
    data = json.loads(out.read_text())
    assert data["diagnostics"]["verdict"] != "ok"
    codes = [p["code"] for p in data["diagnostics"]["problems"]]
    assert "masses_contradicted" in codes
    assert all(p["message"] and "\n" not in p["message"] for p in data["diagnostics"]["problems"])
    # the interval of the common mass scale (Wald, at the level of the test) excludes the
    # masses as given
    lo, hi = data["diagnostics"]["mass_scale"]["interval"]
    assert not lo <= 1.0 <= hi, (lo, hi)


def test_fixed_options_and_steps_by_hand(lab_csv, tmp_path, capsys):
    out = tmp_path / "p.json"
    onsets = ",".join(str(float(k)) for k in range(1, 2 * len(LEVELS) + 1))
    status = _identify(lab_csv, out, MUSCLE_B.m, "--hold", "zoh", "--drift", "none",
                       "--initial-state", "rest", "--steps", onsets)  # fmt: skip
    assert status == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    for key in ("hold", "drift", "initial_state"):
        assert data["choices"][key]["why"] == "given"
    np.testing.assert_allclose(data["K"], MUSCLE_B.K, rtol=0.01)
    # the same steps from a CSV of onsets
    table = tmp_path / "steps.csv"
    table.write_text("onset\n" + "\n".join(onsets.split(",")) + "\n")
    out2 = tmp_path / "p2.json"
    assert _identify(lab_csv, out2, MUSCLE_B.m, "--steps", str(table)) == 0
    assert len(json.loads(out2.read_text())["segmentation"]) == 2 * len(LEVELS)


@pytest.mark.parametrize(
    ("steps", "message"),
    [("a,b", "--steps must be onset times"), ("", "--steps needs at least one onset")],
)
def test_bad_steps(lab_csv, tmp_path, capsys, steps, message):
    status = _identify(lab_csv, tmp_path / "p.json", MUSCLE_B.m, "--steps", steps)
    assert status == 2
    assert message in capsys.readouterr().err

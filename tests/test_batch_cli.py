"""``myochain batch DIR``: results table, failures by name, exit status."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from myochain.cli import main

DATA = Path(__file__).parent / "data"
MAP = "x0=INS,x1=B1,x2=B2,x3=B3,x4=B4,origin=ORI"


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "good.trc").write_bytes((DATA / "muscle_markers.trc").read_bytes())
    (tmp_path / "other.trc").write_bytes((DATA / "two_markers_comma.trc").read_bytes())
    return tmp_path


def test_batch_writes_results_and_reports_failures(folder, capsys):
    out = folder / "res" / "results.csv"
    status = main(
        ["batch", str(folder), "--pattern", "*.trc", "--markers", MAP, "--out", str(out), "--quiet"]
    )
    assert status == 1  # one trial failed
    text = capsys.readouterr().out
    assert "FAILED other: read: MappingError" in text
    df = pd.read_csv(out).set_index("name")
    assert list(df.index) == ["good", "other"]
    assert bool(df.loc["good", "ok"]) and not bool(df.loc["other", "ok"])
    # Values from tests/data/README.md: x0 reaches -2.0 mm at the last frame.
    assert df.loc["good", "summary.x0_min"] == pytest.approx(-2.0e-3, abs=2e-7)
    assert df.loc["good", "summary.rate"] == pytest.approx(100.0, rel=1e-9)


def test_batch_all_ok_with_two_jobs(folder, capsys):
    (folder / "other.trc").unlink()
    status = main(["batch", str(folder), "--pattern", "*.trc", "--markers", MAP, "--jobs", "2"])
    assert status == 0
    assert "1 trial(s), 0 failed" in capsys.readouterr().out


def test_batch_usage_errors(folder, capsys):
    assert main(["batch", str(folder / "nope")]) == 2
    assert main(["batch", str(folder), "--pattern", "*.c3d"]) == 2
    assert main(["batch", str(folder), "--pattern", "*.trc", "--steps", "bogus"]) == 2
    err = capsys.readouterr().err
    assert "not a folder" in err and "no file matches" in err and "'bogus' is neither" in err


def test_batch_params_reach_the_steps(tmp_path, capsys):
    import numpy as np

    from myochain import Muscle, MuscleParameters, StepSignal, simulate
    from myochain.io import Recording

    t = np.arange(201) * 1e-3
    res = simulate(Muscle(), t, {"P_ext": StepSignal.pulse(20.0, 0.02, 0.1)})
    cols = {f"x{k}": res[f"x{k}"] for k in range(5)}
    Recording(t, {**cols, "P_ext": res["P_ext"]}).write_csv(tmp_path / "trial.csv")
    stiff = MuscleParameters.paper().replace(K=2 * MuscleParameters.paper().K)
    stiff.save(tmp_path / "stiff.json")
    out_paper, out_stiff = tmp_path / "paper.csv", tmp_path / "stiff.csv"
    args = ["batch", str(tmp_path), "--pattern", "trial.csv", "--steps", "simulate", "--quiet"]
    assert main([*args, "--out", str(out_paper)]) == 0
    assert main([*args, "--params", str(tmp_path / "stiff.json"), "--out", str(out_stiff)]) == 0
    capsys.readouterr()
    # Same model as the recording: the markers are reproduced (CSV keeps repr floats) ...
    assert pd.read_csv(out_paper)["simulate.rms_x0"][0] < 1e-15
    # ... twice the stiffness roughly halves the stretch: a millimetre-sized misfit.
    assert pd.read_csv(out_stiff)["simulate.rms_x0"][0] > 1e-3

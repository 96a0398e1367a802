"""``myochain analyze`` and the ``analysis`` step of ``myochain demo``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from myochain import MuscleParameters
from myochain.cli import main


def test_analyze_writes_json_and_bode(tmp_path, capsys):
    out, fig = tmp_path / "a" / "out.json", tmp_path / "bode.png"
    status = main(["analyze", "--json", str(out), "--bode", str(fig), "--pairs", "x0:P_ext,x4:P11"])
    assert status == 0
    data = json.loads(out.read_text())
    p = MuscleParameters.paper()
    assert len(data["poles"]) == 10 and all(len(z) == 2 for z in data["poles"])
    assert len(data["modes"]) == 10 and {"wn", "zeta", "frequency"} <= set(data["modes"][0])
    # Closed forms: springs in series; P11 alone moves the origin end by P11/K4.
    assert data["dc_gain"]["x0/P_ext"] == pytest.approx(-np.sum(1 / p.K), rel=1e-12)
    assert data["dc_gain"]["x4/P11"] == pytest.approx(1 / p.K[4], rel=1e-12)
    k = data["kernels"]
    assert len(k["s"]) == 8 and len(k["A"]) == 3 and len(k["B"]) == 8
    assert k["A"][2] == pytest.approx(-p.m[0], rel=1e-14)
    assert {"P11", "P12", "P2", "P31", "P32"} <= set(k["D"])
    assert fig.stat().st_size > 1000
    assert "A0 =" in capsys.readouterr().out


def test_analyze_params_file(tmp_path):
    params = MuscleParameters.paper().replace(K=[3e4, 4e3, 2e3, 4e3, 3e4])
    path = tmp_path / "p.json"
    params.save(str(path))
    out = tmp_path / "o.json"
    assert main(["analyze", "--params", str(path), "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["dc_gain"]["x0/P_ext"] == pytest.approx(-np.sum(1 / params.K), rel=1e-12)


@pytest.mark.parametrize("pairs", ["x9:P_ext", "x0:P7", "x0"])
def test_analyze_bad_pairs(pairs, capsys):
    assert main(["analyze", "--pairs", pairs]) == 2
    err = capsys.readouterr().err
    assert err.startswith("myochain analyze: error:") and len(err.strip().splitlines()) == 1


def test_demo_analysis_step(tmp_path):
    from myochain.demo import run_demo

    report = run_demo(str(tmp_path), steps=["analysis"], verbose=False)
    (section,) = report.sections
    assert "analysis_bode.png" in section.figures
    assert all((tmp_path / f).exists() for f in section.figures)
    assert len(section.table) == 10
    # eq. 7 line 1 on the smooth protocol, reported in the text
    resid = float(section.text.rsplit("= ", 1)[1])
    assert resid < 1e-8

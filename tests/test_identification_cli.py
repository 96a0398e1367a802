"""``myochain identify`` and the demo step "identification"."""

from __future__ import annotations

import json

import numpy as np
import pytest

from myochain import Muscle, MuscleParameters, write_csv
from myochain.cli import main
from myochain.demo import run_demo
from myochain.identification import simulate_protocol, stepwise_protocol

PAPER = MuscleParameters.paper()
MASSES = ",".join(repr(float(v)) for v in PAPER.m)


@pytest.fixture(scope="module")
def settled_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "settled.csv"
    pr = stepwise_protocol((5.0, 10.0, 15.0), step_duration=2.0, rate=1000.0)
    simulate_protocol(Muscle(PAPER), pr, noise_sd=0.0, derivatives=True).write_csv(path)
    return path


def test_paper_method_writes_loadable_parameters(settled_csv, tmp_path, capsys):
    out, fig = tmp_path / "sub" / "p.json", tmp_path / "fig.png"
    status = main(
        ["identify", str(settled_csv), "--out", str(out), "--method", "paper",
         "--masses", MASSES, "--report", str(fig)]
    )  # fmt: skip
    assert status == 0
    params = MuscleParameters.load(out)
    # Reference: the true parameters of the simulated recording; exact method, 1e-6.
    np.testing.assert_allclose(params.K, PAPER.K, rtol=1e-6)
    np.testing.assert_allclose(params.L, PAPER.L, rtol=1e-6)
    np.testing.assert_array_equal(params.m, PAPER.m)
    data = json.loads(out.read_text())
    assert data["method"] == "paper" and len(data["per_step"]) == 6
    assert {w["work"] for w in data["per_work"]} == {"lengthening", "shortening"}
    assert fig.stat().st_size > 0
    assert "part 2: K = 1500 N/m" in capsys.readouterr().out


def test_greybox_method_with_base_parameters(tmp_path):
    rec = tmp_path / "noisy.csv"
    pr = stepwise_protocol(step_duration=1.0, rate=1000.0)
    simulate_protocol(Muscle(PAPER), pr, noise_sd=2e-5, rng=42).write_csv(rec)
    base = tmp_path / "base.json"
    PAPER.replace(K=1.1 * PAPER.K, L=0.8 * PAPER.L).save(base)
    out = tmp_path / "g.json"
    status = main(["identify", str(rec), "--out", str(out), "--params", str(base), "--per", "none"])
    assert status == 0
    data = json.loads(out.read_text())
    params = MuscleParameters.load(out)
    # Reference: the true parameters; acceptance tolerances of the grey-box fit.
    np.testing.assert_allclose(params.K, PAPER.K, rtol=5e-3)
    np.testing.assert_allclose(params.L, PAPER.L, rtol=3e-2)
    assert len(data["K_se"]) == 5 and all(v > 0 for v in data["L_se"])
    assert data["per_step"] == [] and data["method"] == "greybox"


def test_missing_masses_is_a_usage_error(settled_csv, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["identify", str(settled_csv), "--out", str(tmp_path / "p.json")])
    assert exc.value.code == 2
    assert "--masses" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("masses", "message"),
    [("1,2,3", "--masses needs 5 values"), ("a,b,c,d,e", "--masses must be 5 numbers")],
)
def test_bad_masses(settled_csv, tmp_path, capsys, masses, message):
    status = main(
        ["identify", str(settled_csv), "--out", str(tmp_path / "p.json"), "--masses", masses]
    )
    assert status == 2
    assert message in capsys.readouterr().err


def test_recording_without_steps(tmp_path, capsys):
    t = np.arange(500) * 1e-3
    table = {"t": t, **{f"x{k}": np.zeros(t.size) for k in range(5)}, "P_ext": np.ones(t.size)}
    path = tmp_path / "flat.csv"
    write_csv(path, table)
    status = main(["identify", str(path), "--out", str(tmp_path / "p.json"), "--masses", MASSES])
    assert status == 2
    assert "the load does not vary" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()


def test_demo_step(tmp_path):
    report = run_demo(str(tmp_path), steps=["identification"], verbose=False)
    (section,) = report.sections
    assert section.title == "Identification of stiffness and damping"
    assert section.figures == ["identification_residuals.png"]
    assert (tmp_path / "identification_residuals.png").exists()
    assert len(section.table) == 5
    for row, K, L in zip(section.table, PAPER.K, PAPER.L, strict=True):
        assert row["K true [N/m]"] == K and row["L true [N s/m]"] == L
        # Reference: the true parameters; acceptance tolerances of the grey-box fit.
        assert row["K grey-box [N/m]"] == pytest.approx(K, rel=5e-3)
        assert row["L grey-box [N s/m]"] == pytest.approx(L, rel=3e-2)
        assert row["K paper [N/m]"] == pytest.approx(K, rel=1e-6)
    assert "Grey-box output-error fit" in section.text

"""Verification (paper, section 5) and the invert / verify commands."""

import json

import numpy as np
import pytest
from _forces_cases import (
    exact_recording,
    figure_c_fine,
    noisy_recording,
    true_forces,
    unbalanced_simulation,
)

from myochain import Muscle, Recording, RecordingError, read_recording
from myochain.cli import main
from myochain.forces import invert, verify


@pytest.fixture(scope="module")
def rec():
    return exact_recording(figure_c_fine(), step=10)


def test_true_forces_reproduce_the_recording():
    # the true forces (the simulation's inputs, held on the same grid) reproduce every signal
    sim = unbalanced_simulation(1.0, np.arange(2001) * 1e-4)
    truth = true_forces(sim)
    ver = verify(Muscle(), exact_recording(sim), {n: truth[n] for n in ("f1", "f2", "f3", "f4")})
    for name in ("x0", "x2", "x3", "v2", "a2", "P_ten_or"):
        fit = ver.fit(name)
        assert fit.nrmse <= 1e-9, name
        assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    assert ver.fit("P_ten_in").rmse == 0.0  # eq. 10: P_ten_in is P_ext
    assert ver.fit("P_ten_or").reference.startswith("eq. 11")


def test_wrong_forces_are_seen(rec):
    truth = true_forces(figure_c_fine(), step=10)
    forces = {n: 1.3 * truth[n] for n in ("f1", "f2", "f3", "f4")}
    ver = verify(Muscle(), rec, forces)
    assert ver.fit("x2").nrmse > 0.05  # 30 % too large forces: clearly off


def test_emg_correlation_and_lag(rec):
    # EMG envelope of part III leading P2 by 30 ms (an electromechanical delay)
    res = invert(Muscle(), rec, "unbalanced", closure="least-imbalance", kernel_residual=False)
    dt = rec.dt
    shift = int(round(0.03 / dt))
    emg = np.roll(res["P2"], -shift)
    emg[-shift:] = 0.0
    cols = dict(rec.columns)
    cols["emg2"] = emg
    ver = verify(Muscle(), Recording(rec.t, cols), res, max_lag=0.1, emg_cutoff=200.0)
    (cmp,) = ver.emg
    assert cmp.part == "III" and cmp.emg == "emg2"
    assert cmp.lag == pytest.approx(0.03, abs=2 * dt)
    assert cmp.best_correlation > 0.99


def test_forces_of_wrong_length(rec):
    with pytest.raises(RecordingError, match="samples"):
        verify(Muscle(), rec, {n: np.zeros(7) for n in ("f1", "f2", "f3", "f4")})
    with pytest.raises(RecordingError, match="f4"):
        verify(Muscle(), rec, {n: np.zeros(rec.t.size) for n in ("f1", "f2", "f3")})


def test_cli_invert_and_verify(tmp_path):
    rec = noisy_recording(figure_c_fine(), seed=3)
    path = tmp_path / "rec.csv"
    rec.write_csv(path)
    out = tmp_path / "forces.csv"
    fig = tmp_path / "fig.png"
    status = main(["invert", str(path), "--out", str(out), "--model", "joint", "--plot", str(fig)])
    assert status == 0
    forces = read_recording(out)
    for n in ("f1", "f2", "f3", "f4", "P11", "P12", "P2", "P31", "P32", "sd_f1", "sd_P2"):
        assert n in forces, n
    assert fig.stat().st_size > 0
    js = tmp_path / "ver.json"
    assert main(["verify", str(path), "--forces", str(out), "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    names = {r["name"]: r for r in data["quantitative"]}
    assert names["x2"]["nrmse"] < 0.02  # markers reproduced within the noise
    # The commands give what the Python route gives: the forces file keeps the joint
    # estimate's state at t[0], where verify starts its simulation (without it, the
    # markers' RMSE came out 2-4 % larger than the report of the same record said).
    ref = verify(Muscle(), rec, invert(Muscle(), rec, "joint"))
    for f in ref.fits:
        if f.name in ("x0", "x1", "x2", "x3", "x4"):
            assert names[f.name]["rmse"] == pytest.approx(f.rmse, rel=1e-9), f.name


def test_cli_errors(tmp_path, capsys):
    rec = exact_recording(figure_c_fine(), step=100, derivatives=False)
    cols = {k: v for k, v in rec.columns.items() if k != "P_ext"}
    path = tmp_path / "no_pext.csv"
    Recording(rec.t, cols).write_csv(path)
    assert main(["invert", str(path), "--out", str(tmp_path / "f.csv")]) == 2
    assert "P_ext" in capsys.readouterr().err
    good = tmp_path / "rec.csv"
    rec.write_csv(good)
    forces = tmp_path / "forces.csv"
    Recording(
        rec.t[:-1], {n: np.zeros(rec.t.size - 1) for n in ("f1", "f2", "f3", "f4")}
    ).write_csv(forces)
    assert main(["verify", str(good), "--forces", str(forces)]) == 2
    assert "time column" in capsys.readouterr().err


def test_smoothed_derivatives_are_compared_like_with_like():
    # Noisy 1 kHz markers carry no derivatives, so the velocities and accelerations of the
    # recording come from the smoother. With the true forces (the simulation's own inputs,
    # the independent reference) the simulated markers, passed through the same smoother,
    # must match them closely; a smoother cannot follow the sub-millisecond transients of
    # the load steps, so a comparison with the raw simulated accelerations would not.
    fine = figure_c_fine()
    noisy = noisy_recording(fine, seed=5)
    truth = true_forces(fine, step=100)
    ver = verify(Muscle(), noisy, {n: truth[n] for n in ("f1", "f2", "f3", "f4")})
    for k in range(4):  # x4 barely moves (NRMSE is relative to its tiny range)
        assert ver.fit(f"v{k}").nrmse < 0.05
        assert ver.fit(f"a{k}").nrmse < 0.10
        assert "alike" in ver.fit(f"a{k}").reference

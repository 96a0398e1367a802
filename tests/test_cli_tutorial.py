"""The command-line tutorial of the README and docs/tutorial.rst, run on files in a
temporary folder: simulate a stepwise protocol with marker noise, identify K and L,
simulate figure C with noise, smooth, invert, verify. Every CSV written is read with
``pandas.read_csv(path)`` and no options, and must hold the very values that the same
computation through the Python API gives (the writer's values: exact equality, since the
text of a float written by myochain reads back to the same float).
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pandas as pd
import pytest

from myochain import Muscle, MuscleParameters, estimate_kinematics, invert, simulate
from myochain.cli import main
from myochain.identification import stepwise_protocol
from myochain.inputs import figure_c_inputs
from myochain.io import read_recording
from myochain.io.kinematic_columns import SMOOTHED_POSITIONS
from myochain.signals import INPUTS, OUTPUTS, POSITIONS

MASSES = "5e-5,0.01187,0.076,0.01187,1.1e-4"
NOISE = 2e-5


def _noisy(table: dict, seed: int) -> dict:
    """What ``simulate --noise-sd`` documents: noisy x0..x4 (one normal draw per marker
    and sample, x0 first), the noise-free outputs as true_<name>."""
    rng = np.random.default_rng(seed)
    out = {"t": table["t"], **{n: table[n] for n in INPUTS}}
    for n in POSITIONS:
        out[n] = table[n] + rng.normal(0.0, NOISE, table[n].size)
    out.update({f"true_{n}": table[n] for n in OUTPUTS})
    return out


def _json(path: str) -> dict:
    return json.loads(pathlib.Path(path).read_text())


def _same(frame: pd.DataFrame, expected: dict) -> None:
    assert list(frame.columns) == list(expected)
    for name, values in expected.items():
        np.testing.assert_array_equal(frame[name].to_numpy(), np.asarray(values), err_msg=name)


@pytest.fixture(scope="module")
def tutorial(tmp_path_factory):
    d = tmp_path_factory.mktemp("tutorial")
    f = {k: str(d / k) for k in ("protocol.csv", "params.json", "figc.csv", "kin.csv")}
    f["forces.csv"], f["check.json"] = str(d / "forces.csv"), str(d / "check.json")
    steps = [
        ["simulate", "--preset", "stepwise", "--levels", "10,20", "--step-duration", "0.5",
         "--noise-sd", str(NOISE), "--seed", "1", "--out", f["protocol.csv"]],
        ["identify", f["protocol.csv"], "--masses", MASSES, "--per", "none",
         "--out", f["params.json"]],
        ["simulate", "--preset", "figure-c", "--dt", "1e-3", "--noise-sd", str(NOISE),
         "--seed", "2", "--out", f["figc.csv"]],
        ["smooth", f["figc.csv"], "--out", f["kin.csv"]],
        ["invert", f["kin.csv"], "--params", f["params.json"], "--out", f["forces.csv"]],
        ["verify", f["kin.csv"], "--params", f["params.json"], "--forces", f["forces.csv"],
         "--json", f["check.json"]],
    ]  # fmt: skip
    for argv in steps:
        assert main(argv) == 0, argv
    return f


def test_simulated_protocol_reads_with_pandas(tutorial):
    protocol = stepwise_protocol([10.0, 20.0], step_duration=0.5, rate=1000.0)
    t = np.arange(protocol.t.size) * 1e-3
    sim = simulate(Muscle(), t, {"P_ext": protocol.P_ext})
    expected = _noisy(dict(sim.to_pandas()), seed=1)
    _same(pd.read_csv(tutorial["protocol.csv"]), expected)
    side = _json(tutorial["protocol.csv"] + ".json")
    assert side["metadata"]["noise_sd_m"] == NOISE and side["metadata"]["seed"] == 1
    assert side["units"]["x0"] == "m" and side["rows"] == t.size


def test_identified_parameters_within_their_standard_errors(tutorial):
    params = MuscleParameters.load(tutorial["params.json"])
    data = _json(tutorial["params.json"])
    truth = MuscleParameters.paper()
    # Calibrated standard errors: each estimate within 4 se of the truth (a 99.99 %
    # band), and the se small (K within 2 %, L within 5 % of the truth at 0.02 mm noise).
    for name in ("K", "L"):
        est, se, true = getattr(params, name), np.array(data[f"{name}_se"]), getattr(truth, name)
        assert np.all(np.abs(est - true) <= 4 * se), (name, est, true, se)
        assert np.all(se / true < (0.02 if name == "K" else 0.05)), (name, se / true)


def test_smoothed_file_keeps_the_recording_and_adds_the_estimates(tutorial):
    rec = read_recording(tutorial["figc.csv"])
    kin = estimate_kinematics(rec.t, rec)
    frame = pd.read_csv(tutorial["kin.csv"])
    # Every input column unchanged, the raw markers included.
    _same(frame[list(pd.read_csv(tutorial["figc.csv"]).columns)], {"t": rec.t, **rec.columns})
    for i, n in enumerate(SMOOTHED_POSITIONS):
        np.testing.assert_array_equal(frame[n], kin.position[i])
        np.testing.assert_array_equal(frame[f"sd_{n}"], kin.sd_position[i])
    for i in range(5):
        np.testing.assert_array_equal(frame[f"v{i}"], kin.velocity[i])
        np.testing.assert_array_equal(frame[f"a{i}"], kin.acceleration[i])
        np.testing.assert_array_equal(frame[f"sd_a{i}"], kin.sd_acceleration[i])
    # The exact derivatives of the simulation are not taken for measurements.
    assert "v0" not in rec and "true_v0" in frame.columns
    side = _json(tutorial["kin.csv"] + ".json")
    assert side["metadata"]["derivatives"] == "estimated"


def test_forces_of_smoothed_markers_come_from_the_joint_smoother(tutorial):
    # The smoothed file's v, a are estimates: the default leaves them to the joint
    # smoother on the raw markers the file keeps (eq. 5 would amplify their errors).
    rec = read_recording(tutorial["kin.csv"])
    params = MuscleParameters.load(tutorial["params.json"])
    expected = invert(Muscle(params), rec, "joint").to_pandas()
    frame = pd.read_csv(tutorial["forces.csv"])
    _same(frame, dict(expected))
    # The forces come with their uncertainty.
    assert "sd_f1" in frame.columns and np.all(frame["sd_f1"] > 0)


def test_verification_reproduces_the_markers(tutorial):
    check = _json(tutorial["check.json"])
    fits = {f["name"]: f for f in check["quantitative"]}
    # The markers are reproduced to a few percent of their swing (forces from smoothed
    # derivatives of 0.02 mm noise; the forces guide reports 1-3 % for the markers) and
    # the a0 figure is not hidden by the start-up spike of the light mass m0.
    for n in POSITIONS:
        assert fits[n]["nrmse"] < 0.05, (n, fits[n])
    assert fits["a0"]["nrmse"] > 0.01


def test_simulated_figure_c_reads_with_pandas(tutorial):
    t = np.arange(501) * 1e-3
    sim = simulate(Muscle(), t, figure_c_inputs())
    _same(pd.read_csv(tutorial["figc.csv"]), _noisy(dict(sim.to_pandas()), seed=2))

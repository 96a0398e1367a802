"""``identify``, ``invert`` and ``verify`` on C3D trials as a lab writes them (see
``_lab_files.py``): a stepwise protocol for the identification, figure C for the forces;
the commands read the trials through the study's mapping file and must succeed with the
accuracy they have on CSV recordings.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from _lab_files import (
    NOISE,
    P_RTOL,
    displacements,
    figure_c_trial,
    float32_projection_tolerance,
    write_c3d,
    write_mapping,
)

from myochain import Muscle, MuscleParameters
from myochain.cli import main
from myochain.identification import simulate_protocol, stepwise_protocol
from myochain.io import read_any
from myochain.signals import POSITIONS

MASSES = ",".join(repr(float(v)) for v in MuscleParameters.paper().m)
#: Coordinates stay below 512 mm (origin near (120, 80, 60) mm, markers within 250 mm).
X_TOL = float32_projection_tolerance(512.0)


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    return figure_c_trial(tmp_path_factory.mktemp("lab"))


@pytest.fixture(scope="module")
def protocol(tmp_path_factory):
    d = tmp_path_factory.mktemp("protocol")
    pr = stepwise_protocol((10.0, 20.0), step_duration=0.5, rate=200.0)
    rec = simulate_protocol(Muscle(), pr, noise_sd=NOISE, rng=1)
    write_c3d(d / "protocol.c3d", rec.t, rec.markers, rec.P_ext)
    return {"c3d": str(d / "protocol.c3d"), "study": write_mapping(d / "study.json"), "rec": rec}


def test_invert_and_verify_on_the_trial(trial, capsys):
    forces, check = trial["dir"] / "forces.csv", trial["dir"] / "check.json"
    assert main(["invert", trial["c3d"], "--mapping", trial["study"], "--out", str(forces),
                 "--quiet"]) == 0  # fmt: skip
    frame = pd.read_csv(forces)
    # t = frame / rate (the C3D time base), written in full precision.
    np.testing.assert_array_equal(frame["t"], np.arange(501) / 1000.0)
    side = json.loads((trial["dir"] / "forces.csv.json").read_text())["metadata"]
    # markers only: the default model is the joint smoother
    assert side["source"] == trial["c3d"] and side["model"] == "joint"
    # the summary's warnings travel with the file (a list, empty or not)
    out = capsys.readouterr().out
    assert isinstance(side["warnings"], list)
    assert all(f"warning: {w}" in out for w in side["warnings"])
    assert main(["verify", trial["c3d"], "--mapping", trial["study"], "--forces", str(forces),
                 "--json", str(check), "--quiet"]) == 0  # fmt: skip
    fits = {f["name"]: f for f in json.loads(check.read_text())["quantitative"]}
    # The markers reproduced to a few per cent of their swing (forces of the joint
    # smoother from 0.02 mm noise; the forces guide reports 1-3 %), as from a CSV.
    for n in POSITIONS:
        assert fits[n]["nrmse"] < 0.05, (n, fits[n])
    capsys.readouterr()


def test_identify_on_a_protocol_trial(protocol, tmp_path, capsys):
    out = tmp_path / "params.json"
    assert main(["identify", protocol["c3d"], "--mapping", protocol["study"], "--masses",
                 MASSES, "--per", "none", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    params, data = MuscleParameters.load(out), json.loads(out.read_text())
    truth = MuscleParameters.paper()
    # Calibrated standard errors: each estimate within 4 se of the truth (99.99 %).
    for name in ("K", "L"):
        est, se = getattr(params, name), np.array(data[f"{name}_se"])
        assert np.all(se > 0) and np.all(np.abs(est - getattr(truth, name)) <= 4 * se), name
    rec = read_any(protocol["c3d"], protocol["study"])
    want = displacements(protocol["rec"].markers)
    np.testing.assert_allclose(rec.markers, want, rtol=0, atol=X_TOL)
    np.testing.assert_allclose(rec.P_ext, protocol["rec"].P_ext, rtol=P_RTOL, atol=0)
    capsys.readouterr()

"""``myochain invert``'s default model: the algebraic eq. 5 when the recording carries
derivatives, the joint smoother on markers alone (differentiating noisy markers twice
makes the algebraic models useless: 300 % errors were measured on 0.02 mm noise)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from myochain.cli import main
from myochain.signals import POSITIONS


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("auto")
    sim = d / "sim.csv"
    assert main(["simulate", "--preset", "figure-c", "--dt", "2e-3", "--out", str(sim),
                 "--quiet"]) == 0  # fmt: skip
    frame = pd.read_csv(sim)
    rng = np.random.default_rng(7)
    markers = frame[["t", *POSITIONS, "P_ext"]].copy()
    for n in POSITIONS:
        markers[n] = markers[n] + rng.normal(0.0, 2e-5, len(markers))
    only = d / "markers.csv"
    markers.to_csv(only, index=False)
    smoothed = d / "smoothed.csv"
    assert main(["smooth", str(only), "--out", str(smoothed), "--quiet"]) == 0
    return {"sim": str(sim), "markers": str(only), "smoothed": str(smoothed), "dir": d}


def _run(args, capsys):
    assert main([*args, "--quiet"]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize(
    ("source", "model"), [("sim", "balanced"), ("markers", "joint"), ("smoothed", "joint")]
)
def test_auto_is_the_model_the_columns_allow(files, source, model, capsys):
    auto, explicit = files["dir"] / f"{source}_auto.csv", files["dir"] / f"{source}_x.csv"
    text = _run(["invert", files[source], "--out", str(auto)], capsys)
    assert text.startswith(f"model: {model} (auto: ")
    _run(["invert", files[source], "--model", model, "--out", str(explicit)], capsys)
    # the default is that model, not an approximation of it: the same numbers
    pd.testing.assert_frame_equal(pd.read_csv(auto), pd.read_csv(explicit))


def test_smoothed_derivatives_leave_the_forces_to_the_joint_smoother(files, capsys):
    # `smooth -> invert` (the tutorial's chain) estimates the forces from the raw markers
    # the smoothed file keeps: the same numbers as `invert` on the markers themselves
    a, b = files["dir"] / "from_smoothed.csv", files["dir"] / "from_markers.csv"
    text = _run(["invert", files["smoothed"], "--out", str(a)], capsys)
    assert "are estimates (smoothed markers)" in text.splitlines()[0]
    _run(["invert", files["markers"], "--out", str(b)], capsys)
    pd.testing.assert_frame_equal(pd.read_csv(a), pd.read_csv(b))


def test_the_sidecar_lists_the_detected_steps(files, capsys):
    # A user's trial had to go to Python (steps_frame) to compare the detected steps with
    # the truth: the sidecar now carries them, the same rows as steps_frame()
    import json

    from myochain import Muscle, read_recording
    from myochain.forces import invert

    out = files["dir"] / "steps.csv"
    _run(["invert", files["markers"], "--out", str(out)], capsys)
    side = json.loads((files["dir"] / "steps.csv.json").read_text())["metadata"]
    frame = invert(Muscle(), read_recording(files["markers"])).joint.steps_frame()
    assert len(side["steps"]) == len(frame) >= 1
    for row, (_, ref) in zip(side["steps"], frame.iterrows(), strict=True):
        assert row["stepped"] == ref["stepped"]
        for key in ("time_s", "time_sd_samples", "f1", "f4", "sd_f1"):
            assert row[key] == pytest.approx(ref[key], rel=1e-12, abs=1e-15)


def test_the_sidecar_keeps_the_notes_the_prior_and_the_hold(files, capsys):
    # A user's trial: the CSV's sidecar kept the warnings but not the notes, so a reader
    # of the file alone could not see which prior (or average of priors) and which hold
    # of P_ext the forces came from. The truth: the same invert run from Python, with the
    # model the command line chose (it says why on its own line).
    import json

    from myochain import Muscle, read_recording
    from myochain.forces import invert

    out = files["dir"] / "notes.csv"
    _run(["invert", files["markers"], "--out", str(out)], capsys)
    side = json.loads((files["dir"] / "notes.csv.json").read_text())["metadata"]
    res = invert(Muscle(), read_recording(files["markers"]), "joint")
    assert side["notes"] == list(res.notes) and side["notes"]
    assert side["model_reason"].startswith("auto: ")
    assert side["prior"] == res.joint.prior and side["hold"] == res.joint.hold
    assert side["prior_weights"] == pytest.approx(res.joint.prior_weights, rel=1e-12)

"""Built-in batch steps that call the other capabilities: smooth, identify, invert.

Reference values: the coefficients and forces the recordings were simulated with."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from myochain import Muscle, MuscleParameters, figure_c_inputs, simulate
from myochain.batch import process_many
from myochain.batch.pipeline import identify, invert_forces, smooth
from myochain.io import Recording

DT = 1e-3


@pytest.fixture(scope="module")
def figure_c_rec():
    t = np.arange(501) * DT
    res = simulate(Muscle(), t, figure_c_inputs())
    cols = {f"x{k}": res[f"x{k}"] for k in range(5)}
    cols["P_ext"] = res["P_ext"]
    return Recording(t, cols, source="figure_c"), res


def test_smooth_adds_derivatives_and_keeps_raw(figure_c_rec):
    clean, res = figure_c_rec
    rng = np.random.default_rng(7)
    noisy = Recording(
        clean.t,
        {
            **clean.columns,
            **{f"x{k}": clean[f"x{k}"] + 2e-5 * rng.standard_normal(len(clean)) for k in range(5)},
        },
    )
    out, values = smooth(noisy)
    np.testing.assert_array_equal(out["x0"], noisy["x0"])  # the raw markers stay
    assert {"xs0", "v0", "a4", "sd_xs0", "sd_a4"} <= set(out.columns)
    for k in range(5):
        # The ML noise level is close to the 0.02 mm that was added (501 samples: ~10 %).
        assert values[f"noise_sd_x{k}"] == pytest.approx(2e-5, rel=0.15)
        err_raw = np.std(noisy[f"x{k}"] - res[f"x{k}"])
        err_smooth = np.std(out[f"xs{k}"] - res[f"x{k}"])
        assert err_smooth < err_raw


def test_invert_recovers_figure_c_forces(figure_c_rec):
    rec, res = figure_c_rec
    # Balanced model: P1 = P11 = P12 and so on; noise-free markers, 1 ms sampling
    # (derivatives from the data): 1 % on the mean force over the recording.
    out, values = invert_forces(rec, model="balanced")
    for name, true in (("P1", "P11"), ("P2", "P21"), ("P3", "P31")):
        assert values[f"mean_{name}"] == pytest.approx(np.mean(res[true]), rel=0.01)
        assert name in out.columns
    # The default on markers alone is the joint smoother (as `myochain invert`'s), whose
    # element forces are as close (measured 0.03-0.4 % on the means): the same 1 %.
    out, values = invert_forces(rec)
    assert out.metadata["forces_model"] == "joint"
    for name in ("P11", "P12", "P31", "P32"):
        assert values[f"mean_{name}"] == pytest.approx(np.mean(res[name]), rel=0.01)
    assert values["mean_P2"] == pytest.approx(np.mean(res["P21"]), rel=0.01)


def test_identify_recovers_k_and_l():
    from myochain.identification import simulate_protocol, stepwise_protocol

    truth = MuscleParameters.paper()
    rec = simulate_protocol(
        Muscle(truth), stepwise_protocol((10.0, 20.0), step_duration=0.5), noise_sd=2e-5, rng=3
    )
    values = identify(rec, truth.m)
    for k in range(5):
        assert values[f"K{k}"] == pytest.approx(truth.K[k], rel=0.01)
        assert values[f"L{k}"] == pytest.approx(truth.L[k], rel=0.02)
        assert values[f"K{k}_se"] > 0


def test_named_steps_chain_in_process_many(figure_c_rec):
    rec, _ = figure_c_rec
    result = process_many(
        [rec], ["smooth", "invert", functools.partial(identify, masses=None), "summary"]
    )
    # identify without masses fails with the identification module's own message ...
    assert result.failed == ["figure_c"]
    assert (
        "identify: IdentificationError: masses m0..m4 (kg) are required" in result.trials[0].error
    )
    # ... after smooth and invert ran and filed their results.
    values = result.trials[0].values
    assert values["smooth.model"] == "white-jerk"
    assert values["invert.mean_P2"] == pytest.approx(7.96, rel=0.02)

"""The identification experiment: stepwise protocol and its simulated recording."""

from __future__ import annotations

import numpy as np
import pytest

from myochain import Muscle, MuscleParameters, ParameterError, read_recording
from myochain.identification import simulate_protocol, stepwise_protocol

PAPER = MuscleParameters.paper()


def static_displacements(load: float, K: np.ndarray) -> np.ndarray:
    """Closed form: every spring carries the load, x_k = -P sum_{j >= k} 1/K_j (m)."""
    return -load * np.cumsum((1.0 / K)[::-1])[::-1]


def test_protocol_levels_and_timing():
    pr = stepwise_protocol(step_duration=1.0, rate=1000.0)
    # Reference: the protocol's definition, 0 -> 5..30 -> 25..5 -> 0 N, 1 s each.
    expected = [0, 5, 10, 15, 20, 25, 30, 25, 20, 15, 10, 5, 0]
    assert pr.loads.tolist() == expected
    assert pr.n_steps == 12
    assert pr.t.size == 13 * 1000 + 1
    assert pr.t[1] - pr.t[0] == pytest.approx(1e-3, rel=1e-12)
    np.testing.assert_allclose(pr.step_times, np.arange(1, 13) * 1.0, rtol=1e-12)
    for i, load in enumerate(expected):
        seg = pr.P_ext[i * 1000 : (i + 1) * 1000]
        assert np.all(seg == load)
    df = pr.to_pandas()
    assert list(df.columns) == ["t", "P_ext"]


@pytest.mark.parametrize(
    ("levels", "match"),
    [
        ((5.0, 15.0, 10.0), r"non-monotonic.*levels\[2\] = 10 N"),
        ((5.0, 5.0), r"levels\[1\]"),
        ((), "at least one"),
        ((0.0, 5.0), r"rest_load"),
    ],
)
def test_protocol_rejects_bad_levels(levels, match):
    with pytest.raises(ParameterError, match=match):
        stepwise_protocol(levels)


def test_protocol_rejects_steps_off_grid():
    with pytest.raises(ParameterError, match="step_duration"):
        stepwise_protocol(step_duration=0.0015, rate=1000.0)
    with pytest.raises(ParameterError, match="rate"):
        stepwise_protocol(rate=-1.0)


def test_simulated_recording_steady_states_match_closed_form():
    pr = stepwise_protocol((5.0, 10.0), step_duration=2.0, rate=500.0)
    rec = simulate_protocol(Muscle(PAPER), pr, noise_sd=0.0)
    assert rec.keys() == ["t", "x0", "x1", "x2", "x3", "x4", "P_ext"]
    # End of the 10 N step (4 s after the start of the 10 N hold: 20 time constants)
    i = int(round(3 * 2.0 * 500)) - 1
    assert rec["P_ext"][i] == 10.0
    x = rec.markers[:, i]
    # Reference: closed-form static displacements; transient e^-20 of the step remains.
    np.testing.assert_allclose(x, static_displacements(10.0, PAPER.K), rtol=1e-7)
    # starts at rest, unloaded
    np.testing.assert_array_equal(rec.markers[:, 0], np.zeros(5))


def test_noise_is_seeded_with_the_requested_level():
    pr = stepwise_protocol((5.0,), step_duration=1.0, rate=1000.0)
    mu = Muscle(PAPER)
    a = simulate_protocol(mu, pr, noise_sd=2e-5, rng=7)
    b = simulate_protocol(mu, pr, noise_sd=2e-5, rng=7)
    clean = simulate_protocol(mu, pr, noise_sd=0.0)
    np.testing.assert_array_equal(a.markers, b.markers)
    noise = a.markers - clean.markers
    # Reference: the requested sd; 15005 samples give a relative sd of the sd of ~0.6 %.
    assert noise.std() == pytest.approx(2e-5, rel=0.03)
    assert abs(noise.mean()) < 5 * 2e-5 / np.sqrt(noise.size)


def test_derivative_columns_and_csv_round_trip(tmp_path):
    pr = stepwise_protocol((5.0,), step_duration=0.5, rate=200.0)
    rec = simulate_protocol(Muscle(PAPER), pr, noise_sd=1e-5, rng=1, derivatives=True)
    assert {"v0", "v4", "a0", "a4"} <= set(rec.keys())
    path = tmp_path / "rec.csv"
    rec.write_csv(path)
    back = read_recording(path, require=("x0", "P_ext"))
    np.testing.assert_array_equal(back.markers, rec.markers)
    np.testing.assert_array_equal(back["a3"], rec["a3"])
    assert back.metadata["noise_sd_m"] == repr(1e-5)


def test_simulate_protocol_checks_its_arguments():
    pr = stepwise_protocol((5.0,))
    with pytest.raises(TypeError, match="muscle must be a Muscle, MuscleParameters"):
        simulate_protocol(PAPER.K, pr)
    with pytest.raises(TypeError, match="protocol"):
        simulate_protocol(Muscle(PAPER), pr.P_ext)
    with pytest.raises(ParameterError, match="noise_sd"):
        simulate_protocol(Muscle(PAPER), pr, noise_sd=-1.0)

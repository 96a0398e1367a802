"""estimate_kinematics: uncertainty calibration, gaps, noise estimation, errors, result."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
import scipy.linalg
from filterpy.common import Q_continuous_white_noise

from myochain.errors import ParameterError, SignalNameError, TimeGridError
from myochain.io import Recording
from myochain.kinematics import (
    KinematicsResult,
    estimate_kinematics,
    log_likelihood,
    model_weights,
    process_model,
)

matplotlib.use("Agg")

DT = 1e-3
Q_TRUE = 50.0  # jerk intensity, m^2/s^5
SD_TRUE = 2e-5  # marker noise, m


def _white_jerk_paths(n: int, N: int, seed: int) -> np.ndarray:
    """Exact samples (n, 3, N) of white-jerk processes: position, velocity, acceleration.

    Built from filterpy's Q_continuous_white_noise and scipy's expm (not from the code
    under test), so the derivatives are known exactly.
    """
    rng = np.random.default_rng(seed)
    F = scipy.linalg.expm(np.diag([1.0, 1.0], 1) * DT)
    L = np.linalg.cholesky(Q_continuous_white_noise(3, DT, Q_TRUE))
    X = np.zeros((n, 3, N))
    X[:, :, 0] = rng.normal(size=(n, 3)) * [1e-3, 1e-2, 1e-1]
    w = rng.normal(size=(N, n, 3)) @ L.T
    for k in range(N - 1):
        X[:, :, k + 1] = X[:, :, k] @ F.T + w[k]
    return X


@pytest.fixture(scope="module")
def simulated() -> tuple[np.ndarray, np.ndarray, np.ndarray, KinematicsResult]:
    N = 6000
    X = _white_jerk_paths(5, N, seed=11)
    rng = np.random.default_rng(12)
    Z = X[:, 0] + rng.normal(scale=SD_TRUE, size=(5, N))
    t = np.arange(N) * DT
    return t, X, Z, estimate_kinematics(t, Z, model="white-jerk")


def test_two_sigma_coverage(simulated) -> None:  # noqa: ANN001
    t, X, Z, res = simulated
    # Reference: the exact simulated derivatives. A calibrated smoother covers the truth
    # with its +/- 2 sd band 95.4 % of the time; acceptance 90..99 % per quantity (the
    # errors are correlated over tens of samples, so the fraction scatters by ~1 %).
    for est, sd, truth in (
        (res.position, res.sd_position, X[:, 0]),
        (res.velocity, res.sd_velocity, X[:, 1]),
        (res.acceleration, res.sd_acceleration, X[:, 2]),
    ):
        cover = np.mean(np.abs(est - truth) <= 2 * sd)
        assert 0.90 <= cover <= 0.99, cover


def test_ml_recovers_intensity_and_noise(simulated) -> None:  # noqa: ANN001
    """Reference: the intensity and noise the data were simulated with. Tolerances from
    the estimates' own sampling spread: for the intensity, 3 sd of log q from the
    likelihood's curvature at the estimate (r held at its estimate: a lower bound of the
    sd; about 0.073 here, measured |z| <= 1.5); for the noise sd, 3.5 / sqrt(2 N) (the
    relative sd of a variance estimated from N residuals; measured <= 2 %)."""
    t, _, Z, res = simulated
    pm = process_model("white-jerk", DT)
    h = 0.05
    for i in range(Z.shape[0]):
        q, r = res.intensity[i], res.noise_sd[i] ** 2
        ll = [log_likelihood(Z[i], pm, r, q * np.exp(d)) for d in (-h, 0.0, h)]
        sd_log_q = 1.0 / np.sqrt(-(ll[0] - 2 * ll[1] + ll[2]) / h**2)
        assert abs(np.log(q / Q_TRUE)) <= 3.0 * sd_log_q, (i, q, sd_log_q)
    np.testing.assert_allclose(res.noise_sd, SD_TRUE, rtol=3.5 / np.sqrt(2 * t.size))
    assert res.model == "white-jerk" and res.estimated == {"noise_sd": True, "intensity": True}


def test_gap_is_bridged_with_growing_uncertainty() -> None:
    N = 3000
    X = _white_jerk_paths(1, N, seed=21)[0]
    z = X[0] + np.random.default_rng(22).normal(scale=SD_TRUE, size=N)
    z[1500:1550] = np.nan  # 50 missing samples
    res = estimate_kinematics(
        np.arange(N) * DT, z, noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk"
    )
    sd = res.sd_position[0]
    assert np.all(np.isfinite(res.position)) and np.all(np.isfinite(res.acceleration))
    # The sd grows into the gap and shrinks out of it, peaking mid-gap well above its
    # value away from the gap (a white-jerk bridge: roughly gap^2.5 growth).
    inside = sd[1500:1550]
    assert np.all(np.diff(inside[:24]) > 0) and np.all(np.diff(inside[26:]) < 0)
    assert inside.max() > 10 * sd[1000]
    assert 1520 <= 1500 + int(np.argmax(inside)) <= 1530
    # The bridged estimate stays within 4 of its own sd of the truth across the gap.
    assert np.all(np.abs(res.position[0, 1500:1550] - X[0, 1500:1550]) <= 4 * inside)


def test_given_noise_levels_are_used_as_given() -> None:
    N = 500
    X = _white_jerk_paths(2, N, seed=31)
    Z = X[:, 0] + np.random.default_rng(32).normal(scale=SD_TRUE, size=(2, N))
    res = estimate_kinematics(
        np.arange(N) * DT, Z, noise_sd=[1e-5, 3e-5], intensity=7.0, model="white-jerk"
    )
    np.testing.assert_array_equal(res.noise_sd, [1e-5, 3e-5])
    np.testing.assert_array_equal(res.intensity, [7.0, 7.0])
    assert res.estimated == {"noise_sd": False, "intensity": False}
    half = estimate_kinematics(np.arange(N) * DT, Z, noise_sd=SD_TRUE, model="white-jerk")
    np.testing.assert_array_equal(half.noise_sd, [SD_TRUE, SD_TRUE])
    assert half.estimated["intensity"] and np.all(half.intensity > 0)


def test_fast_and_filterpy_methods_agree() -> None:
    N = 1500
    X = _white_jerk_paths(1, N, seed=41)
    z = X[0, 0] + np.random.default_rng(42).normal(scale=SD_TRUE, size=N)
    z[700:720] = np.nan
    t = np.arange(N) * DT
    fast = estimate_kinematics(t, z, model="white-jerk")
    ref = estimate_kinematics(t, z, method="filterpy", model="white-jerk")
    # Reference: filterpy's time-varying KalmanFilter + rts_smoother at the same noise
    # levels and prior; bound 1e-9 relative to each quantity's range.
    for key in ("position", "velocity", "acceleration"):
        a, b = getattr(fast, key), getattr(ref, key)
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))
    np.testing.assert_allclose(fast.sd_acceleration, ref.sd_acceleration, rtol=1e-6)


def test_inputs_mapping_recording_and_names() -> None:
    N = 400
    X = _white_jerk_paths(5, N, seed=51)
    Z = X[:, 0] + np.random.default_rng(52).normal(scale=SD_TRUE, size=(5, N))
    t = np.arange(N) * DT
    cols = {f"x{k}": Z[k] for k in range(5)}
    rec = Recording(t, {**cols, "P_ext": np.zeros(N)})
    a = estimate_kinematics(t, Z, noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk")
    b = estimate_kinematics(t, rec, noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk")
    c = estimate_kinematics(
        t, {"heel": Z[0]}, noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk"
    )
    # a recording alone: its t and markers (Recording, mapping or DataFrame with t)
    d = estimate_kinematics(rec, noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk")
    e = estimate_kinematics(rec.to_pandas(), noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk")
    f = estimate_kinematics(
        {"t": t, "heel": Z[0]}, noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk"
    )
    assert a.names == b.names == d.names == e.names == ("x0", "x1", "x2", "x3", "x4")
    np.testing.assert_array_equal(a.velocity, b.velocity)
    np.testing.assert_array_equal(a.velocity, d.velocity)
    np.testing.assert_array_equal(a.velocity, e.velocity)
    assert f.names == ("heel",)
    np.testing.assert_array_equal(f.velocity[0], a.velocity[0])
    with pytest.raises(TypeError, match="markers is missing"):
        estimate_kinematics(t)
    # named access against separate estimates of single markers (markers are smoothed
    # independently, so the values must be identical)
    g = estimate_kinematics(t, {"m3": Z[3]}, noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk")
    np.testing.assert_array_equal(a["v3"], g["v_m3"])
    np.testing.assert_array_equal(a["a0"], c["a_heel"])
    np.testing.assert_array_equal(a["sd_v0"], c["sd_v_heel"])
    df = a.to_pandas()
    expected = ["t", *cols, *(f"v{k}" for k in range(5)), *(f"a{k}" for k in range(5))]
    expected += [f"sd_{c}" for c in expected[1:]]
    assert list(df.columns) == expected
    np.testing.assert_array_equal(df["sd_a2"], a.sd_acceleration[2])
    with pytest.raises(SignalNameError, match="unknown signal 'v9'"):
        a["v9"]


def test_plot_has_units() -> None:
    import matplotlib.pyplot as plt

    N = 300
    z = _white_jerk_paths(1, N, seed=61)[0, 0]
    res = estimate_kinematics(
        np.arange(N) * DT, z, noise_sd=SD_TRUE, intensity=Q_TRUE, model="white-jerk"
    )
    fig = res.plot().figure
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["Position [m]", "Velocity [m/s]", "Acceleration [m/s^2]"]
    assert fig.axes[-1].get_xlabel() == "Time [s]"
    plt.close(fig)


def test_bad_input_gives_clear_errors() -> None:
    t = np.arange(100) * DT
    z = np.random.default_rng(71).normal(size=100)
    with pytest.raises(ParameterError, match="marker 'x0' has 0 observed"):
        estimate_kinematics(t, np.full(100, np.nan))
    short = np.full(100, np.nan)
    short[:5] = 1.0
    with pytest.raises(ParameterError, match="at least 10 are needed"):
        estimate_kinematics(t, short)
    with pytest.raises(TimeGridError, match="at least 10 samples"):
        estimate_kinematics(t[:5], z[:5])
    uneven = t.copy()
    uneven[50] += 0.3 * DT
    with pytest.raises(TimeGridError, match="uniformly sampled"):
        estimate_kinematics(uneven, z, model="white-jerk")
    with pytest.raises(ParameterError, match=r"shape \(n_markers, 100\)"):
        estimate_kinematics(t, z[:90])
    with pytest.raises(ParameterError, match="noise_sd must be positive"):
        estimate_kinematics(t, z, noise_sd=-1.0)
    with pytest.raises(ParameterError, match="model must be one of"):
        estimate_kinematics(t, z, model="kalman")
    with pytest.raises(ParameterError, match="infinite"):
        estimate_kinematics(t, np.where(t > 0.05, np.inf, 0.0))
    with pytest.raises(ParameterError, match="model='auto' needs intensity=None"):
        estimate_kinematics(t, z, model="auto", intensity=1.0)


def test_model_weights_closed_form() -> None:
    # Reference: exp(l) normalised by hand: e^0 : e^log 3 = 1 : 3.
    w = model_weights({"a": -10.0, "b": -10.0 + np.log(3.0)})
    assert w == pytest.approx({"a": 0.25, "b": 0.75}, rel=1e-14)


def test_auto_averages_models_with_the_spread_in_the_sd() -> None:
    N = 800
    X = _white_jerk_paths(1, N, seed=81)
    z = X[0, 0] + np.random.default_rng(82).normal(scale=SD_TRUE, size=N)
    t = np.arange(N) * DT
    auto = estimate_kinematics(t, z, model="auto", noise_sd=SD_TRUE)
    single = {m: estimate_kinematics(t, z, model=m, noise_sd=SD_TRUE) for m in auto.model_weights}
    # Reference: the weighted average of the single-model estimates and the law of total
    # variance, computed here from the single-model results; rounding tolerance.
    w = auto.model_weights
    mean = sum(w[m] * single[m].velocity for m in w)
    var = sum(w[m] * (single[m].sd_velocity ** 2 + (single[m].velocity - mean) ** 2) for m in w)
    np.testing.assert_allclose(auto.velocity, mean, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(auto.sd_velocity, np.sqrt(var), rtol=1e-9)
    assert auto.best_model == max(w, key=w.__getitem__)


@pytest.mark.parametrize("model", ["white-jerk", "white-snap"])
def test_leading_and_trailing_gaps_mirror_under_time_reversal(model: str) -> None:
    N = 1200
    rng = np.random.default_rng(91)
    t = np.arange(N) * DT
    z = 1e-3 * np.sin(2 * np.pi * 2 * t) + rng.normal(scale=SD_TRUE, size=N)
    z[:30] = np.nan  # leading gap: extrapolated backwards
    z[-45:] = np.nan  # trailing gap: predicted forwards by the filter
    kw = {
        "model": model,
        "noise_sd": SD_TRUE,
        "intensity": 1e2 if model == "white-jerk" else 1e6,
    }
    fwd = estimate_kinematics(t, z, **kw)
    rev = estimate_kinematics(t, z[::-1].copy(), **kw)
    # Reference: time reversal. With a flat prior the integrator-chain models driven by
    # continuous white noise are reversible (velocity changes sign), so every estimate
    # must mirror that of the reversed data, gaps included. Tolerance: rounding, 1e-12.
    np.testing.assert_allclose(fwd.sd_position, rev.sd_position[:, ::-1], rtol=1e-12)
    np.testing.assert_allclose(fwd.sd_acceleration, rev.sd_acceleration[:, ::-1], rtol=1e-12)
    scale = np.max(np.abs(fwd.velocity))
    assert np.max(np.abs(fwd.velocity + rev.velocity[:, ::-1])) < 1e-12 * scale
    # The uncertainty grows monotonically away from the data into both gaps.
    sd = fwd.sd_position[0]
    assert np.all(np.diff(sd[:31]) < 0) and np.all(np.diff(sd[-46:]) > 0)


def test_samples_missing_at_an_end_are_said_to_be_extrapolated() -> None:
    # 50 ms missing at the start of one marker (a user's trial: there the acceleration
    # band covered 0-24 % of the truth): the summary names the marker and the span; a
    # record without such gaps gets no line.
    rng = np.random.default_rng(9)
    t = np.arange(500) * 2e-3
    z = 0.005 * np.sin(2 * np.pi * 3 * t) + 5e-5 * rng.standard_normal((2, t.size))
    clean = estimate_kinematics(t, z, model="white-jerk")
    assert clean.notes == ()
    z[1, :25] = np.nan
    res = estimate_kinematics(t, z, model="white-jerk")
    assert len(res.notes) == 1 and res.notes[0].startswith("x1: no samples in the first 0.05 s")
    assert res.notes[0] in res.summary()


def test_the_slower_route_is_refused_on_long_records() -> None:
    # Smooth motion at 1 kHz with 0.02 mm noise: the banded posterior is inaccurate, and
    # 2e4 samples and more would keep the Kalman filter's route busy for minutes.
    from myochain.errors import PrecisionError
    from myochain.kinematics.estimate import KALMAN_MAX_SAMPLES

    rng = np.random.default_rng(2)
    t = np.arange(KALMAN_MAX_SAMPLES + 1) * 1e-3
    z = 0.01 * np.sin(2 * np.pi * 0.5 * t) + 2e-5 * rng.standard_normal(t.size)
    with pytest.raises(PrecisionError, match=r"too long for its slower route.*model='select'"):
        estimate_kinematics(t, z, model="adaptive")

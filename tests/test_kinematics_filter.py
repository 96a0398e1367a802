"""The estimation core's fast path on the marker models against filterpy's time-varying
filter and smoother."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from filterpy.common import Q_continuous_white_noise, Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from myochain.estimation import exact_smoother, smooth, steady_state
from myochain.kinematics import filterpy_smoother, process_model

DT = 1e-3
R = (2e-5) ** 2


def _reference(z, F, Q, r, x0, P0):  # noqa: ANN001, ANN202
    """filterpy KalmanFilter.batch_filter + rts_smoother, built here from filterpy alone."""
    n = F.shape[0]
    kf = KalmanFilter(dim_x=n, dim_z=1)
    kf.x = x0.reshape(n, 1).copy()
    kf.P = P0.copy()
    kf.F = F
    kf.Q = Q
    kf.H = np.eye(1, n)
    kf.R = np.array([[r]])
    zs = [None if np.isnan(v) else np.array([[v]]) for v in z]
    xf, Pf, _, _ = kf.batch_filter(zs, update_first=True)
    xs, Ps, _, _ = kf.rts_smoother(xf, Pf)
    return xs[:, :, 0], Ps, xf[:, :, 0]


def _chain(n: int, dt: float) -> np.ndarray:
    return scipy.linalg.expm(np.diag(np.ones(n - 1), 1) * dt)


def _signal(N: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(N) * DT
    return 1e-3 * np.sin(2 * np.pi * 1.5 * t) + rng.normal(scale=2e-5, size=N)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference per state (rows of (n, N) arrays) relative to its largest value."""
    return float(np.max(np.abs(a - b) / np.max(np.abs(b), axis=1, keepdims=True)))


CASES = [
    ("white-jerk", 1e2, lambda: Q_continuous_white_noise(3, DT, 1e2)),
    ("constant-acceleration", 1e2, lambda: Q_discrete_white_noise(3, DT, 1e2 * DT)),
    ("white-snap", 1e6, lambda: Q_continuous_white_noise(4, DT, 1e6)),
]


@pytest.mark.parametrize(("name", "q", "Qref"), CASES)
def test_fast_path_matches_filterpy_with_gap(name, q, Qref) -> None:  # noqa: ANN001
    z = _signal(3000, seed=1)
    z[1500:1550] = np.nan
    z[2990] = np.nan
    m = process_model(name, DT)
    x0 = np.zeros(m.n_states)
    x0[0] = z[0]
    P0 = np.diag([1e4 * R * DT ** (-2 * i) for i in range(m.n_states)])
    ours = smooth(m.state_space(R, q), z[None], x0=x0, P0=P0, covariances=True)
    xs, Ps, xf = _reference(z, _chain(m.n_states, DT), Qref(), R, x0, P0)
    # Reference: filterpy's time-varying filter from the same prior. After the start-up
    # transient the two agree to the steady-state switch tolerance (1e-12, relative per
    # state; 1e-13 in the whitened innovation variance after the gap) times the growth
    # of such an error through the filter (measured 1e-12 to 2e-11, the largest for the
    # 4-state white-snap model): bound 1e-10 after 1000 samples.
    assert _rel(ours.smoothed[:, 1000:], xs[1000:].T) < 1e-10
    assert _rel(ours.filtered[:, 1000:], xf[1000:].T) < 1e-10
    sd = np.sqrt(ours.variances("smoothed"))
    sd_ref = np.sqrt(np.diagonal(Ps, 0, 1, 2)).T
    # The RTS covariance recursion loses digits after a gap in both implementations
    # (measured 2e-10, and 3e-8 relative for the 4-state white-snap model): bound 1e-7.
    np.testing.assert_allclose(sd[:, 1000:], sd_ref[:, 1000:], rtol=1e-7)
    # Most samples go through the constant-gain path.
    assert sum(b - a for a, b in ours.windows) < 0.2 * z.size


def test_steady_state_start_is_the_constant_gain_filter() -> None:
    z = _signal(4000, seed=2)
    m = process_model("white-jerk", DT)
    model = m.state_space(R, 1e2)
    P_ss = steady_state(model).P
    # Reference: scipy's DARE solver for the predicted covariance (independent route;
    # it leaves a residual of about 1e-12 of the solution on this model, hence 1e-7).
    F, Q = _chain(3, DT), Q_continuous_white_noise(3, DT, 1e2)
    P_ref = scipy.linalg.solve_discrete_are(F.T, np.eye(3, 1), Q, np.array([[R]]))
    np.testing.assert_allclose(P_ss, P_ref, rtol=1e-7)
    x0 = np.zeros(3)
    ours = smooth(model, z[None], x0=x0, P0=P_ss)
    xs, _, xf = _reference(z, F, Q, R, x0, P_ss)
    # From the steady-state covariance filterpy's gains are ours to rounding: the
    # estimates agree to rounding everywhere (bound 1e-11 relative per state).
    assert _rel(ours.filtered, xf.T) < 1e-11
    assert _rel(ours.smoothed, xs.T) < 1e-11
    assert ours.windows == []


def test_filterpy_wrapper_matches_the_exact_loop() -> None:
    z = _signal(300, seed=3)
    z[100:110] = np.nan
    m = process_model("white-jerk", DT)
    out = filterpy_smoother(z, m, R, 50.0)
    x0 = np.array([z[0], 0.0, 0.0])
    P0 = np.diag([1e4 * R * DT ** (-2 * i) for i in range(3)])
    ref = exact_smoother(m.state_space(R, 50.0), z[None], x0=x0, P0=P0)
    # Two implementations of the same time-varying recursion (filterpy in the marker's
    # units, ours in balanced units, Joseph form both) agree to rounding amplified by
    # the diffuse prior (measured 3e-13 filtered; 4e-14 smoothed and 1e-12 in the
    # variances after the first 50 samples, whose smoothed values cancel the prior):
    # bounds 3e-12, 5e-13, 1e-11.
    assert _rel(out.filtered, ref.filtered) < 3e-12
    assert _rel(out.smoothed[:, 50:], ref.smoothed[:, 50:]) < 5e-13
    np.testing.assert_allclose(
        out.variances("smoothed")[:, 50:], ref.variances("smoothed")[:, 50:], rtol=1e-11
    )


def test_smoother_refuses_non_positive_noise() -> None:
    m = process_model("white-jerk", DT)
    with pytest.raises(ValueError, match="r must be finite and positive"):
        m.state_space(0.0, 1.0)
    with pytest.raises(ValueError, match="q must be finite and positive"):
        m.state_space(R, float("nan"))


def test_log_likelihood_matches_filterpys_per_step_likelihood() -> None:
    from myochain.kinematics import diffuse_prior, fit_noise, log_likelihood
    from myochain.kinematics.likelihood import DIFFUSE_SAMPLES

    z = _signal(600, seed=4)
    z[300:320] = np.nan
    m = process_model("white-jerk", DT)
    r, q = 1.3 * R, 80.0
    x0, P0 = diffuse_prior(m, z, r)
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.x, kf.P = x0.reshape(3, 1), P0
    kf.F, kf.Q = _chain(3, DT), Q_continuous_white_noise(3, DT, q)
    kf.H, kf.R = np.eye(1, 3), np.array([[r]])
    total, seen = 0.0, 0
    for v in z:
        if np.isnan(v):
            kf.update(None)
        else:
            kf.update(np.array([[v]]))
            if seen >= DIFFUSE_SAMPLES:
                total += kf.log_likelihood
            seen += 1
        kf.predict()
    # Reference: filterpy's Gaussian log-density of each innovation, summed over the
    # observed samples after the first DIFFUSE_SAMPLES; rounding tolerance.
    assert log_likelihood(z, m, r, q) == pytest.approx(total, rel=1e-10)
    # The maximum found is a maximum: nudging q or r either way lowers the likelihood.
    fit = fit_noise(z, m)
    best = log_likelihood(z, m, fit.r, fit.q)
    assert best == pytest.approx(fit.log_likelihood, rel=1e-12)
    for fr, fq in ((1, 1.05), (1, 0.95), (1.05, 1), (0.95, 1)):
        assert log_likelihood(z, m, fit.r * fr, fit.q * fq) < best

"""The estimation core: discretisation, steady state, and the fast path against the
exact time-varying loop and filterpy, with gaps in some or all measurement rows."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from myochain.errors import ParameterError
from myochain.estimation import (
    DecayWindow,
    LinearGaussianModel,
    exact_smoother,
    kalman_filter,
    perturbation_response,
    rts_smoother,
    smooth,
    solve_stein,
    steady_state,
    van_loan,
)
from myochain.estimation.kalman import Measurements
from myochain.kinematics.models import process_model


def _model(seed: int = 0) -> LinearGaussianModel:
    """A damped oscillator and a random walk, two position-like outputs, one input."""
    dt = 1e-2
    A = np.array([[0, 1, 0, 0], [-40.0, -2.0, 1.0, 0], [0, 0, 0, 1], [0, 0, -9.0, -0.5]])
    B = np.array([[0.0], [1.0], [0.0], [0.3]])
    F = scipy.linalg.expm(A * dt)
    G = np.linalg.solve(A, (F - np.eye(4))) @ B
    L = np.eye(4)[:, [1, 3]]
    F2, Q = van_loan(A, L, np.diag([0.5, 2.0]), dt)
    H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    R = np.diag([1e-4, 4e-4])
    assert np.allclose(F2, F, rtol=1e-13, atol=1e-15)
    return LinearGaussianModel(F, H, Q, R, G)


def _data(model: LinearGaussianModel, N: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    U = np.sin(np.arange(N) * 0.05)[None, :]
    x = np.zeros(model.n_states)
    Lq = np.linalg.cholesky(model.Q)
    Lr = np.linalg.cholesky(model.R)
    Y = np.empty((model.n_outputs, N))
    for k in range(N):
        Y[:, k] = model.H @ x + Lr @ rng.standard_normal(model.n_outputs)
        x = model.F @ x + model.G @ U[:, k] + Lq @ rng.standard_normal(model.n_states)
    return Y, U


def test_van_loan_equals_the_closed_form_of_the_integrator_chain() -> None:
    # Reference: the closed-form entries dt^p / ((n-1-i)! (n-1-j)! p) of the white-jerk
    # and white-snap models (an independent formula); rounding of one expm in balanced
    # coordinates (measured 1e-15 relative per entry): bound 1e-13.
    for name, n in (("white-jerk", 3), ("white-snap", 4)):
        for dt in (1e-3, 2e-2):
            m = process_model(name, dt)
            A = np.diag(np.ones(n - 1), 1)
            scale = dt ** -np.arange(n, dtype=float)
            F, Q = van_loan(A, np.eye(n)[:, [-1]], np.array([[1.0]]), dt, scale)
            np.testing.assert_allclose(F, m.F, rtol=1e-13, atol=0)
            np.testing.assert_allclose(Q, m.Q1, rtol=1e-13, atol=0)


def test_steady_state_against_scipy() -> None:
    m = _model()
    ss = steady_state(m)
    # Reference: scipy's Riccati and Lyapunov solvers on this small, well-scaled model
    # (where they are accurate): the solutions agree to 1e-15 of their largest entry and
    # the gain J (a pseudo-inverse against an inverse) to 2e-13 to 6e-13 (measured with
    # two numpy/scipy releases): bounds 1e-13 and 1e-12 of the largest entry. Ps is
    # compared with scipy's Lyapunov solution for the same J (measured 1.3e-16, bound
    # 1e-15): through the other J it differs by up to 1.9e-12, the J difference
    # amplified by the Lyapunov equation, which says nothing about either solver.
    P = scipy.linalg.solve_discrete_are(m.F.T, m.H.T, m.Q, m.R)
    np.testing.assert_allclose(ss.P, P, rtol=0, atol=1e-13 * np.abs(P).max())
    J = ss.Pf @ m.F.T @ np.linalg.inv(ss.P)
    np.testing.assert_allclose(ss.J, J, rtol=0, atol=1e-12 * np.abs(J).max())
    Ps = scipy.linalg.solve_discrete_lyapunov(ss.J, ss.Pf - ss.J @ ss.P @ ss.J.T)
    np.testing.assert_allclose(ss.Ps, Ps, rtol=0, atol=1e-15 * np.abs(Ps).max())
    X = solve_stein(J, np.eye(4))
    np.testing.assert_allclose(X, scipy.linalg.solve_discrete_lyapunov(J, np.eye(4)), rtol=1e-12)


GAPS = {
    "none": [],
    "one row, middle": [(0, 300, 330)],
    "one row, start and end": [(1, 0, 25), (0, 575, 600)],
    "several rows": [(0, 150, 200), (1, 180, 190), (1, 350, 351), (0, 450, 470)],
    "all rows": [(0, 300, 320), (1, 300, 320)],
    # farther apart than the signatures' horizon (256 samples here): two clusters, the
    # first one's tail cut at the horizon
    "far apart": [(0, 100, 110), (1, 420, 424)],
    # too costly a regression (400 missing values): the loop through the gap instead
    "long, all rows": [(0, 100, 300), (1, 100, 300)],
}


@pytest.mark.parametrize("prior", ["steady", "diffuse"])
@pytest.mark.parametrize("case", list(GAPS))
def test_fast_path_equals_exact_loop(case: str, prior: str) -> None:
    m = _model()
    Y, U = _data(m, 600, seed=7)
    for row, a, b in GAPS[case]:
        Y[row, a:b] = np.nan
    x0 = np.zeros(4)
    P0 = None if prior == "steady" else 100.0 * np.eye(4)
    fast = smooth(m, Y, U, x0=x0, P0=P0, covariances=True, keep=("predicted", "filtered"))
    loop = exact_smoother(m, Y, U, x0=x0, P0=P0)
    # Reference: the time-varying recursion on every sample. The fast path leaves it
    # where the whitened innovation covariance (or, from a non-steady start, each
    # covariance entry) equals the steady one to 1e-13 (1e-12), and carries a deviation
    # across gaps closer than its window. Measured over these cases: means 1e-15 to
    # 6e-12 of their largest value, variances 1e-16 to 1e-10 relative (the smoothed ones
    # at the first samples after a diffuse prior lose digits in both): bounds 3e-11, 1e-9.
    for kind in ("predicted", "filtered", "smoothed"):
        a, b = getattr(fast, kind), getattr(loop, kind)
        assert np.abs(a - b).max() <= 3e-11 * np.abs(b).max(), kind
        np.testing.assert_allclose(fast.variances(kind), loop.variances(kind), rtol=1e-9)
    Ca, Cb = fast.covariances("smoothed"), loop.covariances("smoothed")
    d = np.sqrt(np.einsum("iik->ik", Cb))
    assert np.all(np.abs(Ca - Cb) <= 1e-9 * d[:, None, :] * d[None, :, :])
    assert np.array_equal(np.isnan(fast.innovations), np.isnan(Y))
    assert fast.n_obs == loop.n_obs == int(np.isfinite(Y).sum())
    # log-likelihood to rounding (measured 1e-14 to 3e-14 relative): bound 3e-13
    assert fast.loglik == pytest.approx(loop.loglik, rel=3e-13)
    lik = kalman_filter(m, Y, U, x0=x0, P0=P0, keep=(), likelihood_only=True)
    assert lik.loglik == pytest.approx(loop.loglik, rel=3e-13)
    if case == "none" and prior == "steady":
        assert fast.windows == []  # no per-sample covariance stored on the fast path


@pytest.mark.parametrize("prior", ["steady", "diffuse"])
@pytest.mark.parametrize("rate", [0.05, 0.3])
def test_dropouts_everywhere_equal_the_exact_loop(rate: float, prior: str) -> None:
    # Missing values at random in every row (a share ``rate`` of each): the runs that keep
    # only the innovations and the likelihood go through the gaps in their tight loop.
    # Reference: the time-varying recursion on every sample. Measured: log-likelihood
    # 3e-16 to 2.6e-15 relative, innovations and whitened innovations 2e-15 to 5.3e-15
    # of their largest value; bounds 3e-14 and 5e-14.
    m = _model()
    Y, U = _data(m, 2000, seed=11)
    Y[np.random.default_rng(12).uniform(size=Y.shape) < rate] = np.nan
    x0 = np.zeros(4)
    P0 = None if prior == "steady" else 100.0 * np.eye(4)
    loop = exact_smoother(m, Y, U, x0=x0, P0=P0)
    lik = kalman_filter(m, Y, U, x0=x0, P0=P0, keep=(), likelihood_only=True)
    assert lik.loglik == pytest.approx(loop.loglik, rel=3e-14)
    assert lik.n_obs == loop.n_obs == int(np.isfinite(Y).sum())
    white = kalman_filter(m, Y, U, x0=x0, P0=P0, keep=(), whiten=True)
    assert white.loglik == pytest.approx(loop.loglik, rel=3e-14)
    ok = np.isfinite(Y)
    assert np.array_equal(np.isfinite(white.innovations), ok)
    for name in ("innovations", "whitened"):
        a, b = getattr(white, name)[ok], getattr(loop, name)[ok]
        assert np.abs(a - b).max() <= 5e-14 * np.abs(b).max(), name


@pytest.mark.parametrize("prior", ["steady", "diffuse"])
@pytest.mark.parametrize("case", ["none", "one row, middle", "several rows", "all rows"])
def test_perturbation_response_equals_the_difference_of_two_filter_runs(
    case: str, prior: str
) -> None:
    m = _model()
    Y, U = _data(m, 600, seed=11)
    for row, a, b in GAPS[case]:
        Y[row, a:b] = np.nan
    P0 = None if prior == "steady" else 100.0 * np.eye(4)
    dX = np.random.default_rng(3).standard_normal((4, 2))
    # the same model with the perturbation as a second input: an impulse at k0 - 1 moves
    # the predicted state at k0 by a column of dX
    m2 = LinearGaussianModel(m.F, m.H, m.Q, m.R, np.hstack([m.G, np.eye(4)]))
    base = kalman_filter(m, Y, U, x0=np.zeros(4), P0=P0, keep=(), whiten=True)
    for k0 in (1, 140, 295, 305, 318, 520):
        e, w = perturbation_response(base, k0, dX)
        assert e.shape == w.shape and e.shape[:2] == (2, 2)
        for c in range(2):
            U2 = np.vstack([U, np.zeros((4, 600))])
            U2[1:, k0 - 1] = dX[:, c]
            run = kalman_filter(m2, Y, U2, x0=np.zeros(4), P0=P0, keep=(), whiten=True)
            de = np.nan_to_num(run.innovations - base.innovations)
            dw = run.whitened - base.whitened
            L = e.shape[2]
            # Reference: two filter runs, with and without the perturbation (the filter is
            # linear in its inputs). Measured over these cases: at most 2e-15 of the largest
            # change, 3e-17 before k0 and 8e-15 beyond the response's end (where it has
            # decayed to 1e-13 of its peak): bound 5e-14.
            scale = np.abs(de).max()
            assert np.abs(de[:, :k0]).max() <= 5e-14 * scale  # nothing before k0
            assert np.abs(de[:, k0 : k0 + L] - e[c]).max() <= 5e-14 * scale
            assert np.abs(dw[:, k0 : k0 + L] - w[c]).max() <= 5e-14 * np.abs(dw).max()
            if k0 + L < 600:
                assert np.abs(de[:, k0 + L :]).max() <= 5e-14 * scale
    # several starts in one pass: each the single start's response, on one time axis from
    # the first start (zero before each); the same products in another grouping, so to
    # rounding (measured 0 to 4e-17 of the largest): bound 1e-15
    starts = [140, 295, 318]
    e3, w3 = perturbation_response(base, starts, dX)
    assert e3.shape[:3] == (3, 2, 2) and w3.shape == e3.shape
    for i, k0 in enumerate(starts):
        e, w = perturbation_response(base, k0, dX)
        off, L = k0 - starts[0], e.shape[2]
        assert off + L <= e3.shape[3]  # at least as long (each column until it decays)
        assert np.all(e3[i, :, :, :off] == 0.0)
        np.testing.assert_allclose(
            e3[i, :, :, off : off + L], e[:, :, :L], rtol=0, atol=1e-15 * np.abs(e).max()
        )
        np.testing.assert_allclose(
            w3[i, :, :, off : off + L], w[:, :, :L], rtol=0, atol=1e-15 * np.abs(w).max()
        )
    with pytest.raises(ParameterError, match="k0"):
        perturbation_response(base, [], dX)
    with pytest.raises(ParameterError, match="k0"):
        perturbation_response(base, [1.5, 3], dX)
    with pytest.raises(ParameterError, match="dX"):
        perturbation_response(base, 10, np.ones(3))
    with pytest.raises(ParameterError, match="k0"):
        perturbation_response(base, 600, dX)
    lik = kalman_filter(m, Y, U, keep=(), likelihood_only=True)
    with pytest.raises(ParameterError, match="covariances"):
        perturbation_response(lik, 10, dX)
    # a run without its windows' covariances: the same innovations, whitened innovations,
    # likelihood and means (the covariances are never read on the way), bit for bit; the
    # smoother and the response refuse it by name
    light = kalman_filter(
        m, Y, U, x0=np.zeros(4), P0=P0, keep=("filtered",), whiten=True, covariances=False
    )
    full = kalman_filter(m, Y, U, x0=np.zeros(4), P0=P0, keep=("filtered",), whiten=True)
    for name in ("innovations", "whitened", "filtered"):
        np.testing.assert_array_equal(getattr(light, name), getattr(full, name))
    assert light.loglik == full.loglik and light.windows == full.windows
    with pytest.raises(ParameterError, match="covariances"):
        perturbation_response(light, 10, dX)
    with pytest.raises(ParameterError, match="covariances"):
        rts_smoother(light)


def test_perturbation_response_with_values_missing_all_over_the_record() -> None:
    # Values missing at random (5 % per row) over 3000 samples: the gain varies to the
    # end of the record, and the response is formed a chunk of samples at a time until
    # it has decayed (after 1024 samples here). Reference: two filter runs, as above.
    # Measured: at most 4e-16 of the largest change inside the response, 2e-16 beyond
    # its end: bound 4e-15.
    m = _model()
    N = 3000
    Y, U = _data(m, N, seed=12)
    Y[np.random.default_rng(4).random(Y.shape) < 0.05] = np.nan
    dX = np.random.default_rng(5).standard_normal((4, 2))
    m2 = LinearGaussianModel(m.F, m.H, m.Q, m.R, np.hstack([m.G, np.eye(4)]))
    base = kalman_filter(m, Y, U, x0=np.zeros(4), keep=(), whiten=True)
    for k0 in (3, 1500, 2990):
        e, w = perturbation_response(base, k0, dX)
        L = e.shape[2]
        assert k0 + L < N or k0 == 2990  # it stops where it has decayed
        for c in range(2):
            U2 = np.vstack([U, np.zeros((4, N))])
            U2[1:, k0 - 1] = dX[:, c]
            run = kalman_filter(m2, Y, U2, x0=np.zeros(4), keep=(), whiten=True)
            de = np.nan_to_num(run.innovations - base.innovations)
            dw = np.nan_to_num(run.whitened - base.whitened)
            scale = np.abs(de).max()
            assert np.abs(de[:, k0 : k0 + L] - e[c]).max() <= 4e-15 * scale
            assert np.abs(dw[:, k0 : k0 + L] - w[c]).max() <= 4e-15 * np.abs(dw).max()
            assert np.abs(de[:, k0 + L :]).max(initial=0.0) <= 4e-15 * scale


def test_exact_loop_with_a_process_covariance_per_interval_matches_filterpy() -> None:
    from filterpy.kalman import KalmanFilter

    m = _model()
    Y, U = _data(m, 200, seed=3)
    Y[0, 50:60] = np.nan
    scale = 1.0 + 9.0 * (np.arange(199) % 40 == 0)  # bursts of intensity
    Qs = scale[:, None, None] * m.Q
    P0 = np.eye(4)
    out = exact_smoother(m, Y, U, x0=np.zeros(4), P0=P0, Q=Qs)
    kf = KalmanFilter(dim_x=4, dim_z=2, dim_u=1)
    kf.F, kf.B, kf.x, kf.P = m.F, m.G, np.zeros(4), P0.copy()
    ref = np.empty((4, 200))
    for k in range(200):
        ok = ~np.isnan(Y[:, k])
        kf.update(Y[ok, k], R=m.R[np.ix_(ok, ok)], H=m.H[ok])
        ref[:, k] = kf.x
        if k < 199:
            kf.predict(u=U[:, k], Q=Qs[k])
    # independent implementation of the same recursion; rounding (measured 1e-15): 1e-12
    np.testing.assert_allclose(out.filtered, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_bad_shapes_are_named() -> None:
    m = _model()
    Y, U = _data(m, 50, seed=1)
    with pytest.raises(ParameterError, match=r"Y must have shape \(2, N\)"):
        kalman_filter(m, Y[:1], U)
    with pytest.raises(ParameterError, match=r"U must have shape \(1, 50\)"):
        kalman_filter(m, Y, U[:, :-1])
    with pytest.raises(ParameterError, match=r"x0 must be 4 finite values"):
        kalman_filter(m, Y, U, x0=np.zeros(3))
    with pytest.raises(ParameterError, match=r"H must have shape \(p, 4\)"):
        LinearGaussianModel(m.F, np.ones((2, 3)), m.Q, m.R)
    with pytest.raises(ParameterError, match="scale must be positive"):
        LinearGaussianModel(m.F, m.H, m.Q, m.R, scale=[1, 1, 0, 1])
    est = kalman_filter(m, Y, U, likelihood_only=True, keep=())
    with pytest.raises(ParameterError, match="the smoother needs a filter run"):
        from myochain.estimation import rts_smoother

        rts_smoother(est)


def test_smoothed_covariance_transient_is_kept_as_blocks() -> None:
    # A constant-acceleration chain whose jerk intensity is small against a fine marker
    # noise: the smoothed covariance goes back from the end of the record to its steady
    # value over 1360 samples (six blocks). The fast path keeps that stretch as blocks
    # (DecayWindow), never as an (N, n, n) array.
    dt = 1e-3
    A = np.array([[0, 1.0, 0], [0, 0, 1.0], [0, 0, 0]])
    F, Q = van_loan(A, np.eye(3)[:, [2]], np.array([[1e-3]]), dt)
    m = LinearGaussianModel(F, np.array([[1.0, 0, 0]]), Q, np.array([[1e-8]]))
    rng = np.random.default_rng(5)
    N = 3000
    Y = (np.sin(np.arange(N) * 0.003) + 1e-4 * rng.standard_normal(N))[None]
    fast = smooth(m, Y, covariances=True, keep=("predicted", "filtered"))
    loop = exact_smoother(m, Y)
    blocks = [w for w in fast._cov["smoothed"] if isinstance(w, DecayWindow)]
    assert len(blocks) == 1 and len(blocks[0]._parts[3]) > 1
    # Reference: the time-varying recursion on every sample. The fast path returns to the
    # steady covariance where every entry of the deviation is below 1e-12 of the steady
    # scale; measured 4.4e-11 relative in the variances, 2.3e-11 in variances of random
    # combinations, 4.4e-11 of sd_i sd_j in every covariance entry: bound 2e-10.
    np.testing.assert_allclose(fast.variances(), loop.variances(), rtol=2e-10)
    M = rng.standard_normal((2, 3))
    np.testing.assert_allclose(
        fast.variances("smoothed", M), loop.variances("smoothed", M), rtol=2e-10
    )
    Ca, Cb = fast.covariances("smoothed"), loop.covariances("smoothed")
    d = np.sqrt(np.einsum("iik->ik", Cb))
    assert np.all(np.abs(Ca - Cb) <= 2e-10 * d[:, None, :] * d[None, :, :])
    # one sample from the blocks is the same matrix as in the materialised array
    for k in (0, 1641, 2000, 2998):
        np.testing.assert_array_equal(fast.covariances("smoothed", k), Ca[:, :, k])


def test_prepared_measurements_give_the_same_runs() -> None:
    # Measurements only moves the data's preparation out of the run: the same arithmetic,
    # so the same numbers bit for bit, with gaps in one and in several rows and with
    # the likelihood from the shifted pass
    m = _model()
    Y, U = _data(m, 600, seed=5)
    for row, a, b in GAPS["several rows"]:
        Y[row, a:b] = np.nan
    data = Measurements(Y)
    for options in ({"keep": ("filtered",), "whiten": True}, {"keep": (), "likelihood_only": True}):
        a = kalman_filter(m, Y, U, **options)
        for _ in range(2):  # and again: nothing of a run is kept in the prepared data
            b = kalman_filter(m, data, U, **options)
            assert a.loglik == b.loglik
            np.testing.assert_array_equal(a.innovations, b.innovations)
    # a copy, read-only: the caller's array may change afterwards
    Y[0, 0] = 123.0
    assert data.Y[0, 0] != 123.0
    with pytest.raises(ValueError, match="read-only"):
        data.Y[0, 0] = 1.0
    assert data.observed.sum() == np.isfinite(data.Y).sum()


def test_window_plans_are_shared_between_runs() -> None:
    # The matrices of a window after a gap depend on the model and the gap, not on the
    # data: a second run of the same model over the same gaps reuses them and gives the
    # numbers of a run that computes them afresh, bit for bit; another model or other
    # gaps get their own.
    from myochain.estimation import recovery

    m = _model()
    Y, U = _data(m, 600, seed=8)
    for row, a, b in GAPS["several rows"]:
        Y[row, a:b] = np.nan
    Y2, _ = _data(m, 600, seed=9)  # other data over the same gaps
    Y2[np.isnan(Y)] = np.nan
    recovery._plans.clear()
    first = smooth(m, Y, U, keep=("filtered",), whiten=True)
    kept = len(recovery._plans)
    assert kept >= 1
    for data in (Y, Y2):
        before = {id(p) for p in recovery._plans.values()}
        again = smooth(m, data, U, keep=("filtered",), whiten=True)
        assert {id(p) for p in recovery._plans.values()} == before  # from the cache
        recovery._plans.clear()
        fresh = smooth(m, data, U, keep=("filtered",), whiten=True)
        assert again.loglik == fresh.loglik
        for name in ("innovations", "whitened", "filtered", "smoothed"):
            np.testing.assert_array_equal(getattr(again, name), getattr(fresh, name))
        for wa, wb in zip(again._cov["predicted"], fresh._cov["predicted"], strict=True):
            np.testing.assert_array_equal(wa.cov, wb.cov)
    assert first.loglik != again.loglik  # other data
    m2 = LinearGaussianModel(m.F, m.H, 2.0 * m.Q, m.R, m.G)
    smooth(m2, Y, U)
    assert len(recovery._plans) > kept  # another model: plans of its own


def test_prepared_measurements_refuse_bad_input() -> None:
    m = _model()
    with pytest.raises(ParameterError, match="Y must not contain infinities"):
        Measurements(np.array([[0.0, np.inf]]))
    with pytest.raises(ParameterError, match=r"Y must have shape \(p, N\)"):
        Measurements(np.zeros((2, 3, 4)))
    with pytest.raises(ParameterError, match="at least one sample"):
        Measurements(np.zeros((2, 0)))
    # prepared for another model: the rows must match the model's outputs
    with pytest.raises(ParameterError, match=r"Y must have shape \(2, N\)"):
        kalman_filter(m, Measurements(np.zeros((3, 10))))


def test_factored_window_equals_the_general_solve(monkeypatch: pytest.MonkeyPatch) -> None:
    # After a gap the window's correction M_j = (I + D0 O_j)^-1 D0 is carried as
    # Z C_j Z' with D0 = Z Z' (of low rank after a gap of the joint model). The same plan
    # with the factor refused (the general solve, used for an indefinite D0) is the
    # independent route: the innovation covariances, their inverses and log-determinants,
    # and the covariance correction Phi^j M_j Phi^j' agree to rounding (measured at most
    # 1.0e-15 relative, the log-determinants exactly): bound 1e-14. Two deviations: the one a 30-sample gap in row 0
    # leaves (full rank here) and one of rank 2.
    from myochain.estimation import recovery

    m = _model()
    ss = steady_state(m)
    rec = recovery.Recovery(m.F, m.H, ss.P, ss.K, ss.S)
    P, H1, R1 = ss.P, m.H[1:], m.R[1:, 1:]
    for _ in range(30):  # a gap in row 0: only row 1 updates
        P = P - P @ H1.T @ np.linalg.solve(H1 @ P @ H1.T + R1, H1 @ P)
        P = m.F @ P @ m.F.T + m.Q
    V = np.random.default_rng(4).standard_normal((4, 2)) * np.sqrt(np.diag(ss.P))[:, None]
    for D0, rank in ((P - ss.P, 4), (V @ V.T, 2)):
        Z = recovery.factor(D0, ss.P)
        assert Z is not None and Z.shape == (4, rank)
        s = np.sqrt(np.diag(ss.P + D0))
        # Z Z' = D0 to rounding of the variances (measured 8e-16): bound 5e-15
        np.testing.assert_allclose((Z @ Z.T - D0) / np.outer(s, s), 0.0, atol=5e-15)
        fac = rec._plan(D0, 400)
        with monkeypatch.context() as mp:
            mp.setattr(recovery, "factor", lambda D0, P: None)
            gen = rec._plan(D0, 400)
        assert gen.Z.shape == (4, 4) and fac.T == gen.T and fac.converged == gen.converged
        for name in ("Sj", "Sji"):
            a, b = getattr(fac, name), getattr(gen, name)
            assert np.abs(a - b).max() <= 1e-14 * np.abs(b).max(), name
        np.testing.assert_allclose(fac.logdet, gen.logdet, rtol=1e-14)
        corr_f = fac.PZ @ fac.C @ np.swapaxes(fac.PZ, 1, 2)
        corr_g = gen.PZ @ gen.C @ np.swapaxes(gen.PZ, 1, 2)
        assert np.abs(corr_f - corr_g).max() <= 1e-14 * np.abs(corr_g).max()
        np.testing.assert_allclose(fac.D_end, gen.D_end, rtol=0, atol=1e-14 * np.abs(D0).max())
    # an indefinite deviation is refused (the general solve takes it)
    assert recovery.factor(-(V @ V.T), ss.P) is None


def test_batched_spd_inverse_equals_numpy() -> None:
    # spd_inverse: one batched Cholesky and a vectorised triangular inverse. Reference:
    # numpy's inv and slogdet, matrix by matrix; condition numbers up to 1e6, so rounding
    # of about 1e-16 * 1e6 (measured: log-determinants 2.6e-11 apart, inverses 1.1e-11 of
    # the largest entry): bounds 2e-10 and 1e-10.
    from myochain.estimation.recovery import spd_inverse

    rng = np.random.default_rng(3)
    for r in (1, 3, 5, 8):
        X = rng.standard_normal((50, r, r))
        w = 10.0 ** rng.uniform(-3, 3, (50, r))
        Q = np.linalg.qr(X)[0]
        B = Q @ (w[:, :, None] * np.swapaxes(Q, 1, 2))
        inv, logdet = spd_inverse(B)
        np.testing.assert_allclose(logdet, np.linalg.slogdet(B)[1], rtol=0, atol=2e-10)
        ref = np.linalg.inv(B)
        assert np.abs(inv - ref).max() <= 1e-10 * np.abs(ref).max()
    with pytest.raises(np.linalg.LinAlgError):
        spd_inverse(-np.eye(3)[None])


@pytest.mark.parametrize("block", [7, 65536])
@pytest.mark.parametrize("length", [1, 2, 5, 3000])
def test_backward_recursion_in_place_equals_a_loop(
    length: int, block: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The smoother's steady stretch xs[k] = J xs[k+1] + Bc [xf[k]; u[k]], run forward on
    # time-reversed views block by block and written into xs in place, against the plain
    # backward loop over the same stretch [a, top) of a longer array (the samples outside
    # untouched), in one block and in blocks of 7 samples. Same products, other
    # association of the block recursion: measured 0 to 4.2e-16 of the largest value;
    # bound 3e-15.
    from myochain.estimation import kalman

    monkeypatch.setattr(kalman, "_BACKWARD_BLOCK", block)
    rng = np.random.default_rng(3)
    n, m = 4, 2
    J = 0.9 * np.linalg.qr(rng.standard_normal((n, n)))[0]
    Bc = rng.standard_normal((n, n + m))
    a, top = 7, 7 + length
    xf, U = rng.standard_normal((n, top + 3)), rng.standard_normal((m, top + 3))
    xs = rng.standard_normal((n, top + 3))
    ref = xs.copy()
    for k in range(top - 1, a - 1, -1):
        ref[:, k] = J @ ref[:, k + 1] + Bc @ np.concatenate([xf[:, k], U[:, k]])
    kalman._backward_lti(J, Bc, xs, a, top, xf, U)
    assert np.abs(xs - ref).max() <= 3e-15 * np.abs(ref).max()
    assert np.array_equal(xs[:, :a], ref[:, :a]) and np.array_equal(xs[:, top:], ref[:, top:])


def test_smooth_without_the_filtered_means_smooths_the_same() -> None:
    # filtered=False only leaves out the filtered means' copy: the smoothed means and
    # variances are the very same numbers
    m = _model()
    Y, U = _data(m, 300, seed=2)
    Y[1, 100:120] = np.nan
    full = smooth(m, Y, U, x0=np.zeros(4), covariances=True)
    light = smooth(m, Y, U, x0=np.zeros(4), covariances=True, filtered=False)
    assert light.filtered is None and full.filtered is not None
    assert np.array_equal(light.smoothed, full.smoothed)
    assert np.array_equal(light.variances("smoothed"), full.variances("smoothed"))


def test_steady_stretch_in_pieces_equals_one_piece(monkeypatch: pytest.MonkeyPatch) -> None:
    # Long steady stretches are filtered in pieces (262144 samples); here pieces of 7
    # samples against one: the same filter, the state carried across each boundary.
    # Measured: means 1.6e-15 and innovations 7e-16 of their largest value,
    # log-likelihood 1.6e-15 relative; bounds 1.5e-14.
    from myochain.estimation import kalman

    m = _model()
    Y, U = _data(m, 400, seed=5)
    Y[0, 200:210] = np.nan  # a window between two stretches
    one = smooth(m, Y, U, x0=np.zeros(4), keep=("predicted",))
    monkeypatch.setattr(kalman, "_STRETCH_PIECE", 7)
    many = smooth(m, Y, U, x0=np.zeros(4), keep=("predicted",))
    for kind in ("predicted", "filtered", "smoothed"):
        a, b = getattr(many, kind), getattr(one, kind)
        assert np.abs(a - b).max() <= 1.5e-14 * np.abs(b).max(), kind
    ok = ~np.isnan(one.innovations)
    assert np.array_equal(ok, ~np.isnan(many.innovations))
    assert (
        np.abs(many.innovations[ok] - one.innovations[ok]).max()
        <= 1.5e-14 * np.abs(one.innovations[ok]).max()
    )
    assert many.loglik == pytest.approx(one.loglik, rel=1.5e-14)

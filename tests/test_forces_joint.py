"""Joint input-state estimation (augmented Kalman filter + RTS smoother).

References: the true forces of the figure-C simulation, filterpy's KalmanFilter (an
independent implementation) and the exact time-varying smoother.
"""

import numpy as np
import pytest
from _forces_cases import NOISE_SD, figure_c_fine, noisy_recording, nrmse, true_forces

from myochain import Muscle, ParameterError
from myochain.forces import invert, joint_estimate
from myochain.forces.joint import augmented_model
from myochain.forces.kalman import exact_smoother, steady_state, steady_state_smoother

NODAL = ("f1", "f2", "f3", "f4")


@pytest.fixture(scope="module")
def fine():
    return figure_c_fine()


@pytest.fixture(scope="module")
def truth(fine):
    return true_forces(fine, step=100)


@pytest.mark.parametrize("seed", [101, 202])
def test_figure_c_nodal_forces_within_12_percent(fine, truth, seed):
    # acceptance: figure C at 1 kHz, 0.02 mm noise; NRMSE = RMSE / (max - min) of the truth
    res = invert(Muscle(), noisy_recording(fine, seed), "joint", kernel_residual=False)
    for n in NODAL:
        assert nrmse(truth[n], res[n]) <= 0.12, (n, nrmse(truth[n], res[n]))
    est = res.joint
    assert est.noise_sd == pytest.approx(NOISE_SD, rel=0.1)  # the noise the data were made with
    times = sorted(t for t, _ in est.jumps)
    assert len(times) == 2 and times[0] <= 0.003 and abs(times[1] - 0.4) <= 0.003


def test_nodal_basis_also_within_12_percent(fine, truth):
    res = invert(
        Muscle(),
        noisy_recording(fine, 7),
        "joint",
        kernel_residual=False,
        joint_options={"basis": "nodal"},
    )
    for n in NODAL:
        assert nrmse(truth[n], res[n]) <= 0.12, n


def _system(n=300, seed=3):
    muscle = Muscle()
    model = augmented_model(muscle, 1e-3, "element")
    rng = np.random.default_rng(seed)
    U = np.zeros((5, n))
    U[0] = np.where(np.arange(n) > 100, 30.0, 0.0)
    Y = 1e-3 * rng.standard_normal((5, n)) * 0.02 + 1e-3 * np.linspace(0, 1, n)
    q = np.array([5.0, 20.0, 5.0, 0.1])
    return model, model.Q(q), NOISE_SD**2 * np.eye(5), U, Y


def test_filter_matches_filterpy():
    from filterpy.kalman import KalmanFilter

    model, Q, R, U, Y = _system(n=150)
    nz = model.F.shape[0]
    z0 = np.zeros(nz)
    P0 = steady_state(model.F, model.H, Q, R).P
    out, _ = exact_smoother(model.F, model.Gu, model.H, Q, R, z0, P0, U, Y)
    kf = KalmanFilter(dim_x=nz, dim_z=5, dim_u=5)
    kf.F, kf.H, kf.Q, kf.R, kf.B = model.F, model.H, Q, R, model.Gu
    kf.x, kf.P = z0.copy(), P0.copy()
    ref = np.empty((nz, U.shape[1]))
    for k in range(U.shape[1]):
        kf.update(Y[:, k])
        ref[:, k] = kf.x
        kf.predict(u=U[:, k])
    for i in range(nz):
        scale = np.abs(ref[i]).max()
        assert np.abs(out.filtered[i] - ref[i]).max() <= 1e-7 * scale + 1e-15, i


def test_steady_state_route_equals_exact_smoother():
    model, Q, R, U, Y = _system(n=3000)
    ss = steady_state(model.F, model.H, Q, R)
    z0 = np.zeros(model.F.shape[0])
    fast = steady_state_smoother(model.F, model.Gu, model.H, ss, z0, U, Y, keep=True)
    loop, Ps = exact_smoother(model.F, model.Gu, model.H, Q, R, z0, ss.P, U, Y)
    # the smoother gain uses a pseudo-inverse of the predicted covariance (condition ~1e17
    # along the flushed fast modes), so the smoothed states agree to 1e-5, the filter to 1e-7
    for name, rtol in (("predicted", 1e-7), ("filtered", 1e-7), ("smoothed", 1e-5)):
        a, b = getattr(fast, name), getattr(loop, name)
        for i in range(a.shape[0]):
            scale = np.abs(b[i]).max()
            assert np.abs(a[i] - b[i]).max() <= rtol * scale + 1e-15, (name, i)
    assert fast.loglik == pytest.approx(loop.loglik, rel=1e-9)
    # far from the end (the smoother converges backwards) the covariance is the steady one
    assert np.allclose(Ps[100][10:, 10:], ss.Ps[10:, 10:], rtol=1e-4, atol=1e-12)


def test_gaps_use_the_exact_route(fine, truth):
    rec = noisy_recording(fine, 9)
    rec.columns["x2"][200:230] = np.nan
    rec.columns["x4"][50] = np.nan
    res = invert(
        Muscle(),
        rec,
        "joint",
        kernel_residual=False,
        joint_options={"intensities": [80.0, 700.0, 100.0, 2.0], "jumps": False},
        noise_sd=NOISE_SD,
    )
    assert res.joint.route == "exact"
    assert all(np.isfinite(res[n]).all() for n in NODAL)
    for n in NODAL:
        assert nrmse(truth[n], res[n]) <= 0.2, n
    assert res.balance is None


def test_bad_options(fine):
    rec = noisy_recording(fine, 1)
    t, Y, P = rec.t, rec.markers, rec.P_ext
    with pytest.raises(ParameterError, match="intensities"):
        joint_estimate(Muscle(), t, Y, P, intensities=[1, 2, 3])
    with pytest.raises(ParameterError, match="noise_sd"):
        joint_estimate(Muscle(), t, Y, P, noise_sd=-1.0)
    with pytest.raises(ParameterError, match="basis"):
        joint_estimate(Muscle(), t, Y, P, basis="modal")

"""The joint estimator on noise-free and on quantised markers.

References: the variance of uniform rounding, delta^2 / 12 (closed form), and the forces
the figure-C simulation was driven with.
"""

import numpy as np
import pytest
from _forces_cases import exact_recording, figure_c_fine, held_forces, noisy_recording

from myochain import Muscle
from myochain.forces import invert, joint_estimate
from myochain.forces.joint import _noise_floor
from myochain.io import Recording

N = 250  # samples at 1 kHz


def test_noise_floor_is_the_rounding_of_the_markers():
    rng = np.random.default_rng(5)
    x = 1e-3 * np.cumsum(rng.standard_normal((5, 2000)), axis=1)
    # markers written to 1e-8 m: the rounding error is uniform over one step
    delta = 1e-8
    assert _noise_floor(np.round(x / delta) * delta) == pytest.approx(delta**2 / 12, rel=1e-9)
    # at full precision the resolution is the float64 spacing of the values
    eps = np.finfo(float).eps
    want = np.mean((eps * np.abs(x).max(axis=1)) ** 2 / 12)
    assert _noise_floor(x) == pytest.approx(want, rel=1e-12)
    # gaps (NaN) are left out
    y = x.copy()
    y[2, 100:150] = np.nan
    assert _noise_floor(y) == pytest.approx(want, rel=1e-12)


@pytest.fixture(scope="module")
def noise_free():
    fine = figure_c_fine()
    rec = exact_recording(fine, 100, derivatives=False)
    Y = np.vstack([rec[f"x{k}"][:N] for k in range(5)])
    est = joint_estimate(Muscle(), rec.t[:N], Y, rec["P_ext"][:N])
    held = held_forces(fine, 100)
    return est, np.vstack([held[f"f{k}"][:N] for k in range(1, 5)]), Y


def test_noise_free_markers(noise_free):
    est, f, Y = noise_free
    assert np.isfinite(est.noise_sd) and est.noise_sd**2 >= _noise_floor(Y)
    err = est.forces - f
    rms = np.sqrt(np.mean(err**2, axis=1))
    # the estimator has no noise to trade against and gives f4, next to the origin tendon,
    # to 7e-5 N and f3 to 0.07 N (forces of 5 N); f1 and f2 differ by what moves x0
    # against x1, some 1e-11 m, below the misfit of the model (3.6e-10 m, the fitted
    # noise): 0.3 N and 1.9 N, which their bands cover on 90-91 % of the samples
    assert rms[3] <= 3e-4 and rms[2] <= 0.2, rms
    cover = np.mean(np.abs(err) <= 1.96 * est.sd, axis=1)
    assert np.all(cover >= 0.85), cover


def test_noise_free_fit_keeps_a_stable_filter(noise_free):
    # The steady filter of a detectable model is stable (closed form: the Riccati
    # solution's closed loop has every eigenvalue inside the unit circle); noise-free
    # markers drive the intensities to where float64 loses the solution, and such a
    # filter (measured spectral radius 1.04 on one fit) must not be the estimate.
    est, _, _ = noise_free
    from myochain.estimation import steady_state
    from myochain.forces.augmented import augmented_model

    model = augmented_model(Muscle(), 1e-3, est.basis, est.prior)
    ssm = model.state_space(est.intensity, est.noise_sd**2)
    ss = steady_state(ssm, smoother=False)
    Phi = ssm.F @ (np.eye(ssm.F.shape[0]) - ss.K @ ssm.H)
    assert np.max(np.abs(np.linalg.eigvals(Phi))) < 1.0


def _first(rec: Recording, n: int) -> Recording:
    return Recording(rec.t[:n], {k: v[:n] for k, v in rec.columns.items()})


def test_noise_free_markers_get_no_innovation_warning():
    # A simulation's markers leave innovations of rounding and discretisation, neither
    # Gaussian nor white: the checks would call the model wrong (they did, with scale
    # ratios of 1e-17 to 1e-10). They are not run below 1 nm of fitted noise, and say so;
    # on markers with 0.02 mm of noise they run as before.
    fine = figure_c_fine()
    quiet = invert(Muscle(), _first(exact_recording(fine, 100, derivatives=False), N), "joint")
    text = quiet.summary()
    assert "innovation checks not run" in text and "innovation scale" not in text
    noisy = invert(Muscle(), _first(noisy_recording(fine, 3), N), "joint")
    assert "innovation checks not run" not in noisy.summary()

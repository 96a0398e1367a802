"""A record kept at every other sample, smoothed at twice the interval (the held-out fits)."""

from __future__ import annotations

import numpy as np
import pytest

from myochain.errors import ParameterError
from myochain.estimation import smooth
from myochain.kinematics.estimate import _smooth_both_ways
from myochain.kinematics.halfgrid import smooth_every_other
from myochain.kinematics.likelihood import fit_noise
from myochain.kinematics.models import MODELS, diffuse_prior, process_model


def _record(N: int, seed: int) -> tuple[np.ndarray, float]:
    rng = np.random.default_rng(seed)
    dt = 0.002
    t = np.arange(N) * dt
    x = 0.01 * np.tanh((t - 0.3) / 0.01) + 0.02 * np.sin(2 * np.pi * 1.7 * t)
    z = x + 2e-4 * rng.standard_normal(N)
    z[[30, 31, 32, 33, 101]] = np.nan  # a gap and a lone missing sample
    return z, dt


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("N", [300, 301])
def test_the_half_record_at_twice_the_interval_is_the_time_varying_posterior(
    name: str, N: int
) -> None:
    # Independent route: the same half record (every other sample missing) through the
    # estimation core at dt, where the alternating gaps keep the filter in its exact
    # time-varying loop. Both are the same posterior (the recursions regrouped), so the
    # differences are rounding: measured on these records at most 1.1e-12 of the sd in
    # the means and 1.0e-10 relative in the variances for white-snap, 2.4e-13 and 1.7e-12
    # for the three-state models (on the transient records of the test set up to 2e-11
    # and 3e-10 for white-snap); asserted about four times the figures here.
    tol_mean, tol_var = (4e-12, 4e-10) if name == "white-snap" else (1e-12, 7e-12)
    z, dt = _record(N, seed=N)
    pm = process_model(name, dt)
    f = fit_noise(z, pm)
    for first in (0, 1):
        zh = np.where(np.arange(N) % 2 == first, z, np.nan)
        xs0, vs0 = _smooth_both_ways(zh, pm, f, "fast")
        xs1, vs1 = _smooth_both_ways(zh, pm, f, "fast", every_other=first)
        assert np.max(np.abs(xs1 - xs0) / np.sqrt(vs0)) < tol_mean
        assert np.max(np.abs(vs1 / vs0 - 1)) < tol_var


def test_one_run_from_a_skipped_first_sample_matches_the_core() -> None:
    # Independent route: smooth() at dt, one direction, the prior at sample 0 (which is
    # skipped: it is moved over dt before the run at 2 dt starts). Compared on the second
    # half, the samples a run supplies to the estimate (near the diffuse start both runs
    # lose digits of the covariance: 2e-6 relative at sample 0, below 3e-12 from sample
    # 10). Measured there 9e-12 of the sd in the means, 3e-12 relative in the variances;
    # asserted 3e-11.
    z, dt = _record(200, seed=5)
    pm = process_model("white-jerk", dt)
    f = fit_noise(z, pm)
    zh = np.where(np.arange(z.size) % 2 == 1, z, np.nan)
    x0, P0 = diffuse_prior(pm, zh, f.r)
    model = pm.state_space(f.r, f.q)
    ref = smooth(model, zh[None, :], x0=x0, P0=P0, covariances=True)
    mean, var = smooth_every_other(model, zh, 1, x0, P0)
    h = z.size // 2
    v0 = ref.variances("smoothed")[:, h:]
    assert np.max(np.abs(mean[:, h:] - ref.smoothed[:, h:]) / np.sqrt(v0)) < 3e-11
    assert np.max(np.abs(var[:, h:] / v0 - 1)) < 3e-11


def test_samples_off_the_kept_grid_must_be_missing() -> None:
    z, dt = _record(120, seed=1)
    pm = process_model("white-jerk", dt)
    x0, P0 = diffuse_prior(pm, z, 1e-8)
    with pytest.raises(ParameterError, match="NaN at every sample but 0, 2"):
        smooth_every_other(pm.state_space(1e-8, 1.0), z, 0, x0, P0)
    with pytest.raises(ParameterError, match="first must be 0 or 1"):
        smooth_every_other(pm.state_space(1e-8, 1.0), z, 2, x0, P0)

"""Process models of myochain.kinematics against filterpy's and scipy's own matrices."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from filterpy.common import Q_continuous_white_noise, Q_discrete_white_noise

from myochain.errors import ParameterError
from myochain.kinematics import MODELS, diffuse_prior, process_model


@pytest.mark.parametrize("dt", [1e-3, 0.0201])
@pytest.mark.parametrize(("name", "dim"), [("white-jerk", 3), ("white-snap", 4)])
def test_continuous_models_match_filterpy(name: str, dim: int, dt: float) -> None:
    m = process_model(name, dt)
    # Reference: filterpy.common.Q_continuous_white_noise (its own closed form); F from
    # scipy's expm of the integrator chain. Tolerance: rounding, relative 1e-13.
    Q_ref = Q_continuous_white_noise(dim, dt, 1.0)
    np.testing.assert_allclose(m.Q1, Q_ref, rtol=1e-13, atol=0)
    F_ref = scipy.linalg.expm(np.diag(np.ones(dim - 1), 1) * dt)
    np.testing.assert_allclose(m.F, F_ref, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(m.Q(7.5), 7.5 * Q_ref, rtol=1e-13, atol=0)


def test_constant_acceleration_is_filterpys_discrete_white_noise() -> None:
    dt = 0.01
    m = process_model("constant-acceleration", dt)
    # Reference: filterpy's discrete white-noise (piecewise constant acceleration
    # increment) model with increment variance q dt; exact up to rounding.
    np.testing.assert_allclose(m.Q(3.0), Q_discrete_white_noise(3, dt, 3.0 * dt), rtol=1e-14)
    assert m.n_states == 3 and m.intensity_unit == "m^2/s^5"


def test_white_snap_has_four_states_and_unit() -> None:
    m = process_model("white-snap", 1e-3)
    assert m.n_states == 4 and m.intensity_unit == "m^2/s^7"
    assert m.H.tolist() == [[1.0, 0.0, 0.0, 0.0]]


def test_diffuse_prior_starts_at_first_observed_sample() -> None:
    m = process_model("white-jerk", 0.1)
    x0, P0 = diffuse_prior(m, np.array([np.nan, 2.0, 3.0]), 0.5)
    # Position at the first observed value, derivatives 0, variance 1e4 r / dt^(2i).
    np.testing.assert_array_equal(x0, [2.0, 0.0, 0.0])
    np.testing.assert_allclose(np.diag(P0), [5e3, 5e5, 5e7], rtol=1e-14)


def test_bad_model_arguments() -> None:
    with pytest.raises(ParameterError, match="model must be one of"):
        process_model("white-noise", 1e-3)
    with pytest.raises(ParameterError, match="dt must be finite and positive"):
        process_model(MODELS[0], 0.0)

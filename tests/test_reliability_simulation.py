"""Property tests of the forward simulation over random valid muscles and inputs.

References are independent routes: the plain-loop propagation (``method="loop"``),
:func:`control.forced_response` (first-order hold, its own discretisation and loop), and
the series-spring closed form of the static deflection.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from _reliability_strategies import muscles, random_inputs, seeds
from hypothesis import given, settings
from hypothesis import strategies as st

from myochain import Muscle, simulate
from myochain.signals import INPUTS, OUTPUTS

#: Agreement of two exact simulations, relative to each signal's largest magnitude. The
#: plain loop and the block recursion round differently; on the stiffest random muscles
#: (poles beyond -1e8 1/s) the accelerations differ by about 1e-11 of their range.
REL_TOL = 1e-9

dts = st.floats(-5.0, -2.0).map(lambda e: 10.0**e)  # s


def _assert_close(
    muscle: Muscle, actual: np.ndarray, expected: np.ndarray, U: np.ndarray, what: str
) -> None:
    """Each output within REL_TOL of the magnitude of the terms it is summed from.

    Outputs such as the accelerations are small differences of large terms
    (``K4 x4 / m4`` is 3e8 times ``x4``), so their rounding scales with the terms:
    ``sum_j |C_ij| max|x_j| + sum_j |D_ij| max|u_j|``.
    """
    xmax = np.max(np.abs(expected[:10]), axis=1)
    umax = np.max(np.abs(U), axis=1)
    scale = np.abs(muscle.C) @ xmax + np.abs(muscle.D) @ umax
    scale = np.where(scale > 0, scale, 1.0)
    err = np.max(np.abs(actual - expected), axis=1) / scale
    worst = int(np.argmax(err))
    assert err[worst] <= REL_TOL, f"{what}: {OUTPUTS[worst]} off by {err[worst]:.3g} of its scale"


def _initial_state(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed + 1)
    return np.concatenate([1e-3 * rng.standard_normal(5), 1e-2 * rng.standard_normal(5)])


@settings(max_examples=40)
@given(
    muscle=muscles, n=st.integers(2, 3000), dt=dts, seed=seeds, hold=st.sampled_from(["zoh", "foh"])
)
def test_fast_matches_plain_loop(muscle: Muscle, n: int, dt: float, seed: int, hold: str) -> None:
    """Reference: the plain Python loop over the same exact discretisation."""
    t = np.arange(n) * dt
    inputs = random_inputs(seed, n)
    x0 = _initial_state(seed)
    fast = simulate(muscle, t, inputs, hold=hold, initial_state=x0)
    loop = simulate(muscle, t, inputs, hold=hold, initial_state=x0, method="loop")
    _assert_close(muscle, fast.y, loop.y, fast.u, "fast vs loop")
    np.testing.assert_array_equal(fast.u, loop.u)


@settings(max_examples=25)
@given(muscle=muscles, n=st.integers(2, 1500), dt=dts, seed=seeds)
def test_fast_foh_matches_control_forced_response(
    muscle: Muscle, n: int, dt: float, seed: int
) -> None:
    """Reference: control.forced_response (linear interpolation of the inputs = foh)."""
    t = np.arange(n) * dt
    inputs = random_inputs(seed, n)
    x0 = _initial_state(seed)
    fast = simulate(muscle, t, inputs, hold="foh", initial_state=x0)
    ref = control.forced_response(muscle.ss, t, fast.u, X0=x0)
    _assert_close(muscle, fast.y, np.asarray(ref.outputs), fast.u, "fast vs forced_response")


@pytest.mark.parametrize("n", [8192, 8193, 8194, 16385, 3 * 8192 + 17])
@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_fast_matches_loop_across_chunk_boundaries(n: int, hold: str) -> None:
    """The recursion works in chunks of 8192 samples and blocks of 16; cross the seams.

    Reference: the plain loop, paper's muscle, seeded random inputs.
    """
    muscle = Muscle()
    t = np.arange(n) * 1e-4
    inputs = random_inputs(12345 + n, n)
    fast = simulate(muscle, t, inputs, hold=hold, initial_state="static")
    loop = simulate(muscle, t, inputs, hold=hold, initial_state="static", method="loop")
    _assert_close(muscle, fast.y, loop.y, fast.u, "fast vs loop")


def _series_spring_state(K: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Static displacements from the closed form of a chain of springs in series.

    Spring k carries the tension ``T_k = P_ext - (f1 + ... + f_k)`` (f: nodal forces of
    docs/model.rst), and ``x4 = -T_4/K4``, ``x_k = x_(k+1) - T_k/K_k``.
    """
    P_ext, P11, P12, P21, P22, P31, P32 = u
    f = [P11, P21 - P12, P31 - P22, -P32]
    T = P_ext - np.concatenate([[0.0], np.cumsum(f)])
    x = np.empty(5)
    x[4] = -T[4] / K[4]
    for k in range(3, -1, -1):
        x[k] = x[k + 1] - T[k] / K[k]
    return x


@settings(max_examples=60)
@given(muscle=muscles, seed=seeds)
def test_static_deflection_matches_series_springs(muscle: Muscle, seed: int) -> None:
    """Reference: the series-spring closed form, for static_state and for a long simulation."""
    rng = np.random.default_rng(seed)
    u = 10.0 * rng.standard_normal(len(INPUTS))
    x_ref = _series_spring_state(muscle.params.K, u)
    scale = np.max(np.abs(x_ref))
    xs = muscle.static_state(u)
    np.testing.assert_allclose(xs[:5], x_ref, rtol=0, atol=1e-12 * scale)
    np.testing.assert_array_equal(xs[5:], 0.0)
    # Step response from rest, sampled exactly (zoh of constant inputs) after 60 and 120
    # time constants of the slowest pole: the transient is below e^-60. The exact
    # discretisation (expm) is accurate to about eps times the stiffness ratio
    # |s_fast| / |s_slow| (up to 1e9 here; 6e6 for the paper's muscle).
    rates = np.abs(muscle.poles.real)
    tol = 100 * np.finfo(float).eps * rates.max() / rates.min()
    T = 60.0 / rates.min()
    result = simulate(muscle, [0.0, T, 2 * T], dict(zip(INPUTS, u, strict=True)))
    x_end = np.array([result[f"x{k}"][-1] for k in range(5)])
    np.testing.assert_allclose(x_end, x_ref, rtol=0, atol=tol * scale)
    v_end = np.array([result[f"v{k}"][-1] for k in range(5)])
    assert np.max(np.abs(v_end)) <= tol * scale * rates.max()


@settings(max_examples=40)
@given(muscle=muscles, p_ext=st.floats(0.01, 1e3))
def test_pulling_orders_the_masses(muscle: Muscle, p_ext: float) -> None:
    """Sign convention (docs/conventions.rst): P_ext > 0 gives x0 < x1 < ... < x4 < 0."""
    x = muscle.static_state([p_ext, 0, 0, 0, 0, 0, 0])[:5]
    assert np.all(np.diff(x) > 0) and x[4] < 0
    # Closed form of the whole chain: x0 = -P_ext * sum(1/K).
    assert x[0] == pytest.approx(-p_ext * muscle.params.compliance, rel=1e-12)


@settings(max_examples=30)
@given(muscle=muscles, seed=seeds, hold=st.sampled_from(["zoh", "foh"]))
def test_static_start_stays_at_rest(muscle: Muscle, seed: int, hold: str) -> None:
    """An equilibrium start under constant inputs stays put (reference: static_state)."""
    rng = np.random.default_rng(seed)
    u = 10.0 * rng.standard_normal(len(INPUTS))
    t = np.arange(300) * 1e-3
    result = simulate(
        muscle, t, dict(zip(INPUTS, u, strict=True)), hold=hold, initial_state="static"
    )
    xs = muscle.static_state(u)
    scale = np.max(np.abs(xs[:5]))
    np.testing.assert_allclose(result.x[:5], np.repeat(xs[:5, None], t.size, 1), atol=1e-10 * scale)

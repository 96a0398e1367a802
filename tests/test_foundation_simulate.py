"""Exact simulation: agreement with python-control, figure C, holds, the fast recursion."""

import control
import numpy as np
import pytest

from myochain import (
    Muscle,
    MuscleParameters,
    ParameterError,
    SignalNameError,
    TimeGridError,
    figure_c,
    figure_c_inputs,
    simulate,
)
from myochain.discretization import discretize
from myochain.recursion import BlockPropagator, propagate_loop
from myochain.signals import INPUTS, OUTPUTS


def random_steps(rng, n_inputs, N, hold=100):
    """Piecewise-constant random inputs (N), changing every `hold` samples."""
    k = -(-N // hold)
    return np.repeat(rng.normal(scale=5.0, size=(n_inputs, k)), hold, axis=1)[:, :N]


def rel_err(a, b):
    """max |a - b| / max |b| per signal (rows)."""
    scale = np.max(np.abs(b), axis=1)
    scale[scale == 0] = 1.0
    return np.max(np.abs(a - b), axis=1) / scale


def test_agrees_with_control_forced_response():
    # Independent route: python-control's forced_response (a first-order-hold loop).
    m = Muscle()
    rng = np.random.default_rng(7)
    N = 20000
    t = np.arange(N) * 1e-4
    U = random_steps(rng, 7, N)
    ref = control.forced_response(m.ss, t, U)
    r = simulate(m, t, dict(zip(INPUTS, U, strict=True)), hold="foh")
    assert rel_err(r.y, ref.y).max() < 1e-10
    assert rel_err(r.x, ref.x).max() < 1e-10


def test_figure_c_values_from_design_notes():
    # docs/conventions.rst (read off the paper's figure C): at t = 0.099 s, x0 = x1 = +5.45 mm,
    # x2 = +4.82 mm, x3 = +0.63 mm, x4 = 0, to 3 digits.
    r = figure_c()
    i = int(np.argmin(np.abs(r.t - 0.099)))
    assert r.t[i] == pytest.approx(0.099, abs=1e-12)
    got_mm = [1e3 * r[f"x{k}"][i] for k in range(5)]
    np.testing.assert_allclose(got_mm, [5.45, 5.45, 4.82, 0.63, 0.0], atol=0.005)


def test_zoh_is_exact_for_steps_on_the_grid():
    # A constant input is both piecewise constant and piecewise linear: zoh, foh and
    # the closed-form step response of an expm must agree.
    m = Muscle()
    t = np.arange(0, 0.2, 1e-3)
    r0 = simulate(m, t, {"P_ext": 3.0}, hold="zoh")
    r1 = simulate(m, t, {"P_ext": 3.0}, hold="foh")
    # Accelerations of the light end masses (5e-5 and 1.1e-4 kg) are differences of terms
    # 1e4 times larger than themselves, so they keep fewer digits; every other signal agrees
    # to rounding.
    err = rel_err(r0.y, r1.y)
    acc = [OUTPUTS.index(f"a{k}") for k in range(5)]
    assert err[acc].max() < 1e-9
    assert np.delete(err, acc).max() < 1e-12
    # Closed form at t = 0.1: x(t) = A^-1 (expm(A t) - I) B u.
    import scipy.linalg

    u = np.zeros(7)
    u[0] = 3.0
    x_ref = np.linalg.solve(m.A, (scipy.linalg.expm(m.A * t[100]) - np.eye(10)) @ (m.B @ u))
    np.testing.assert_allclose(r0.x[:, 100], x_ref, rtol=1e-7, atol=1e-15)


def test_holds_differ_for_ramps():
    m = Muscle()
    t = np.arange(0, 0.02, 1e-3)
    ramp = 100.0 * t
    r0 = simulate(m, t, {"P_ext": ramp}, hold="zoh")
    r1 = simulate(m, t, {"P_ext": ramp}, hold="foh")
    assert np.max(np.abs(r0["x0"] - r1["x0"])) > 1e-6 * np.max(np.abs(r1["x0"]))


@pytest.mark.parametrize("N", [2, 3, 17, 8193, 8194, 20001])
@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_block_recursion_matches_plain_loop(N, hold):
    # Second method: the plain sample-by-sample loop, for record lengths around the chunk size.
    m = Muscle()
    rng = np.random.default_rng(N)
    t = np.arange(N) * 1e-4
    inputs = dict(zip(INPUTS, random_steps(rng, 7, N, hold=7), strict=True))
    x0 = rng.normal(scale=1e-3, size=10)
    fast = simulate(m, t, inputs, hold=hold, initial_state=x0)
    loop = simulate(m, t, inputs, hold=hold, initial_state=x0, method="loop")
    assert rel_err(fast.y, loop.y).max() < 1e-11


def test_block_recursion_with_complex_modes():
    # Underdamped muscle (complex poles): light damping.
    p = MuscleParameters(K=[3e4, 5e3, 1.5e3, 5e3, 3e4], L=[1.0, 0.5, 0.2, 0.5, 1.0], m=[0.01] * 5)
    m = Muscle(p)
    assert np.any(np.abs(m.poles.imag) > 0)
    rng = np.random.default_rng(11)
    A = m.A
    disc = discretize(A, m.B, 1e-4, "zoh")
    U = random_steps(rng, 7, 5000, hold=50)
    x0 = np.zeros(10)
    fast = BlockPropagator(disc).run(x0, U)
    loop = propagate_loop(disc, x0, U)
    assert rel_err(fast, loop).max() < 1e-11


def test_result_named_access_and_pandas():
    r = figure_c(dt=1e-4)
    assert r["x0"].shape == r.t.shape
    np.testing.assert_array_equal(r["P_ext"], figure_c_inputs()["P_ext"](r.t))
    df = r.to_pandas()
    assert list(df.columns) == ["t", *INPUTS, *OUTPUTS]
    assert len(df) == r.t.size
    # Still a python-control response.
    assert isinstance(r, control.TimeResponseData)
    assert r.outputs.shape == (19, r.t.size)
    assert r.output_labels == list(OUTPUTS)
    with pytest.raises(SignalNameError, match="nope"):
        r["nope"]


def test_plot_returns_control_plot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cp = figure_c(dt=1e-4).plot()
    assert isinstance(cp, control.ControlPlot)
    assert cp.axes.shape == (4, 1)
    assert "[m]" in cp.axes[0, 0].get_ylabel()
    assert len(cp.lines[0, 0]) == 5  # x0..x4
    plt.close(cp.figure)


def test_derived_outputs_read_in_any_order_match_control():
    # Independent route: python-control's forced_response gives all 19 outputs at once.
    # Reading one derived output first, then a state, then everything must give its
    # numbers, whatever the order (the derived rows are evaluated when first read).
    m = Muscle()
    rng = np.random.default_rng(3)
    N = 3000
    t = np.arange(N) * 1e-4
    U = random_steps(rng, 7, N, hold=30)
    ref = control.forced_response(m.ss, t, U)
    r = simulate(m, t, dict(zip(INPUTS, U, strict=True)), hold="foh")
    i_for, i_a3 = OUTPUTS.index("F_or"), OUTPUTS.index("a3")
    scale = np.max(np.abs(ref.y), axis=1)
    # Same bound as test_agrees_with_control_forced_response (rounding of two exact
    # discretisations, measured 2e-13).
    assert np.max(np.abs(r["F_or"] - ref.y[i_for])) < 1e-10 * scale[i_for]
    assert np.max(np.abs(r.outputs["a3"] - ref.y[i_a3])) < 1e-10 * scale[i_a3]
    assert rel_err(r.y, ref.y).max() < 1e-10
    df = r.to_pandas()
    np.testing.assert_array_equal(df["F_or"].to_numpy(), r.y[i_for])
    np.testing.assert_array_equal(df["x2"].to_numpy(), r.x[2])


def test_result_owns_its_arrays():
    m = Muscle()
    t = np.arange(0, 0.01, 1e-4)
    P = np.ones(t.size)
    r = simulate(m, t, {"P_ext": P})
    before = (r.t.copy(), r["P_ext"].copy(), r["x0"].copy())
    t[:] = 0.0
    P[:] = 5.0
    np.testing.assert_array_equal(r.t, before[0])
    np.testing.assert_array_equal(r["P_ext"], before[1])
    np.testing.assert_array_equal(r["x0"], before[2])


def test_callable_scalar_and_alias_inputs():
    m = Muscle()
    t = np.arange(0, 0.01, 1e-4)
    a = simulate(m, t, {"P2": 1.0})
    b = simulate(m, t, {"P21": lambda tt: np.ones_like(tt), "P22": np.ones(t.size)})
    np.testing.assert_array_equal(a.y, b.y)


def test_initial_state_static_stays_at_rest():
    m = Muscle()
    t = np.arange(0, 0.1, 1e-3)
    r = simulate(m, t, {"P_ext": 7.0}, initial_state="static")
    # Displacements are ~8e-3 m; the rounding of the static solve leaves a residual force
    # that moves the masses by less than 1e-10 m (or m/s).
    np.testing.assert_allclose(r.x, r.x[:, :1] * np.ones((1, t.size)), rtol=1e-9, atol=1e-10)


def test_bad_inputs():
    m = Muscle()
    t = np.arange(0, 0.01, 1e-4)
    with pytest.raises(SignalNameError, match="P99"):
        simulate(m, t, {"P99": 1.0})
    with pytest.raises(SignalNameError, match="twice"):
        simulate(m, t, {"P1": 1.0, "P11": 2.0})
    bad = np.ones(t.size)
    bad[3] = np.nan
    with pytest.raises(ParameterError, match=r"inputs\['P_ext'\].*index"):
        simulate(m, t, {"P_ext": bad})
    with pytest.raises(ParameterError, match="shape"):
        simulate(m, t, {"P_ext": np.ones(3)})
    with pytest.raises(TimeGridError, match="uniformly"):
        simulate(m, np.array([0.0, 0.1, 0.3]), None)
    with pytest.raises(TimeGridError, match="increasing"):
        simulate(m, np.array([0.0, 0.1, 0.1]), None)
    with pytest.raises(TimeGridError, match="at least 2"):
        simulate(m, np.array([0.0]), None)
    with pytest.raises(ParameterError, match="hold"):
        simulate(m, t, None, hold="cubic")
    with pytest.raises(TypeError, match="muscle"):
        simulate("muscle", t, None)
    with pytest.raises(ParameterError, match="initial_state"):
        simulate(m, t, None, initial_state=np.zeros(3))

"""The muscle as a named state-space system (eq. 6): structure, signs and statics."""

import control
import numpy as np
import pytest

from myochain import Muscle, MuscleParameters, ParameterError, SignalNameError, simulate
from myochain.signals import INPUTS, OUTPUTS, STATES

PAPER = MuscleParameters.paper()


def series_deflection(K, P):
    """Closed form: series springs under a pull P at mass 0, ground at the far end of 4.

    Spring k carries P, so x_k - x_{k+1} = -P / K_k and x_4 = -P / K_4.
    """
    return -P * np.cumsum((1.0 / np.asarray(K))[::-1])[::-1]


def test_named_signals():
    ss = Muscle().ss
    assert isinstance(ss, control.StateSpace)
    assert ss.input_labels == list(INPUTS)
    assert ss.state_labels == list(STATES)
    assert ss.output_labels == list(OUTPUTS)
    assert ss.input_labels == ["P_ext", "P11", "P12", "P21", "P22", "P31", "P32"]
    assert ss.output_labels[-4:] == ["F_ins", "F_or", "P_ten_in", "P_ten_or"]


def test_reduced_systems_names():
    m = Muscle()
    assert m.balanced_ss.input_labels == ["P_ext", "P1", "P2", "P3"]
    assert m.unbalanced_ss.input_labels == ["P_ext", "P11", "P12", "P2", "P31", "P32"]
    assert m.nodal_ss.input_labels == ["P_ext", "f1", "f2", "f3", "f4"]
    with pytest.raises(SignalNameError, match="kind"):
        m.system("bogus")


def test_matrices_against_eq6_written_out():
    # Independent route: assemble the accelerations from eq. 6 of the paper line by line.
    m = Muscle()
    K, L, mm = PAPER.K, PAPER.L, PAPER.m
    rng = np.random.default_rng(1)
    x, v, u = rng.normal(size=5), rng.normal(size=5), rng.normal(size=7)
    Pext, P11, P12, P21, P22, P31, P32 = u
    d = lambda a, i, j: a[i] - a[j]  # noqa: E731
    acc = np.array(
        [
            (-Pext - L[0] * d(v, 0, 1) - K[0] * d(x, 0, 1)) / mm[0],
            (P11 - L[0] * d(v, 1, 0) - K[0] * d(x, 1, 0) - L[1] * d(v, 1, 2) - K[1] * d(x, 1, 2))
            / mm[1],
            (
                P21
                - P12
                - L[1] * d(v, 2, 1)
                - K[1] * d(x, 2, 1)
                - L[2] * d(v, 2, 3)
                - K[2] * d(x, 2, 3)
            )
            / mm[2],
            (
                P31
                - P22
                - L[2] * d(v, 3, 2)
                - K[2] * d(x, 3, 2)
                - L[3] * d(v, 3, 4)
                - K[3] * d(x, 3, 4)
            )
            / mm[3],
            (-P32 - L[3] * d(v, 4, 3) - K[3] * d(x, 4, 3) - L[4] * v[4] - K[4] * x[4]) / mm[4],
        ]
    )
    xdot = m.A @ np.concatenate([x, v]) + m.B @ u
    np.testing.assert_allclose(xdot[:5], v, rtol=0, atol=0)
    np.testing.assert_allclose(xdot[5:], acc, rtol=1e-12)
    y = m.C @ np.concatenate([x, v]) + m.D @ u
    out = dict(zip(OUTPUTS, y, strict=True))
    # eqs. 1, 2, 10, 11 written out.
    assert out["F_ins"] == pytest.approx(-(L[0] * d(v, 0, 1) + K[0] * d(x, 0, 1)), rel=1e-12)
    assert out["F_or"] == pytest.approx(L[3] * d(v, 4, 3) + K[3] * d(x, 4, 3) + P32, rel=1e-12)
    assert out["P_ten_in"] == pytest.approx(Pext, rel=1e-15)
    assert out["P_ten_or"] == pytest.approx(-L[4] * v[4] - K[4] * x[4], rel=1e-12)
    np.testing.assert_allclose([out[f"a{k}"] for k in range(5)], acc, rtol=1e-12)


def test_sign_convention_pull_gives_ordered_negative_displacements():
    # docs/conventions.rst: a pulling P_ext > 0 gives, at rest, x0 < x1 < x2 < x3 < x4 < 0.
    m = Muscle()
    t = np.arange(0, 3.0, 1e-3)  # 30 time constants of 0.1 s
    r = simulate(m, t, {"P_ext": 10.0})
    x_end = np.array([r[f"x{k}"][-1] for k in range(5)])
    assert np.all(np.diff(x_end) > 0) and x_end[-1] < 0
    # Tendons in tension: F_ins > 0 and P_ten_or > 0.
    assert r["F_ins"][-1] > 0 and r["P_ten_or"][-1] > 0


def test_force_elements_pull_part_ends_together():
    # P21 = P22 = P (part III alone) pulls masses 2 and 3 towards each other.
    m = Muscle()
    P = 5.0
    x = m.static_state([0, 0, 0, P, P, 0, 0])[:5]
    # Closed form: the balanced pair is internal to part III, so springs 0, 1, 3, 4 carry
    # nothing and spring 2 alone balances it: K2 (x2 - x3) = P, x3 = x4 = 0, x0 = x1 = x2.
    # Part III shortens: its length changes by x3 - x2 = -P / K2 < 0.
    K2 = PAPER.K[2]
    np.testing.assert_allclose(x, [P / K2, P / K2, P / K2, 0.0, 0.0], atol=1e-15)


def test_static_deflection_matches_series_springs():
    # Closed form of springs in series (see series_deflection), against a long simulation.
    m = Muscle()
    P = 30.0
    expected = series_deflection(PAPER.K, P)
    t = np.arange(0, 3.0, 1e-3)
    r = simulate(m, t, {"P_ext": P})
    got = np.array([r[f"x{k}"][-1] for k in range(5)])
    # Slowest pole is -10 1/s: after 3 s the transient is below exp(-30) = 1e-13.
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    np.testing.assert_allclose(m.static_state([P, 0, 0, 0, 0, 0, 0])[:5], expected, rtol=1e-12)
    # Whole-muscle compliance: x0 = -P * sum(1/K).
    assert got[0] == pytest.approx(-P * PAPER.compliance, rel=1e-9)


def test_balanced_internal_forces_give_zero_ground_force_at_rest():
    # Balanced element forces are internal: at rest the origin (ground) carries nothing.
    m = Muscle()
    t = np.arange(0, 3.0, 1e-3)
    r = simulate(m, t, {"P1": 5.0, "P2": 10.0, "P3": 5.0})
    scale = 10.0
    assert abs(r["P_ten_or"][-1]) < 1e-9 * scale
    assert abs(r["F_ins"][-1]) < 1e-9 * scale
    # ... and the net force of the six elements on the chain is zero at every instant.
    f = m.nodal_force_matrix @ r.u
    assert np.max(np.abs(f.sum(axis=0))) < 1e-12


def test_reduced_input_sets_match_full_model():
    # balanced P_j on both forces of a part equals the full model with P_j1 = P_j2 = P_j.
    m = Muscle()
    t = np.arange(0, 0.05, 1e-4)
    rng = np.random.default_rng(3)
    p = rng.normal(size=(3, t.size))
    full = simulate(
        m,
        t,
        {"P11": p[0], "P12": p[0], "P21": p[1], "P22": p[1], "P31": p[2], "P32": p[2]},
        hold="foh",  # forced_response interpolates linearly between samples
    )
    Ub = np.vstack([np.zeros(t.size), p])
    red = control.forced_response(m.balanced_ss, t, Ub)
    np.testing.assert_allclose(red.y, full.y, rtol=1e-9, atol=1e-12 * np.abs(full.y).max())


def test_nodal_system_matches_full_model():
    m = Muscle()
    t = np.arange(0, 0.05, 1e-4)
    rng = np.random.default_rng(4)
    U = rng.normal(size=(7, t.size))
    full = control.forced_response(m.ss, t, U)
    f = m.nodal_force_matrix @ U
    nodal = control.forced_response(m.nodal_ss, t, np.vstack([U[0], f]))
    np.testing.assert_allclose(nodal.y, full.y, rtol=1e-9, atol=1e-12 * np.abs(full.y).max())


def test_poles_are_eigenvalues_and_stable():
    m = Muscle()
    assert m.poles.shape == (10,)
    assert np.all(m.poles.real < 0)
    # docs/numerics.rst: eigenvalues from about -6.2e7 to -10 1/s.
    assert m.poles.real.min() == pytest.approx(-6.2e7, rel=0.01)
    assert m.poles.real.max() == pytest.approx(-10.0, rel=0.01)


def test_muscle_rejects_wrong_type():
    with pytest.raises(TypeError, match="params"):
        Muscle({"K": [1] * 5})


def test_static_state_rejects_bad_input():
    with pytest.raises(ParameterError, match=r"u must have shape \(7,\)"):
        Muscle().static_state([1.0, 2.0])

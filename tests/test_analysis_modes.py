"""Modes, static gains, frequency and step responses of the muscle (myochain.analysis)."""

from __future__ import annotations

import control
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import scipy.linalg

from myochain import Muscle, MuscleParameters, SignalNameError, simulate
from myochain.analysis import (
    dc_gain,
    frequency_response,
    modes,
    parse_pairs,
    step_analysis,
)

PAPER = MuscleParameters.paper()
# Light damping: several modes become underdamped (complex pairs).
UNDERDAMPED = PAPER.replace(L=PAPER.L / 1000.0)


def pencil_poles(muscle: Muscle) -> np.ndarray:
    """Independent route: generalised eigenvalues of the pencil of eq. 6 without M^-1."""
    K, L, M = muscle.stiffness_matrix, muscle.damping_matrix, muscle.mass_matrix
    n = K.shape[0]
    Z, I = np.zeros((n, n)), np.eye(n)
    ev = scipy.linalg.eigvals(np.block([[Z, I], [-K, -L]]), np.block([[I, Z], [Z, M]]))
    return ev[np.lexsort((ev.imag, ev.real))]


@pytest.mark.parametrize("params", [PAPER, UNDERDAMPED], ids=["paper", "underdamped"])
def test_poles_match_generalised_eigenvalues(params):
    muscle = Muscle(params)
    ma = modes(muscle)
    ref = pencil_poles(muscle)
    # Each pole within 1e-9 of its modulus (the slow cluster at -10 is resolved to 1e-9).
    for s in ref:
        assert np.min(np.abs(ma.poles - s)) <= 1e-9 * abs(s)
    # wn and zeta by their meaning: each pole is a root of s^2 + 2 zeta wn s + wn^2 (a real
    # pole has zeta = 1, wn = |s|); residual relative to |s|^2 at rounding (1e-12)
    s = ma.poles
    assert np.all(np.abs(s**2 + 2 * ma.zeta * ma.wn * s + ma.wn**2) <= 1e-12 * np.abs(s) ** 2)
    assert np.all(ma.zeta[s.imag == 0] == 1.0)


def test_underdamped_wn_and_zeta_follow_the_closed_form():
    """Reference: with L = K / 10^4 (proportional damping) every mode of undamped
    frequency w (K phi = w^2 M phi) obeys s^2 + 1e-4 w^2 s + w^2 = 0, so an oscillating
    mode has wn = w and zeta = 5e-5 w exactly; tolerance 1e-9 (the eigen-solvers)."""
    muscle = Muscle(UNDERDAMPED)
    ma = modes(muscle)
    w = np.sqrt(scipy.linalg.eigh(muscle.stiffness_matrix, muscle.mass_matrix, eigvals_only=True))
    osc = w[5e-5 * w < 1.0]  # modes with zeta < 1
    assert osc.size >= 3
    got = ma.poles.imag > 0
    np.testing.assert_allclose(np.sort(ma.wn[got]), np.sort(osc), rtol=1e-9)
    np.testing.assert_allclose(np.sort(ma.zeta[got]), np.sort(5e-5 * osc), rtol=1e-9)


def test_paper_poles_follow_proportional_damping_closed_form():
    muscle = Muscle()
    ma = modes(muscle)
    assert np.all(ma.poles.imag == 0) and np.all(ma.zeta == 1.0)
    # Closed form: every part has K/L = 10 1/s, so Lmat = Kmat/10 and each undamped mode
    # w^2 (Kmat phi = w^2 M phi) gives s^2 + (w^2/10) s + w^2 = 0.
    w2 = scipy.linalg.eigh(muscle.stiffness_matrix, muscle.mass_matrix, eigvals_only=True)
    disc = np.sqrt(w2**2 / 100 - 4 * w2)
    # The slow roots lie at -10 - 1000/w^2 - ...: compute them without cancellation.
    slow = -2 * w2 / (w2 / 10 + disc)
    ref = np.sort(np.concatenate([(-w2 / 10 - disc) / 2, slow]))
    np.testing.assert_allclose(np.sort(ma.poles.real), ref, rtol=1e-9)
    # Five slow poles within 0.1 of -K/L = -10 1/s; four of them within 0.015.
    near = np.abs(ma.poles.real + 10.0)
    assert np.sum(near < 0.1) == 5 and np.sum(near < 0.015) == 4


def test_underdamped_set_has_complex_modes():
    ma = modes(Muscle(UNDERDAMPED))
    complex_ = ma.poles[np.abs(ma.poles.imag) > 0]
    assert complex_.size >= 4
    assert np.all(
        (ma.zeta[np.abs(ma.poles.imag) > 0] > 0) & (ma.zeta[np.abs(ma.poles.imag) > 0] < 1)
    )
    df = ma.to_pandas()
    assert list(df.columns) == ["real [1/s]", "imag [1/s]", "wn [rad/s]", "zeta", "tau [s]"]


@pytest.mark.parametrize("params", [PAPER, UNDERDAMPED], ids=["paper", "underdamped"])
def test_dc_gain_is_minus_total_compliance(params):
    g = dc_gain(Muscle(params), "x0:P_ext,x4:P_ext,P_ten_or:P_ext")
    # Closed form: springs in series, x0 = -sum(1/K_i) P_ext; x4 = -P_ext/K4; all of P_ext
    # reaches the origin tendon at rest.
    assert g["x0/P_ext"] == pytest.approx(-np.sum(1.0 / params.K), rel=1e-12)
    assert g["x4:P_ext"] == pytest.approx(-1.0 / params.K[4], rel=1e-12)
    assert g["P_ten_or/P_ext"] == pytest.approx(1.0, rel=1e-12)
    assert g.to_pandas()["unit"].tolist() == ["m/N", "m/N", "N/N"]


def test_high_frequency_asymptote_of_insertion_compliance():
    m0 = PAPER.m[0]
    w = np.array([1e12, 1e13])
    G = frequency_response(Muscle(), "x0:P_ext", w)["x0/P_ext"]
    # Closed form: G(s) -> -1/(m0 s^2); the next term is relative L0/(m0 w) = 6e7/w.
    np.testing.assert_allclose(G, -1.0 / (m0 * (1j * w) ** 2), rtol=1e-4)


def test_frequency_response_matches_python_control():
    muscle = Muscle()
    w = np.logspace(0, 8, 9)
    fr = frequency_response(muscle, "x0:P_ext,x2:P21,F_or:P32", w)
    # Second route: python-control's own evaluation of the named StateSpace.
    ref = muscle.ss(1j * w)  # (19, 7, F)
    for k, (out, inp) in enumerate([("x0", "P_ext"), ("x2", "P21"), ("F_or", "P32")]):
        r = ref[muscle.output_index(out), muscle.input_index(inp)]
        np.testing.assert_allclose(fr.response[k], r, rtol=1e-8)
    assert fr.to_pandas().shape == (9, 7)


def test_step_response_matches_exact_simulation():
    muscle = Muscle()
    dt = 1e-4
    t = np.arange(2001) * dt
    st = step_analysis(muscle, "x0:P_ext,P_ten_or:P_ext", t)
    # Second route: the zero-order-hold simulation is exact for a unit step on the grid.
    sim = simulate(muscle, t, {"P_ext": 1.0})
    for k, name in enumerate(["x0", "P_ten_or"]):
        ref = sim[name]
        assert np.max(np.abs(st.y[k] - ref)) <= 1e-9 * np.max(np.abs(ref))
    g = dc_gain(muscle, "x0:P_ext")["x0/P_ext"]
    assert st.metrics[0]["SteadyStateValue"] == pytest.approx(g, rel=1e-12)
    # Slowest pole -10 1/s: first-order rise 10-90 % is ln(9)/10 s within 15 %.
    assert st.metrics[0]["RiseTime"] == pytest.approx(np.log(9) / 10, rel=0.15)


def test_plots_return_control_plots():
    muscle = Muscle()
    for cp, shape in (
        (modes(muscle).plot(), (1, 1)),
        (frequency_response(muscle, "x0:P_ext", np.logspace(0, 9, 50)).plot(), (2, 1)),
        (step_analysis(muscle, "x0:P_ext,x4:P11,F_ins:P_ext").plot(), (2, 2)),
        (dc_gain(muscle).plot(), (1, 1)),
    ):
        assert isinstance(cp, control.ControlPlot)
        assert isinstance(cp.figure, matplotlib.figure.Figure)
        assert cp.axes.shape == shape
        assert cp.axes[0, 0].get_xlabel() or cp.axes[-1, 0].get_xlabel()
        plt.close(cp.figure)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("x9:P_ext", "unknown output 'x9'"),
        ("x0:P9", "unknown input 'P9'"),
        ("x0-P_ext", "output:input"),
        ("", "at least one"),
        ([("x0",)], "tuple"),
    ],
)
def test_bad_pairs(spec, match):
    with pytest.raises(SignalNameError, match=match):
        parse_pairs(spec)


def test_bad_muscle_and_omega():
    with pytest.raises(TypeError, match="muscle must be a Muscle"):
        dc_gain("muscle")
    with pytest.raises(ValueError, match="omega"):
        frequency_response(Muscle(), "x0:P_ext", [-1.0])
    with pytest.raises(ValueError, match="omega"):
        frequency_response(Muscle(), "x0:P_ext", [np.nan])

"""Algebra of eqs. 5 and 7: nodal forces, balanced least squares, rank of eq. 7, closures.

References: the forces the simulation was driven with (figure C) and closed forms.
"""

import numpy as np
import pytest
from _forces_cases import exact_recording, figure_c_fine, true_forces

from myochain import Muscle, MuscleParameters, figure_c, figure_c_inputs, simulate
from myochain.forces import invert, least_imbalance, unbalanced_rank
from myochain.forces.closures import emg_closure
from myochain.forces.nodal import UNBALANCED_MAP, line1_transfer


@pytest.fixture(scope="module")
def fine():
    return figure_c_fine()


@pytest.mark.parametrize("model", ["balanced", "unbalanced"])
def test_exact_derivatives_recover_nodal_forces(fine, model):
    # reference: the nodal forces the simulation was driven with; tolerance 1e-6 relative
    res = invert(Muscle(), exact_recording(fine, step=10), model, kernel_residual=False)
    truth = true_forces(fine, step=10)
    for n in ("f1", "f2", "f3", "f4"):
        scale = np.abs(truth[n]).max()
        assert np.abs(res[n] - truth[n]).max() <= 1e-6 * scale, n


def test_balanced_model_reproduces_figure_c_element_forces(fine):
    # figure C: P1 = P3 = 5 N, P2 = 10 N while active (docs/conventions.rst)
    res = invert(Muscle(), exact_recording(fine, step=10), "balanced")
    truth = true_forces(fine, step=10)
    for name, ref in (("P1", "P11"), ("P2", "P21"), ("P3", "P31")):
        assert np.abs(res[name] - truth[ref]).max() <= 1e-6 * 10.0, name
    assert res.balance.balanced
    assert res.balance.method == "pointwise"


def test_rank_four_and_null_direction():
    diag = unbalanced_rank(Muscle())
    assert diag.rank == 4
    expected = np.array([0, 1, 1, 1, 0]) / np.sqrt(3)  # closed form, docs/model.rst
    assert np.allclose(diag.null_direction, expected, atol=1e-9)
    assert diag.names == ("P11", "P12", "P2", "P31", "P32")


@pytest.mark.parametrize("omega", [0.0, 3.0, 100.0, 5e3])
def test_line1_kernels_sum_to_zero_along_null_direction(omega):
    # k_P12 + k_P2 + k_P31 = 0 (docs/model.rst); relative to the largest kernel
    k = line1_transfer(Muscle(), 1j * omega)
    assert abs(k[1] + k[2] + k[3]) <= 1e-9 * np.abs(k).max()


def test_null_direction_leaves_the_motion_unchanged():
    # independent route: simulate with (P12, P2, P31) += 3 N and compare every output
    base = figure_c(dt=1e-4, t_end=0.2)
    t = base.t
    inputs = dict(figure_c_inputs())
    shifted = {k: inputs[k] for k in ("P_ext", "P11", "P32")}
    shifted["P12"] = lambda tt: inputs["P12"](tt) + 3.0
    shifted["P2"] = lambda tt: inputs["P21"](tt) + 3.0
    shifted["P31"] = lambda tt: inputs["P31"](tt) + 3.0
    moved = simulate(Muscle(), t, shifted)
    for i in range(15):  # x, v, a: identical up to rounding (1e-9 of each signal's size)
        scale = np.abs(base.y[i]).max()
        assert np.abs(moved.y[i] - base.y[i]).max() <= 1e-9 * scale, i


def test_least_imbalance_returns_balanced_solution(fine):
    truth = true_forces(fine, step=50)
    f = np.vstack([truth[n] for n in ("f1", "f2", "f3", "f4")])
    el = least_imbalance(f)
    # balanced data: P11 = P12 = P1, P2 = P21, P31 = P32 (exact up to rounding)
    for name, ref in (
        ("P11", "P11"),
        ("P12", "P12"),
        ("P2", "P21"),
        ("P31", "P31"),
        ("P32", "P32"),
    ):
        assert np.abs(el[name] - truth[ref]).max() <= 1e-12, name
    # and the element forces map back onto the nodal forces (eq. 7, lines 2-5)
    E = np.vstack([el[n] for n in ("P11", "P12", "P2", "P31", "P32")])
    assert np.abs(UNBALANCED_MAP @ E - f).max() <= 1e-12


def test_least_imbalance_minimises_the_imbalance():
    rng = np.random.default_rng(4)
    f = rng.normal(size=(4, 50))
    el = least_imbalance(f)
    cost = (el["P11"] - el["P12"]) ** 2 + (el["P31"] - el["P32"]) ** 2
    for delta in (-0.1, 0.1):  # moving along the null direction only increases it
        moved = (el["P11"] - el["P12"] - delta) ** 2 + (el["P31"] + delta - el["P32"]) ** 2
        assert np.all(moved > cost)


def test_emg_closure_recovers_p2_shape():
    # P2 proportional to the envelope, nodal forces from an unbalanced set: exact recovery
    t = np.linspace(0, 1, 200)
    env = 1 + np.sin(2 * np.pi * t) ** 2
    P2 = 7.0 * env
    P11, P32 = 3 + 0 * t, 5 - t
    # equal imbalances in parts II and IV, (P11 - P12) = (P31 - P32): the least-imbalance
    # P2 is then the true P2, and so is its EMG-shaped fit
    P12 = P11 + 0.5 * np.cos(t)
    P31 = P32 - 0.5 * np.cos(t)
    f = np.vstack([P11, P2 - P12, P31 - P2, -P32])
    el, scale = emg_closure(f, env)
    assert scale == pytest.approx(7.0, rel=1e-12)
    assert np.abs(el["P2"] - P2).max() <= 1e-12 * 7


def test_work_dependent_tables_with_one_set_equal_the_linear_model(fine):
    from myochain.identification.piecewise import PiecewiseMuscle

    rec = exact_recording(fine, step=10)
    pw = PiecewiseMuscle.from_parameters(MuscleParameters.paper())
    a = invert(pw, rec, "unbalanced")
    b = invert(Muscle(), rec, "unbalanced", kernel_residual=False)
    assert a.work.startswith("work-dependent")
    assert np.abs(a.nodal - b.nodal).max() <= 1e-9 * 10

"""Convolution kernels of eqs. 8-9 (myochain.analysis.kernels) and the clamped subsystem."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import scipy.linalg

from myochain import Muscle, MuscleParameters, ParameterError, SignalNameError
from myochain.analysis import (
    KERNEL_FORCES,
    ConvolutionKernels,
    KernelAccuracyWarning,
    clamped_system,
)

PAPER = MuscleParameters.paper()
UNDERDAMPED = PAPER.replace(L=PAPER.L / 1000.0)
IDX = [1, 2, 3, 4, 6, 7, 8, 9]  # masses 1..4 in the full state x0..x4, v0..v4
T_CHECK = np.concatenate([[0.0], np.logspace(-9, 0, 400)])


def reference(muscle: Muscle):
    """Independent state-space pieces cut from the full A of eq. 6 (no myochain.analysis)."""
    p = muscle.params
    Ac = muscle.A[np.ix_(IDX, IDX)]
    e_v1 = np.zeros(8)
    e_v1[4] = 1.0
    c1 = np.zeros(8)
    c1[0], c1[4] = p.K[0], p.L[0]  # L0 v1 + K0 x1
    # Force (L0 s + K0) X0 on mass 1: for t > 0 the kernel of (L0 s + K0)^2 G11 minus its
    # direct term is c1 expm(A t) (K0 + L0 A) e_v1 / m1 (differentiate the impulse response).
    b_x0 = (p.K[0] * e_v1 + p.L[0] * Ac @ e_v1) / p.m[1]
    B_nodal = np.zeros((8, 4))
    B_nodal[4:] = np.diag(1.0 / p.m[1:])
    return Ac, c1, b_x0, B_nodal


def ss_kernel(A, b, c, t):
    return np.array([c @ scipy.linalg.expm(A * tk) @ b for tk in t])


def sup_rel(a, ref):
    return np.max(np.abs(a - ref)) / np.max(np.abs(ref))


# nodal force produced by each force (docs/conventions.rst and docs/model.rst)
NODAL = {
    "P11": [1, 0, 0, 0],
    "P12": [0, -1, 0, 0],
    "P21": [0, 1, 0, 0],
    "P22": [0, 0, -1, 0],
    "P31": [0, 0, 1, 0],
    "P32": [0, 0, 0, -1],
    "P2": [0, 1, -1, 0],
    "P1": [1, -1, 0, 0],
    "P3": [0, 0, 1, -1],
    "f1": [1, 0, 0, 0],
    "f2": [0, 1, 0, 0],
    "f3": [0, 0, 1, 0],
    "f4": [0, 0, 0, 1],
}


@pytest.mark.parametrize("params", [PAPER, UNDERDAMPED], ids=["paper", "underdamped"])
def test_kernels_match_state_space(params):
    muscle = Muscle(params)
    kern = ConvolutionKernels.from_muscle(muscle)
    Ac, c1, b_x0, Bn = reference(muscle)
    np.testing.assert_allclose(
        np.sort_complex(kern.poles), np.sort_complex(np.linalg.eigvals(Ac)), rtol=1e-10
    )
    ref = ss_kernel(Ac, b_x0, c1, T_CHECK)
    # Acceptance: sup-norm relative error <= 1e-9 over [0, 1] s, log-spaced from 1e-9 s.
    assert sup_rel(kern("x0", T_CHECK), ref) <= 1e-9
    assert set(KERNEL_FORCES) == set(NODAL)
    for name, col in NODAL.items():
        ref = ss_kernel(Ac, Bn @ np.array(col, float), -c1, T_CHECK)
        assert sup_rel(kern(name, T_CHECK), ref) <= 1e-9, name
        assert kern.methods[name] == "modal"
    # Residue form evaluated by hand (eq. 9: sum_i D_ij exp(s_i t)) is real.
    k = np.exp(np.outer(T_CHECK, kern.poles)) @ kern.D["P2"]
    assert np.max(np.abs(k.imag)) <= 1e-12 * np.max(np.abs(k.real))


def test_coefficients_A_closed_form():
    kern = ConvolutionKernels.from_muscle(Muscle())
    K0, L0, m0, m1 = PAPER.K[0], PAPER.L[0], PAPER.m[0], PAPER.m[1]
    # docs/guides/analysis.rst: A2 = -m0, A1 = -L0, A0 = L0^2/m1 - K0.
    np.testing.assert_allclose(kern.A, [L0**2 / m1 - K0, -L0, -m0], rtol=1e-14)


@pytest.mark.parametrize("params", [PAPER, UNDERDAMPED], ids=["paper", "underdamped"])
def test_residue_form_matches_clamped_transfer(params):
    """Eqs. 8-9 in the Laplace domain against the clamped StateSpace (inputs x0, v0, a0)."""
    muscle = Muscle(params)
    kern = ConvolutionKernels.from_muscle(muscle)
    sys = clamped_system(muscle)
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    row = sys.output_labels.index("P_ext")
    A0, A1, A2 = kern.A
    names = ("P11", "P12", "P21", "P22", "P31", "P32")
    ref, res = [], []
    for s in 1j * np.array([0.0, 1.0, 30.0, 1e3, 1e5, 1e7]):
        G = C[row] @ np.linalg.solve(s * np.eye(8) - A, B) + D[row]
        # P_p(s)/X0(s): inputs x0, v0 = s x0, a0 = s^2 x0. P_ext = P_p - P_a, so
        # P_a/P_j = -G_j for the element forces.
        ref.append([G[0] + s * G[1] + s * s * G[2], *(-G[3:])])
        res.append(
            [A2 * s * s + A1 * s + A0 + np.sum(kern.B / (s - kern.poles))]
            + [np.sum(kern.D[n] / (s - kern.poles)) for n in names]
        )
    ref, res = np.array(ref), np.array(res)
    # Relative to the largest value of each transfer over the frequencies (sup norm).
    err = np.max(np.abs(res - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err <= 1e-9), dict(zip(("x0", *names), err, strict=True))
    # P_p/X0 at high frequency: the improper part -m0 s^2 - L0 s dominates.
    assert abs(ref[-1, 0] / (A2 * (1e7j) ** 2 + A1 * 1e7j + A0) - 1) < 1e-2


def test_clamped_system_is_named_and_static_force_is_series_stiffness():
    sys = clamped_system(Muscle())
    assert sys.nstates == 8 and sys.state_labels[0] == "x1"
    assert sys.input_labels[:3] == ["x0", "v0", "a0"]
    A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    row = sys.output_labels.index("P_ext")
    g = -C[row] @ np.linalg.solve(A, B[:, 0]) + D[row, 0]
    # Closed form: holding x0 needs P_ext = -x0 / sum(1/K_i).
    assert g == pytest.approx(-1.0 / np.sum(1.0 / PAPER.K), rel=1e-12)


@pytest.mark.parametrize("params", [PAPER, UNDERDAMPED], ids=["paper", "underdamped"])
def test_unbalanced_kernels_sum_to_zero(params):
    kern = ConvolutionKernels.from_muscle(Muscle(params))
    # docs/model.rst: (P12, P2, P31) += delta leaves every nodal force unchanged.
    total = kern.D["P12"] + kern.D["P2"] + kern.D["P31"]
    scale = max(np.max(np.abs(kern.D[n])) for n in ("P12", "P2", "P31"))
    assert np.max(np.abs(total)) <= 1e-12 * scale
    k = kern("P12", T_CHECK) + kern("P2", T_CHECK) + kern("P31", T_CHECK)
    assert np.max(np.abs(k)) <= 1e-12 * np.max(np.abs(kern("P2", T_CHECK)))


def test_kernel_is_causal_and_callable():
    kern = ConvolutionKernels.from_muscle(Muscle())
    k = kern["P11"]
    assert k(-1.0) == 0.0
    assert k(np.array([[0.0, 1e-3]])).shape == (1, 2)
    np.testing.assert_allclose(k(1e-3), k.state_space(1e-3), rtol=1e-9)


def test_state_space_fallback_warns():
    with pytest.warns(KernelAccuracyWarning, match="state space"):
        kern = ConvolutionKernels.from_muscle(Muscle(), cond_limit=1.0)
    assert set(kern.methods.values()) == {"state-space"}
    Ac, c1, b_x0, _ = reference(Muscle())
    t = np.logspace(-8, -1, 20)
    assert sup_rel(kern("x0", t), ss_kernel(Ac, b_x0, c1, t)) <= 1e-10


def test_json_table_and_pandas(tmp_path):
    kern = ConvolutionKernels.from_muscle(Muscle())
    path = tmp_path / "k.json"
    kern.to_json(str(path))
    data = json.loads(path.read_text())
    assert len(data["s"]) == 8 and data["s"][0] == [kern.poles[0].real, kern.poles[0].imag]
    assert data["A"] == list(kern.A)
    assert set(data["D"]) >= {"P11", "P12", "P2", "P31", "P32", "P21", "P22"}
    assert data["B"][1] == [kern.B[1].real, kern.B[1].imag]
    text = kern.table()
    # Title, the note that s_i are not the poles, A, condition; header; 8 rows; evaluation.
    assert "A0 =" in text and "D_i,P2" in text and len(text.splitlines()) == 4 + 1 + 8 + 1
    assert kern.to_pandas().shape == (8, 2 + len(KERNEL_FORCES))
    cp = kern.plot()
    assert cp.axes[0, 0].get_xlabel() == "Time [s]"
    assert len(cp.lines[0, 0]) == 6  # x0 and the five unbalanced forces
    plt.close(cp.figure)


def test_bad_kernel_requests():
    kern = ConvolutionKernels.from_muscle(Muscle())
    with pytest.raises(SignalNameError, match="no kernel for 'P4'"):
        kern.kernel("P4")
    with pytest.raises(SignalNameError, match="no kernel"):
        kern.table(["P_ext"])
    with pytest.raises(ParameterError, match="finite"):
        kern("P11", [0.0, np.inf])
    with pytest.raises(ParameterError, match="rtol"):
        ConvolutionKernels.from_muscle(Muscle(), rtol=0.0)
    with pytest.raises(TypeError, match="muscle must be a Muscle, MuscleParameters"):
        ConvolutionKernels.from_muscle(PAPER.K)

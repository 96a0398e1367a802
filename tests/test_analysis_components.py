"""Passive and active components P_p, P_a of eqs. 8-9 from sampled signals."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from myochain import (
    Muscle,
    MuscleParameters,
    ParameterError,
    SignalNameError,
    TimeGridError,
    simulate,
)
from myochain.analysis import ConvolutionKernels, active_component, passive_component

PAPER = MuscleParameters.paper()
UNDERDAMPED = PAPER.replace(L=PAPER.L / 1000.0)


def ramp(t, t_on, rise, amplitude):
    """C2 smooth step (defined here, independently of myochain.analysis.protocols)."""
    s = np.clip((t - t_on) / rise, 0.0, 1.0)
    return amplitude * (s * s * (3.0 - 2.0 * s)) ** 2


def protocol(t):
    return {
        "P_ext": ramp(t, 0.01, 0.05, 30.0),
        "P11": ramp(t, 0.02, 0.08, 5.0),
        "P12": ramp(t, 0.02, 0.08, 4.0),
        "P2": ramp(t, 0.03, 0.08, 10.0),
        "P31": ramp(t, 0.015, 0.05, 5.0),
        "P32": ramp(t, 0.04, 0.08, 6.0),
    }


@pytest.mark.parametrize("params", [PAPER, UNDERDAMPED], ids=["paper", "underdamped"])
def test_active_equals_passive_minus_external_on_simulated_record(params):
    """Eq. 7, line 1, on a record simulated by myochain.simulate (the full 10-state model)."""
    muscle = Muscle(params)
    t = np.arange(100_001) * 1e-6  # 0.1 s at 1 MHz
    inputs = protocol(t)
    rec = simulate(muscle, t, inputs, hold="foh")
    Pp = passive_component(muscle, t, rec["x0"], rec["v0"], rec["a0"])
    forces = {k: v for k, v in inputs.items() if k != "P_ext"}
    Pa = active_component(muscle, t, forces, hold="foh")
    # Acceptance: relative 1e-8 (the simulation is exact for the foh forces; the Hermite
    # hold of the tendon force leaves an error of about 1e-9 here).
    assert np.max(np.abs(Pa - (Pp - rec["P_ext"]))) <= 1e-8 * np.max(np.abs(Pa))
    assert np.max(np.abs(Pa)) > 1.0


def test_passive_component_exact_for_polynomial_motion():
    """x0 = c t^3 makes K0 x0 + L0 v0 a cubic, its own Hermite interpolant: P_p is exact."""
    muscle = Muscle()
    p = muscle.params
    c = 0.5  # m/s^3
    t = np.arange(801) * 2.5e-4
    Pp = passive_component(muscle, t, c * t**3, 3 * c * t**2, 6 * c * t)
    # Reference: the clamped masses 1..4 driven by x0 (cut from the full A of eq. 6) with
    # x0, v0, a0 and a constant jerk appended as states; one expm per output time.
    idx = [1, 2, 3, 4, 6, 7, 8, 9]
    M = np.zeros((12, 12))
    M[:8, :8] = muscle.A[np.ix_(idx, idx)]
    M[4, 8], M[4, 9] = p.K[0] / p.m[1], p.L[0] / p.m[1]  # force K0 x0 + L0 v0 on mass 1
    M[8, 9] = M[9, 10] = M[10, 11] = 1.0
    z0 = np.zeros(12)
    z0[11] = 6 * c
    ref = []
    for tk in t[::40]:
        z = scipy.linalg.expm(M * tk) @ z0
        x1, v1, x0, v0, a0 = z[0], z[4], z[8], z[9], z[10]
        ref.append(-(p.m[0] * a0 + p.L[0] * (v0 - v1) + p.K[0] * (x0 - x1)))  # eq. 6, line 1
    ref = np.array(ref)
    assert np.max(np.abs(Pp[::40] - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_active_component_forms_agree():
    muscle = Muscle()
    kern = ConvolutionKernels.from_muscle(muscle)
    t = np.arange(2001) * 1e-4
    rng = np.random.default_rng(3)
    P = {n: rng.normal(size=t.size) for n in ("P11", "P12", "P2", "P31", "P32")}
    Pa = active_component(kern, t, P)
    # Same forces given as the six element forces and as nodal forces (docs/model.rst).
    six = {
        "P11": P["P11"],
        "P12": P["P12"],
        "P21": P["P2"],
        "P22": P["P2"],
        "P31": P["P31"],
        "P32": P["P32"],
    }
    nodal = {"f1": P["P11"], "f2": P["P2"] - P["P12"], "f3": P["P31"] - P["P2"], "f4": -P["P32"]}
    scale = np.max(np.abs(Pa))
    assert np.max(np.abs(active_component(kern, t, six) - Pa)) <= 1e-12 * scale
    assert np.max(np.abs(active_component(kern, t, nodal) - Pa)) <= 1e-12 * scale
    # The rank-deficient direction (P12, P2, P31) += delta changes nothing (section 5).
    d = rng.normal(size=t.size)
    shifted = {**P, "P12": P["P12"] + d, "P2": P["P2"] + d, "P31": P["P31"] + d}
    assert np.max(np.abs(active_component(kern, t, shifted) - Pa)) <= 1e-12 * scale


def test_active_component_zoh_exact_for_steps():
    muscle = Muscle()
    t = np.arange(5001) * 1e-5
    step = np.where(t >= 0.01, 5.0, 0.0)
    Pa = active_component(muscle, t, {"P2": step})
    # Second route: closed-form step response of masses 1..4 (cut from the full A of
    # eq. 6) with x0 held at 0; P_a = -(L0 v1 + K0 x1).
    p = muscle.params
    idx = [1, 2, 3, 4, 6, 7, 8, 9]
    A = muscle.A[np.ix_(idx, idx)]
    b = np.zeros(8)
    b[5], b[6] = 1 / p.m[2], -1 / p.m[3]  # P2 = P21 = P22 on masses 2 and 3
    k = np.searchsorted(t, 0.01)
    tau = t[k:] - t[k]
    # Closed form of a step response: A^-1 (expm(A tau) - I) b 5 N.
    ref = np.zeros(t.size)
    for j in range(k, t.size, 250):
        x = np.linalg.solve(A, (scipy.linalg.expm(A * tau[j - k]) - np.eye(8)) @ b) * 5.0
        ref[j] = -(p.L[0] * x[4] + p.K[0] * x[0])
    sel = np.arange(k, t.size, 250)
    assert np.max(np.abs(Pa[sel] - ref[sel])) <= 1e-9 * np.max(np.abs(ref))


def test_bad_inputs():
    muscle = Muscle()
    t = np.arange(100) * 1e-3
    z = np.zeros(100)
    bad = z.copy()
    bad[7] = np.nan
    with pytest.raises(ParameterError, match="x0 must be finite"):
        passive_component(muscle, t, bad, z, z)
    with pytest.raises(ParameterError, match="a0 must have 100 samples"):
        passive_component(muscle, t, z, z, z[:-1])
    with pytest.raises(ParameterError, match="hold"):
        passive_component(muscle, t, z, z, z, hold="cubic")
    with pytest.raises(TimeGridError):
        passive_component(muscle, t[::-1], z, z, z)
    with pytest.raises(TypeError, match="Muscle, MuscleParameters or ConvolutionKernels"):
        passive_component(PAPER.K, t, z, z, z)
    with pytest.raises(SignalNameError, match="P4"):
        active_component(muscle, t, {"P4": z})
    with pytest.raises(SignalNameError, match="P_ext is not an internal force"):
        active_component(muscle, t, {"P_ext": z})
    with pytest.raises(SignalNameError, match="not both"):
        active_component(muscle, t, {"f1": z, "P11": z})
    with pytest.raises(SignalNameError, match="set twice"):
        active_component(muscle, t, {"P2": z, "P21": z})
    with pytest.raises(ParameterError, match="finite"):
        active_component(muscle, t, {"P11": bad})
    with pytest.raises(ParameterError, match="finite"):
        active_component(muscle, t, {"f2": bad})
    with pytest.raises(SignalNameError, match="at least one"):
        active_component(muscle, t, {})

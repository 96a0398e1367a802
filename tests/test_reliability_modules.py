"""Property tests of the analysis, identification and force modules over random muscles.

References: the true parameters and forces used to simulate (identification and
inversion), and ``c expm(A t) b`` of a clamped subsystem built here from the model
matrices (kernels of eqs. 8-9, docs/guides/analysis.rst).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg
from _reliability_strategies import coefficients, muscles, seeds
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from myochain import Muscle, MuscleParameters, Recording, simulate
from myochain.analysis import ConvolutionKernels, KernelAccuracyWarning
from myochain.forces import invert
from myochain.identification import (
    IdentificationWarning,
    greybox_identify,
    paper_identify,
    simulate_protocol,
    stepwise_protocol,
)
from myochain.signals import ELEMENT_FORCES, INPUTS, STATES


# -- kernels of eqs. 8-9 -------------------------------------------------------------------
def reference_kernels(muscle: Muscle, t: np.ndarray) -> dict[str, np.ndarray]:
    """Kernels from the clamped subsystem (x0 = v0 = 0) taken straight from A, by expm.

    Active kernel of force j: impulse response of ``-(K0 x1 + L0 v1)`` to force j on masses
    1..4 (``-(L0 s + K0) G1k``). Passive kernel: strictly proper part of
    ``(L0 s + K0)^2 G11``, i.e. ``c2 expm(A8 t) e_v1 / m1`` with ``c2`` from two applications
    of ``(L0 s + K0)`` to ``x1``.
    """
    idx = [1, 2, 3, 4, 6, 7, 8, 9]
    A8 = muscle.A[np.ix_(idx, idx)]
    K0, L0 = muscle.params.K[0], muscle.params.L[0]
    m = muscle.params.m
    E = scipy.linalg.expm(A8[None] * t[:, None, None])
    c = np.zeros(8)
    c[0], c[4] = -K0, -L0
    out = {}
    for j, name in enumerate(INPUTS):
        if name in ELEMENT_FORCES:
            b = np.zeros(8)
            b[4:] = muscle.force_matrix[1:, j] / m[1:]
            out[name] = np.einsum("j,tjk,k->t", c, E, b)
    I8 = np.eye(8)
    c2 = L0 * (L0 * A8[4] + K0 * I8[4]) + K0 * (L0 * I8[4] + K0 * I8[0])
    out["x0"] = np.einsum("j,tjk,k->t", c2, E, I8[4] / m[1])
    return out


def _kernels(muscle: Muscle, **kwargs) -> tuple[ConvolutionKernels, list]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ks = ConvolutionKernels.from_muscle(muscle, **kwargs)
    return ks, [w for w in caught if issubclass(w.category, KernelAccuracyWarning)]


def _kernel_times(muscle: Muscle) -> np.ndarray:
    slow = 1.0 / np.min(np.abs(muscle.poles.real))
    return np.concatenate([[0.0], np.logspace(-10, np.log10(10 * slow), 120)])


#: Modal kernels are accepted at 1e-9 of their peak on the construction grid; off that
#: grid (up to 10 slowest time constants) they must still agree to 1e-7.
KERNEL_TOL = 1e-7


@settings(max_examples=40)
@given(muscle=muscles)
def test_kernels_match_expm_where_declared_modal(muscle: Muscle) -> None:
    ks, warned = _kernels(muscle)
    t = _kernel_times(muscle)
    ref = reference_kernels(muscle, t)
    methods = ks.methods
    for name, r in ref.items():
        got = ks(name, t)
        scale = np.max(np.abs(r))
        err = np.max(np.abs(got - r)) / scale
        # state-space fallbacks are expm themselves: tighter
        tol = KERNEL_TOL if methods[name] == "modal" else 1e-9
        assert err <= tol, f"{name} ({methods[name]}): {err:.3g} of its peak"
    fell_back = [n for n, m in methods.items() if m != "modal"]
    assert bool(warned) == bool(fell_back)
    # (an eigenvector matrix beyond cond_limit is exercised deterministically in
    # test_kernels_near_repeated_poles and test_kernel_fallback_engages_when_forced)


def test_passive_kernel_direct_terms() -> None:
    """A0 = L0^2/m1 - K0, A1 = -L0, A2 = -m0 (docs/guides/analysis.rst), paper's muscle."""
    p = MuscleParameters.paper()
    ks, _ = _kernels(Muscle(p))
    np.testing.assert_allclose(ks.A, [p.L[0] ** 2 / p.m[1] - p.K[0], -p.L[0], -p.m[0]], rtol=1e-14)


def _clustered_muscle(eps: float) -> Muscle:
    """Every part with K/L = 10 1/s and nearly massless inner nodes: the eight clamped poles
    cluster ever closer to -10 as the masses shrink (nearly repeated poles)."""
    K = np.array([31000.0, 5000.0, 1500.0, 5000.0, 31000.0])
    return Muscle(MuscleParameters(K=K, L=K / 10.0, m=[5e-5, eps, eps, eps, 1.1e-4]))


@pytest.mark.parametrize(
    ("eps", "cond_limit", "expected"),
    [
        # eigenvector condition 44: every modal kernel passes its check
        (1e-6, 1e10, {"modal"}),
        # condition 6e2-3.9e3 and 1.4e4-3.6e4 (two machines), below the default limit, but
        # some modal kernels lose
        # digits: those (only those) fall back after failing their check against expm
        (1e-9, 1e10, {"modal", "state-space"}),
        (1e-12, 1e10, {"modal", "state-space"}),
        # the same muscle with a limit at half its condition: no modal kernel at all (the
        # condition of nearly repeated eigenvectors depends on the LAPACK build: 3.9e3 and
        # 6.1e2 measured on two machines, so the limit is taken from the muscle's own)
        (1e-9, None, {"state-space"}),
    ],
)
def test_kernels_near_repeated_poles(eps: float, cond_limit: float | None, expected: set) -> None:
    """Nearly repeated poles: whatever method is declared, the values match expm; a failed
    check or an eigenvector matrix beyond ``cond_limit`` engages the state-space fallback,
    with a warning."""
    muscle = _clustered_muscle(eps)
    if cond_limit is None:
        cond_limit = 0.5 * _kernels(muscle)[0].eigenvector_condition
    ks, warned = _kernels(muscle, cond_limit=cond_limit)
    t = _kernel_times(muscle)
    ref = reference_kernels(muscle, t)
    for name, r in ref.items():
        err = np.max(np.abs(ks(name, t) - r)) / np.max(np.abs(r))
        assert err <= KERNEL_TOL, f"{name} ({ks.methods[name]}): {err:.3g}"
    assert set(ks.methods.values()) == expected
    assert bool(warned) == ("state-space" in expected)
    assert (ks.eigenvector_condition > cond_limit) == (expected == {"state-space"})


@settings(max_examples=10)
@given(muscle=muscles)
def test_kernel_fallback_engages_when_forced(muscle: Muscle) -> None:
    """cond_limit = 1 (no eigenvector matrix is that well conditioned unless orthogonal):
    every kernel falls back to the state space, warns, and still matches expm."""
    ks, warned = _kernels(muscle, cond_limit=1.0)
    assume(ks.eigenvector_condition > 1.0 + 1e-12)
    assert warned and set(ks.methods.values()) == {"state-space"}
    t = _kernel_times(muscle)[::4]
    for name, r in reference_kernels(muscle, t).items():
        assert np.max(np.abs(ks(name, t) - r)) <= 1e-9 * np.max(np.abs(r))


# -- identification ------------------------------------------------------------------------
@st.composite
def identifiable_muscles(draw: st.DrawFn) -> Muscle:
    """Random muscles, each coefficient over two decades, slowest mode faster than 0.075 s
    (so that a stepwise protocol of 1.5 s steps reaches its steady states: the transient
    left at the end of a step is below e^-20 = 2e-9 of the step)."""
    p = MuscleParameters(
        K=draw(coefficients((3.0, 5.0))),
        L=draw(coefficients((1.0, 3.0))),
        m=draw(coefficients((-4.0, -2.0))),
    )
    muscle = Muscle(p)
    assume(1.0 / np.min(np.abs(muscle.poles.real)) < 0.075)
    return muscle


PROTOCOL = stepwise_protocol((5.0, 15.0, 30.0), step_duration=1.5, rate=1000.0)


@settings(max_examples=15)
@given(muscle=identifiable_muscles())
def test_paper_method_recovers_parameters_noise_free(muscle: Muscle) -> None:
    """Eqs. 3-4 are exact on noise-free steady states and exact derivatives.

    Reference: the true parameters; tolerance 1e-6. The transients have decayed to below
    e^-20 by the end of each 1.5 s step, and eq. 4 amplifies what is left about tenfold in L
    (a muscle with a 0.0995 s slowest mode, e^-15.1 = 2.8e-7 left, gave an L4 error of
    2.5e-6): 2e-8 expected, well inside 1e-6."""
    rec = simulate_protocol(muscle, PROTOCOL, noise_sd=0.0, derivatives=True)
    result = paper_identify(rec, muscle.params)
    np.testing.assert_allclose(result.params.K, muscle.params.K, rtol=1e-6)
    np.testing.assert_allclose(result.params.L, muscle.params.L, rtol=1e-6)


@settings(max_examples=5)
@given(muscle=identifiable_muscles())
def test_greybox_recovers_parameters_noise_free(muscle: Muscle) -> None:
    """Output-error fit on noise-free markers (default start: the paper's method).

    Reference: the true parameters, to 1e-6."""
    rec = simulate_protocol(muscle, PROTOCOL, noise_sd=0.0)
    result = greybox_identify(rec, muscle.params)
    np.testing.assert_allclose(result.params.K, muscle.params.K, rtol=1e-6)
    np.testing.assert_allclose(result.params.L, muscle.params.L, rtol=1e-6)


@pytest.mark.slow
def test_greybox_quick_start_never_returns_a_wrong_fit_silently() -> None:
    """Reference: the true parameters (noise-free data, so an exact fit recovers them to
    rounding; 1e-3 leaves room for the optimiser's stopping rule). The fit either recovers
    them to 1e-3 without a warning, or warns and says in its verdict that the numbers are
    not to be trusted: a wrong fit with verdict "ok" and no warning fails."""
    p = MuscleParameters(
        K=[
            40738.57629496691,
            41293.48903019315,
            10731.2700044123,
            3729.089099923998,
            1281.9214212169577,
        ],
        L=[
            58.44370791008395,
            65.60643071707601,
            12.318288969547641,
            12.517437206742985,
            996.2130582791056,
        ],
        m=[
            0.00201715013287067,
            0.0002944559967230074,
            0.000741131213570824,
            0.00887917031643186,
            0.006242452066053806,
        ],
    )
    muscle = Muscle(p)
    rec = simulate_protocol(
        muscle, stepwise_protocol(step_duration=11.7, rate=1000.0), noise_sd=0.0, derivatives=True
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = greybox_identify(rec, p, start="quick")
    said = [w for w in caught if issubclass(w.category, IdentificationWarning)]
    err = max(np.max(np.abs(result.params.K / p.K - 1)), np.max(np.abs(result.params.L / p.L - 1)))
    if err > 1e-3:
        assert said and result.verdict != "ok", (err, result.verdict)
    else:
        assert not said, [str(w.message) for w in said]


# -- inversion -------------------------------------------------------------------------------
def _random_forces(seed: int, t: np.ndarray) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = t.size
    return {
        name: 5.0 * rng.random() + np.cumsum(rng.standard_normal(n)) / np.sqrt(n) for name in INPUTS
    }


@settings(max_examples=25)
@given(muscle=muscles, seed=seeds, model=st.sampled_from(["balanced", "unbalanced"]))
def test_invert_recovers_nodal_forces_noise_free(muscle: Muscle, seed: int, model: str) -> None:
    """Simulate with known forces, record exact x, v, a and P_ext, invert.

    Reference: the nodal forces of the forces used to simulate, f = N u
    (docs/model.rst); tolerance 1e-8 of their range (the inertial and spring terms cancel to
    about eps times the stiffness ratio)."""
    t = np.arange(400) * 1e-3
    forces = _random_forces(seed, t)
    sim = simulate(muscle, t, forces, hold="foh", initial_state="static")
    names = [*STATES, *(f"a{k}" for k in range(5)), "P_ext"]
    rec = Recording(t, {n: sim[n] for n in names})
    result = invert(muscle, rec, model)
    f_true = muscle.nodal_force_matrix @ sim.u
    for k in range(4):
        got = result.signals[f"f{k + 1}"]
        scale = np.max(np.abs(f_true)) + np.max(np.abs(sim.u[0]))
        assert np.max(np.abs(got - f_true[k])) <= 1e-8 * scale, f"f{k + 1}"
    if model == "balanced":
        # P1..P3 exist only if the forces balance; the least-squares ones reproduce f
        # through eq. 5: f1 = P1, f2 = P2 - P1, f3 = P3 - P2, f4 = -P3.
        P1, P2, P3 = (result.signals[n] for n in ("P1", "P2", "P3"))
        assert P1.shape == P2.shape == P3.shape == t.shape


def _smooth_forces(seed: int, t: np.ndarray) -> dict[str, np.ndarray]:
    """Random forces low-passed over 50 samples (what a smoother of markers can follow)."""
    rng = np.random.default_rng(seed)
    n = t.size
    kernel = np.ones(50) / 50
    return {
        name: 5.0 * rng.random()
        + np.convolve(np.cumsum(rng.standard_normal(n)) / np.sqrt(n), kernel, mode="same")
        for name in INPUTS
    }


@settings(max_examples=4)
@given(seed=seeds)
def test_invert_from_noise_free_markers_only(seed: int) -> None:
    """The whole chain: markers x0..x4 and P_ext only (no derivatives), so the velocities
    and accelerations come from the Kalman smoother. Reference: the nodal forces used to
    simulate; tolerance 2e-3 of each force's range (RMS; 1e-4 is typical)."""
    muscle = Muscle()
    t = np.arange(2000) * 1e-3
    sim = simulate(muscle, t, _smooth_forces(seed, t), hold="foh", initial_state="static")
    rec = Recording(t, {n: sim[n] for n in ["x0", "x1", "x2", "x3", "x4", "P_ext"]})
    result = invert(muscle, rec, "balanced")
    f_true = muscle.nodal_force_matrix @ sim.u
    for k in range(4):
        err = np.sqrt(np.mean((result.signals[f"f{k + 1}"] - f_true[k]) ** 2))
        assert err <= 2e-3 * np.ptp(f_true[k]), f"f{k + 1}: RMS error {err:.3g} N"


# -- frequency domain ----------------------------------------------------------------------
def _series_compliance(K: np.ndarray, force: str) -> np.ndarray:
    """Static x0..x4 per unit force, from the series-spring chain (docs/model.rst):
    spring k carries T_k = P_ext - (f1 + ... + f_k); x4 = -T4/K4, x_k = x_(k+1) - T_k/K_k."""
    T = np.ones(5) if force == "P_ext" else np.where(np.arange(5) >= int(force[1]), -1.0, 0.0)
    x = np.empty(5)
    x[4] = -T[4] / K[4]
    for k in range(3, -1, -1):
        x[k] = x[k + 1] - T[k] / K[k]
    return x


@settings(max_examples=40)
@given(muscle=muscles, force=st.sampled_from(["P_ext", "f1", "f2", "f3", "f4"]))
def test_dc_gain_matches_series_springs(muscle: Muscle, force: str) -> None:
    """Reference: the series-spring closed form; tolerance eps times cond(Kmat)."""
    from myochain.analysis import dc_gain

    spec = ",".join(f"x{k}:{force}" for k in range(5))
    table = dc_gain(muscle, spec)
    got = np.array([table[f"x{k}/{force}"] for k in range(5)])
    ref = _series_compliance(muscle.params.K, force)
    cond = np.linalg.cond(muscle.stiffness_matrix)
    np.testing.assert_allclose(
        got, ref, rtol=0, atol=100 * np.finfo(float).eps * cond * np.abs(ref).max()
    )


@settings(max_examples=25)
@given(muscle=muscles)
def test_frequency_response_matches_control(muscle: Muscle) -> None:
    """Reference: python-control's own evaluation of the named StateSpace at s = j w."""
    from myochain.analysis import frequency_response

    omega = np.logspace(-2, 9, 23)
    resp = frequency_response(muscle, "x0:P_ext,x4:P11,F_or:P32,a2:P21", omega)
    sys_full = muscle.ss
    for i, pair in enumerate(resp.pairs):
        o, j = muscle.output_index(pair.output), muscle.input_index(pair.input)
        ref = np.array([sys_full(1j * w)[o, j] for w in omega])
        # relative, floored at 1e-3 of the peak: near an anti-resonance |G| -> 0 and the
        # relative error of either evaluation is meaningless
        scale = np.maximum(np.abs(ref), 1e-3 * np.abs(ref).max())
        err = np.max(np.abs(resp.response[i] - ref) / scale)
        assert err <= 1e-6, f"{pair.label}: relative error {err:.3g}"


def test_gain_table_unknown_pair_is_a_signal_name_error() -> None:
    from myochain import SignalNameError
    from myochain.analysis import dc_gain

    with pytest.raises(SignalNameError, match="x9"):
        dc_gain(Muscle(), "x0:P_ext")["x9/P_ext"]

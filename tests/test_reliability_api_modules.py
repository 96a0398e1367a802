"""Bad input and numerical edge cases of the analysis, kinematics, identification and
force functions (their public Python API).

Each case must be refused with an exception that subclasses ValueError or TypeError and
names the parameter, or work (checked against an independent reference).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from myochain import IdentificationError, Muscle, MuscleParameters, Recording, simulate
from myochain.analysis import (
    ConvolutionKernels,
    active_component,
    dc_gain,
    frequency_response,
    modes,
    passive_component,
    step_analysis,
)
from myochain.batch import process_many
from myochain.forces import JointOptions, invert, verify
from myochain.identification import (
    IdentificationWarning,
    eq3_stiffness,
    eq4_damping,
    greybox_identify,
    paper_identify,
    segment_recording,
    simulate_protocol,
    stepwise_protocol,
)
from myochain.io import MarkerMap, read_trc
from myochain.kinematics import estimate_kinematics

DATA = Path(__file__).parent / "data"
MUSCLE = Muscle()
T = np.arange(50) * 1e-3
SIM = simulate(MUSCLE, T, {"P_ext": 1.0}, initial_state="static")
REC = Recording(T, {n: SIM[n] for n in ["x0", "x1", "x2", "x3", "x4", "P_ext"]})
X = np.vstack([SIM[f"x{k}"] for k in range(5)])
ZERO_F = {f"f{k}": np.zeros(T.size) for k in range(1, 5)}


class _Kin:
    position = X[:, :10]
    velocity = X[:, :10]
    acceleration = X[:, :10]


def expect_clear_error(func, name: str):
    with pytest.raises((ValueError, TypeError)) as info:
        func()
    assert name in str(info.value), f"message {str(info.value)!r} does not name {name!r}"


CASES = [
    ("kernels rtol", lambda: ConvolutionKernels.from_muscle(MUSCLE, rtol=0), "rtol"),
    (
        "kernels cond_limit",
        lambda: ConvolutionKernels.from_muscle(MUSCLE, cond_limit=0.5),
        "cond_limit",
    ),
    ("kernels muscle", lambda: ConvolutionKernels.from_muscle("paper"), "muscle"),
    ("kernel name", lambda: ConvolutionKernels.from_muscle(MUSCLE)("P9", [0.0]), "P9"),
    (
        "kernel t nan",
        lambda: ConvolutionKernels.from_muscle(MUSCLE)("P11", [np.nan]),
        "t must be finite",
    ),
    (
        "kernel t str",
        lambda: ConvolutionKernels.from_muscle(MUSCLE)("P11", "0.1"),
        "t must be numeric",
    ),
    ("freq omega negative", lambda: frequency_response(MUSCLE, omega=[-1.0, 1.0]), "omega"),
    ("freq omega nan", lambda: frequency_response(MUSCLE, omega=[np.nan]), "omega"),
    ("freq omega empty", lambda: frequency_response(MUSCLE, omega=[]), "omega"),
    ("freq omega 2-D", lambda: frequency_response(MUSCLE, omega=[[1.0]]), "omega"),
    ("freq muscle", lambda: frequency_response(None), "muscle"),
    ("dc pair", lambda: dc_gain(MUSCLE, pairs=["x0"]), "x0"),
    ("modes muscle", lambda: modes(5), "muscle"),
    (
        "step t unsorted",
        lambda: step_analysis(MUSCLE, t=[0, 2, 1]),
        "t must hold at least two increasing",
    ),
    ("step t nan", lambda: step_analysis(MUSCLE, t=[0, np.nan]), "t must be finite"),
    ("passive shapes", lambda: passive_component(MUSCLE, T, X[0], X[0][:-1], X[0]), "v0"),
    ("passive nan", lambda: passive_component(MUSCLE, T, X[0] * np.nan, X[0], X[0]), "x0"),
    (
        "passive unsorted",
        lambda: passive_component(MUSCLE, T[::-1], X[0], X[0], X[0]),
        "t must be strictly increasing",
    ),
    (
        "passive one sample",
        lambda: passive_component(MUSCLE, T[:1], X[0][:1], X[0][:1], X[0][:1]),
        "t must have at least 2 samples",
    ),
    ("active name", lambda: active_component(MUSCLE, T, {"P9": np.ones(50)}), "P9"),
    ("active shape", lambda: active_component(MUSCLE, T, {"P11": np.ones(49)}), "P11"),
    ("active inf", lambda: active_component(MUSCLE, T, {"P11": np.full(50, np.inf)}), "P11"),
    ("active not a mapping", lambda: active_component(MUSCLE, T, [1, 2]), "forces"),
    ("invert model", lambda: invert(MUSCLE, REC, "exact"), "model"),
    ("invert muscle", lambda: invert("paper", REC), "muscle"),
    ("invert recording", lambda: invert(MUSCLE, [1, 2]), "recording"),
    ("invert no t", lambda: invert(MUSCLE, {"x0": [1.0]}), "'t'"),
    ("invert closure", lambda: invert(MUSCLE, REC, "unbalanced", closure="magic"), "closure"),
    ("invert emg closure", lambda: invert(MUSCLE, REC, "unbalanced", closure="emg"), "emg2"),
    ("invert noise_sd", lambda: invert(MUSCLE, REC, noise_sd=-1.0), "noise_sd"),
    ("invert noise_sd nan", lambda: invert(MUSCLE, REC, noise_sd=np.nan), "noise_sd"),
    ("invert span", lambda: invert(MUSCLE, REC, span=-1.0), "span"),
    ("invert alpha", lambda: invert(MUSCLE, REC, alpha=1.5), "alpha"),
    (
        "invert joint option",
        lambda: invert(MUSCLE, REC, "joint", joint_options=JointOptions(bogus=1)),
        "bogus",
    ),
    ("invert kinematics type", lambda: invert(MUSCLE, REC, kinematics=5), "kinematics"),
    ("invert kinematics shape", lambda: invert(MUSCLE, REC, kinematics=_Kin()), "kinematics"),
    ("verify forces", lambda: verify(MUSCLE, REC, 5), "forces"),
    ("verify forces columns", lambda: verify(MUSCLE, REC, {"f1": np.ones(3)}), "f2"),
    (
        "kinematics t",
        lambda: estimate_kinematics([0, 1, 1], X[:, :3]),
        "t must have at least 10 samples",
    ),
    ("kinematics shape", lambda: estimate_kinematics(T, X[:, :10]), "markers"),
    ("kinematics 3-D", lambda: estimate_kinematics(T, X[None]), "markers"),
    ("kinematics inf", lambda: estimate_kinematics(T, X * np.inf), "markers"),
    ("kinematics model", lambda: estimate_kinematics(T, X, model="spline"), "model"),
    ("kinematics sd", lambda: estimate_kinematics(T, X, noise_sd=-1), "noise_sd"),
    (
        "kinematics sd shape",
        lambda: estimate_kinematics(T, X, noise_sd=[1e-5] * 3),
        "noise_sd",
    ),
    ("kinematics intensity", lambda: estimate_kinematics(T, X, intensity=0), "intensity"),
    ("kinematics str", lambda: estimate_kinematics(T, "abc"), "markers"),
    ("kinematics complex", lambda: estimate_kinematics(T, X + 0j), "markers"),
    ("kinematics method", lambda: estimate_kinematics(T, X, method="slow"), "method"),
    ("protocol empty", lambda: stepwise_protocol([]), "levels"),
    ("protocol decreasing", lambda: stepwise_protocol([3, 2, 1]), "levels"),
    ("protocol nan", lambda: stepwise_protocol([1, np.nan]), "levels"),
    ("protocol duration", lambda: stepwise_protocol(step_duration=0), "step_duration"),
    ("protocol rate", lambda: stepwise_protocol(rate=-1), "rate"),
    (
        "protocol off-grid",
        lambda: stepwise_protocol(step_duration=0.0015, rate=1000.0),
        "step_duration",
    ),
    ("simulate_protocol muscle", lambda: simulate_protocol("m", stepwise_protocol()), "muscle"),
    (
        "simulate_protocol noise",
        lambda: simulate_protocol(MUSCLE, stepwise_protocol(), noise_sd=-1),
        "noise_sd",
    ),
    ("simulate_protocol protocol", lambda: simulate_protocol(MUSCLE, [1, 2]), "protocol"),
    ("paper masses", lambda: paper_identify(REC, None), "masses"),
    ("paper masses shape", lambda: paper_identify(REC, [1, 2]), "masses"),
    ("paper recording", lambda: paper_identify({"t": [1]}, MUSCLE.params), "recording"),
    (
        "paper stiffness",
        lambda: paper_identify(REC, MUSCLE.params, stiffness="tangent"),
        "stiffness",
    ),
    ("paper no steps", lambda: paper_identify(REC, MUSCLE.params), "steps"),
    ("greybox no steps", lambda: greybox_identify(REC, MUSCLE.params, start="quick"), "P_ext"),
    ("greybox start", lambda: greybox_identify(REC, MUSCLE.params, start="best"), "start"),
    (
        "greybox noise model",
        lambda: greybox_identify(REC, MUSCLE.params, noise_model="white"),
        "noise_model",
    ),
    ("segmentation fraction", lambda: segment_recording(REC, steady_fraction=2), "steady_fraction"),
    ("trc markers", lambda: read_trc(DATA / "muscle_markers.trc", "x"), "markers"),
    ("batch no steps", lambda: process_many([REC], []), "steps"),
    ("batch unknown step", lambda: process_many([REC], ["bogus"]), "bogus"),
    ("batch step type", lambda: process_many([REC], [5]), "steps[0]"),
    ("batch steps str", lambda: process_many([REC], "summary"), "steps"),
    ("batch recording type", lambda: process_many([5], ["summary"]), "recordings[0]"),
    ("batch names length", lambda: process_many([REC], ["summary"], names=["a", "b"]), "names"),
    (
        "batch names repeated",
        lambda: process_many([REC, REC], ["summary"], names=["a", "a"]),
        "names",
    ),
    ("batch executor", lambda: process_many([REC], ["summary"], executor=5), "executor"),
    ("marker map duplicate", lambda: MarkerMap("a", "a", "b", "c", "d"), "more than once"),
    ("marker map string", lambda: MarkerMap.from_string("x0=A,x1"), "x1"),
]


@pytest.mark.parametrize(("call", "name"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_public_functions_bad_input(call, name: str) -> None:
    expect_clear_error(call, name)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        pytest.param(
            lambda: ConvolutionKernels.from_muscle(MUSCLE, rtol="tight"),
            "rtol",
            id="kernels rtol str",
        ),
        pytest.param(
            lambda: frequency_response(MUSCLE, pairs=5), "pairs", id="frequency pairs int"
        ),
        pytest.param(
            lambda: eq3_stiffness(10.0, [1e-3, 2e-3]), "x must have shape (5,)", id="eq3 shape"
        ),
        pytest.param(
            lambda: eq4_damping(
                10.0,
                -np.arange(5.0, 0.0, -1.0),
                [3.0, 2.0, 1.0],
                np.ones(5),
                np.ones(5),
                np.ones(5),
            ),
            "v must have shape (5,)",
            id="eq4 shape",
        ),
    ],
)
def test_public_functions_bad_input_found_here(call, name: str) -> None:
    """Cases this suite found (each raised a bare numpy/IndexError before the fix)."""
    expect_clear_error(call, name)


def test_batch_recordings_not_iterable() -> None:
    expect_clear_error(lambda: process_many(5, ["summary"]), "recordings")


def test_batch_missing_file_is_reported_not_raised() -> None:
    """A missing file is one failed trial (named), not an exception for the batch."""
    result = process_many(["/nonexistent/trial.csv"], ["summary"])
    row = result.to_pandas().iloc[0]
    assert not row["ok"] and "FileNotFoundError" in row["error"]


def test_missing_trc_is_an_oserror() -> None:
    with pytest.raises(FileNotFoundError):
        read_trc("/nonexistent/markers.trc")


# -- near-zero denominators of eqs. 3-4 ----------------------------------------------------
def test_eq3_eq4_exact_on_closed_form_chain() -> None:
    """Reference: the chain's equations of motion written out here.

    Eq. 3: a load P on springs K in series gives d_k = -P/K_k, and eq. 3 returns K.
    Eq. 4: at an arbitrary state (x, v) the accelerations follow from Newton's law on each
    mass (spring and damper k join masses k and k+1, spring 4 the ground; P_ext pulls mass 0
    with -P), and eq. 4 returns the L they were made with. Tolerances: a few ulps of the
    chain's products: 1e-13 (eq. 4's numerators cancel by up to a factor 19 here, which eq. 4
    reports; 19 x 20 ulps < 1e-13; measured 2e-16)."""
    K = np.array([3e4, 5e3, 1.5e3, 5e3, 3e4])
    P = 10.0
    x = -np.cumsum((P / K)[::-1])[::-1]
    np.testing.assert_allclose(eq3_stiffness(P, x), K, rtol=1e-13)

    L = np.array([3e3, 4e2, 1.7e2, 6e2, 2.9e3])
    m = np.array([5e-5, 0.012, 0.076, 0.012, 1.1e-4])
    xs = np.array([-5.1e-3, -4.7e-3, -3.0e-3, -1.2e-3, -2.0e-4])
    vs = np.array([-0.31, -0.22, -0.15, -0.04, -0.01])
    spring = K * (xs - np.append(xs[1:], 0.0))  # force in element k, N
    damper = L * (vs - np.append(vs[1:], 0.0))
    tension = spring + damper
    force = np.empty(5)
    force[1:] = tension[:-1] - tension[1:]
    force[0] = -P - tension[0]
    a = force / m
    got, _ = eq4_damping(P, xs, vs, a, K, m)
    np.testing.assert_allclose(got, L, rtol=1e-13)


def test_eq3_zero_denominator_is_refused() -> None:
    """Two equal displacements (x2 = x3): refused with the reason, not inf (found here)."""
    x = np.array([-5e-3, -4e-3, -3e-3, -3e-3, -1e-3])  # x2 = x3: d2 = 0
    with pytest.raises(ValueError, match="denominator"):
        eq3_stiffness(10.0, x)


def _protocol_recording(params: MuscleParameters, noise_sd: float) -> Recording:
    proto = stepwise_protocol((5.0, 15.0, 30.0), step_duration=1.5, rate=1000.0)
    return simulate_protocol(Muscle(params), proto, noise_sd=noise_sd, rng=0, derivatives=True)


def test_paper_identify_zero_denominator_is_refused_with_reason() -> None:
    """Two markers that coincide (x3 := x2): every step is left out with a warning naming
    the zero denominator, then the fit is refused."""
    rec = _protocol_recording(MuscleParameters.paper(), 0.0)
    cols = dict(rec.columns)
    for a, b in (("x3", "x2"), ("v3", "v2"), ("a3", "a2")):
        cols[a] = cols[b].copy()
    bad = Recording(rec.t, cols, metadata=rec.metadata)
    with pytest.warns(IdentificationWarning, match="zero denominator"):
        with pytest.raises(IdentificationError, match="zero denominator"):
            paper_identify(bad, MuscleParameters.paper())


def test_paper_identify_nearly_rigid_part_with_noise() -> None:
    """K2 = 1e9 N/m: its length change (1e-8 m) is 2000x below the marker noise. The
    estimate cannot be had; it must be refused with the reason, not returned."""
    p = MuscleParameters.paper().replace(K=[31000, 5000, 1e9, 5000, 31000])
    rec = _protocol_recording(p, 2e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        with pytest.raises(IdentificationError, match="K2"):
            paper_identify(rec, p)


def test_paper_identify_nearly_rigid_part_noise_free() -> None:
    """The same part noise-free: eq. 3 divides tiny differences but stays exact to the
    rounding of the displacements (reference: the true K2 = 1e9, to 1e-4)."""
    p = MuscleParameters.paper().replace(K=[31000, 5000, 1e9, 5000, 31000])
    rec = _protocol_recording(p, 0.0)
    result = paper_identify(rec, p)
    np.testing.assert_allclose(result.params.K, p.K, rtol=1e-4)


# -- kinematics edge cases ------------------------------------------------------------------
def test_kinematics_of_a_marker_at_rest() -> None:
    """Reference: a constant marker has that position and zero velocity/acceleration.

    Found by this suite: the maximum-likelihood noise levels collapsed to ~1e-154 and the
    smoother returned NaN with RuntimeWarnings."""
    markers = np.full((5, 50), 1e-3)
    result = estimate_kinematics(T, markers)
    np.testing.assert_allclose(result.position, markers, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.velocity, 0.0, atol=1e-6)


def test_kinematics_noise_free_ramp() -> None:
    """Reference: x = c t, velocity c, acceleration 0 (noise-free, constant speed)."""
    c = np.array([1.0, 2.0, 3.0, 4.0, 5.0])[:, None] * 1e-3
    t = np.arange(200) * 1e-3
    markers = c * t + 1e-3
    result = estimate_kinematics(t, markers)
    np.testing.assert_allclose(result.position, markers, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.velocity, np.broadcast_to(c, markers.shape), rtol=1e-4)


def test_invert_of_static_record_recovers_constant_forces() -> None:
    """Reference: at rest the nodal forces are constant and equal to the series-spring
    tensions' differences; with exact derivatives (all zero) eq. 6 gives them exactly."""
    u = np.array([3.0, 1.0, 2.0, 0.5, -1.0, 2.0, 1.5])
    xs = MUSCLE.static_state(u)
    cols = {f"x{k}": np.full(T.size, xs[k]) for k in range(5)}
    cols.update({f"v{k}": np.zeros(T.size) for k in range(5)})
    cols.update({f"a{k}": np.zeros(T.size) for k in range(5)})
    cols["P_ext"] = np.full(T.size, u[0])
    result = invert(MUSCLE, Recording(T, cols), "unbalanced")
    f_true = MUSCLE.nodal_force_matrix @ u
    for k in range(4):
        np.testing.assert_allclose(result.signals[f"f{k + 1}"], f_true[k], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"max_lag": -1.0}, "max_lag"),
        ({"max_lag": np.nan}, "max_lag"),
        ({"emg_cutoff": -1.0}, "cutoff"),
    ],
)
def test_verify_checks_its_options(kwargs: dict, name: str) -> None:
    cols = {n: SIM[n] for n in ["x0", "x1", "x2", "x3", "x4", "P_ext"]}
    cols.update({f"emg{k}": np.abs(np.sin(T * k)) for k in (1, 2, 3)})
    expect_clear_error(lambda: verify(MUSCLE, Recording(T, cols), ZERO_F, **kwargs), name)

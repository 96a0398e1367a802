"""One convention across the API: models, recordings, shapes and plots (docs/api_conventions)."""

from __future__ import annotations

import dataclasses
import warnings

import matplotlib

matplotlib.use("Agg")

import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from myochain import (  # noqa: E402
    Muscle,
    MuscleParameters,
    ParameterError,
    Recording,
    figure_c,
    invert,
    process_many,
    simulate,
    verify,
)
from myochain.analysis import (  # noqa: E402
    ClampedMatrices,
    ConvolutionKernels,
    active_component,
    as_kernels,
    clamped_system,
    dc_gain,
    frequency_response,
    modes,
    passive_component,
    step_analysis,
)
from myochain.analysis.step import default_step_times  # noqa: E402
from myochain.analysis.summary import analysis_summary  # noqa: E402
from myochain.forces import (  # noqa: E402
    balance_test,
    balanced_least_squares,
    imbalance,
    least_imbalance,
    nodal_forces_from_kinematics,
    unbalanced_rank,
)
from myochain.forces.inversion import recording_kinematics  # noqa: E402
from myochain.forces.nodal import line1_transfer  # noqa: E402
from myochain.identification import (  # noqa: E402
    IdentificationWarning,
    PiecewiseMuscle,
    greybox_identify,
    marker_model,
    paper_identify,
    segment_recording,
    simulate_protocol,
    stepwise_protocol,
)
from myochain.kinematics import estimate_kinematics  # noqa: E402
from myochain.signals import ACCELERATIONS, POSITIONS, VELOCITIES  # noqa: E402

PARAMS = MuscleParameters.paper()
MUSCLE = Muscle(PARAMS)


def assert_same(a, b, where="result"):  # noqa: ANN001
    """``a`` and ``b`` hold the same values (bit for bit; NaN equal to NaN)."""
    if isinstance(a, control.TimeResponseData):
        for name in ("t", "x", "u", "y"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=where)
    elif isinstance(a, control.StateSpace):
        for name in "ABCD":
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=where)
    elif isinstance(a, pd.DataFrame):
        pd.testing.assert_frame_equal(a, b)
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif hasattr(a, "to_dict"):
        assert_same(a.to_dict(), b.to_dict(), where)
    elif isinstance(a, (np.ndarray, float, int, complex, np.number)):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, where


# -- small data shared by the cases ---------------------------------------------------
T = np.arange(300) * 1e-4
Z = np.zeros(T.size)


def _sim_recording() -> Recording:
    """Figure C at 10 kHz for 30 ms with exact derivative columns (no estimator needed)."""
    r = figure_c(dt=1e-4, t_end=0.03)
    cols = {n: r[n] for n in (*POSITIONS, *VELOCITIES, *ACCELERATIONS, "P_ext")}
    return Recording(r.t, cols)


SIM_REC = _sim_recording()
X = SIM_REC.markers
V = np.vstack([SIM_REC[n] for n in VELOCITIES])
A = np.vstack([SIM_REC[n] for n in ACCELERATIONS])
PROTOCOL = stepwise_protocol((5.0, 10.0), step_duration=1.0, rate=200.0)
PROTO_REC = simulate_protocol(MUSCLE, PROTOCOL, noise_sd=0.0, derivatives=True)
NOISY_REC = simulate_protocol(MUSCLE, PROTOCOL, noise_sd=2e-5, rng=7)


def _greybox(rec, masses=None, start=PARAMS):  # noqa: ANN001, ANN202
    """A short grey-box fit (two Jacobians a fit: it need not converge to be compared)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)
        return greybox_identify(rec, masses, start=start, max_iter=2)


def _marker_model(m):  # noqa: ANN001, ANN202
    prop, C, D, static = marker_model(m, 1e-3)
    return prop.run(static * 2.0, np.full((1, 50), 2.0), C=C, D=D), C, D, static


MODEL_CALLS = {
    "simulate": lambda m: simulate(m, T, {"P_ext": 1.0, "P2": 0.5}),
    "figure_c": lambda m: figure_c(dt=1e-3, t_end=0.01, params=m),
    "modes": lambda m: modes(m),
    "frequency_response": lambda m: frequency_response(m, "x0:P_ext,x4:P2", [1.0, 1e3]),
    "dc_gain": lambda m: dc_gain(m),
    "step_analysis": lambda m: step_analysis(m, "x0:P_ext", [0.0, 1e-3, 0.1]),
    "default_step_times": lambda m: default_step_times(m),
    "clamped_system": lambda m: clamped_system(m),
    "ClampedMatrices.from_muscle": lambda m: ClampedMatrices.from_muscle(m),
    "ConvolutionKernels.from_muscle": lambda m: ConvolutionKernels.from_muscle(m),
    "as_kernels": lambda m: as_kernels(m),
    "passive_component": lambda m: passive_component(m, SIM_REC.t, X[0], V[0], A[0]),
    "active_component": lambda m: active_component(m, T, {"P2": 1.0}),
    "analysis_summary": lambda m: analysis_summary(m),
    "simulate_protocol": lambda m: simulate_protocol(m, PROTOCOL, rng=3),
    "marker_model": _marker_model,
    "imbalance": lambda m: imbalance(m, X, V, A, SIM_REC.P_ext),
    "balance_test": lambda m: balance_test(m, SIM_REC.t, X, SIM_REC.P_ext, span=0.01),
    "nodal_forces_from_kinematics": lambda m: nodal_forces_from_kinematics(m, X, V, A),
    "line1_transfer": lambda m: line1_transfer(m, 10j),
    "unbalanced_rank": lambda m: unbalanced_rank(m),
    "invert": lambda m: invert(m, SIM_REC, "balanced"),
    "verify": lambda m: verify(m, SIM_REC, invert(MUSCLE, SIM_REC)),
    "paper_identify masses": lambda m: paper_identify(PROTO_REC, m),
    "greybox_identify start": lambda m: _greybox(NOISY_REC, start=m),
    "PiecewiseMuscle.from_parameters": lambda m: PiecewiseMuscle.from_parameters(m).tables,
}


@pytest.mark.parametrize("name", list(MODEL_CALLS))
def test_model_functions_take_a_muscle_or_its_parameters(name: str) -> None:
    call = MODEL_CALLS[name]
    with warnings.catch_warnings():
        # A kernel check or a fit may warn on this tiny data; the same for both forms.
        warnings.simplefilter("ignore", UserWarning)
        # A Muscle keeps what it computed (e.g. kernels), so the shared one is cheap.
        assert_same(call(MUSCLE), call(PARAMS), name)
        with pytest.raises(TypeError, match=r"\w+ must be .*Muscle"):
            call(object())


def _as_mapping(rec: Recording) -> dict[str, np.ndarray]:
    return {"t": rec.t, **rec.columns}


RECORDING_FORMS = {
    "Recording": lambda rec: rec,
    "mapping": _as_mapping,
    "DataFrame": lambda rec: rec.to_pandas(),
}

RECORDING_CALLS = {
    "segment_recording": lambda r: segment_recording(r),
    "paper_identify": lambda r: paper_identify(r, PARAMS.m),
    "greybox_identify": lambda r: _greybox(r, PARAMS.m),
    "invert": lambda r: invert(MUSCLE, r),
    "verify": lambda r: verify(MUSCLE, r, invert(MUSCLE, SIM_REC)),
    "recording_kinematics": lambda r: recording_kinematics(r),
    "process_many": lambda r: process_many([r], ["summary"]).trials[0].values,
}
RECORDING_DATA = {
    "segment_recording": PROTO_REC,
    "paper_identify": PROTO_REC,
    "greybox_identify": NOISY_REC,
    "invert": SIM_REC,
    "verify": SIM_REC,
    "recording_kinematics": SIM_REC,
    "process_many": SIM_REC,
}


@pytest.mark.parametrize("form", ["mapping", "DataFrame"])
@pytest.mark.parametrize("name", list(RECORDING_CALLS))
def test_recording_functions_take_a_recording_mapping_or_dataframe(name: str, form: str) -> None:
    rec = RECORDING_DATA[name]
    call = RECORDING_CALLS[name]
    assert_same(call(RECORDING_FORMS[form](rec)), call(rec), f"{name} ({form})")


@pytest.mark.parametrize("name", list(RECORDING_CALLS))
def test_recording_functions_refuse_other_types_naming_the_parameter(name: str) -> None:
    with pytest.raises(TypeError, match=r"rec\w*(\[0\])? must be a Recording, a mapping"):
        RECORDING_CALLS[name](SIM_REC.markers)


def test_a_mapping_without_time_is_refused_naming_t() -> None:
    with pytest.raises(ValueError, match="recording needs a 't' column"):
        segment_recording({"x0": np.zeros(3)})


def test_process_many_refuses_a_single_mapping() -> None:
    with pytest.raises(TypeError, match="not a single one"):
        process_many(SIM_REC.to_pandas(), ["summary"])


# -- arrays of signals: (n_signals, N), clear errors -----------------------------------
N_SIM = SIM_REC.t.size


@pytest.mark.parametrize(
    ("call", "name", "shape"),
    [
        (lambda: balance_test(MUSCLE, SIM_REC.t, X.T, SIM_REC.P_ext), "markers", (5, N_SIM)),
        (lambda: balance_test(MUSCLE, SIM_REC.t, X[:, 1:], SIM_REC.P_ext), "markers", (5, N_SIM)),
        (lambda: balance_test(MUSCLE, SIM_REC.t, X, SIM_REC.P_ext[1:]), "P_ext", (N_SIM,)),
        (
            lambda: balance_test(MUSCLE, SIM_REC.t, X, SIM_REC.P_ext, derivatives=(V, A.T)),
            "derivatives[1] (a)",
            (5, N_SIM),
        ),
        (lambda: imbalance(MUSCLE, X, V[:4], A, SIM_REC.P_ext), "v", (5, N_SIM)),
        (lambda: nodal_forces_from_kinematics(MUSCLE, X, V, A.T), "a", (5, N_SIM)),
        (lambda: balanced_least_squares(X), "f", (4, "N")),
        (lambda: least_imbalance(X[:4].T), "f", (4, "N")),
    ],
)
def test_wrong_shapes_are_refused_with_the_shape_expected(call, name: str, shape) -> None:  # noqa: ANN001
    with pytest.raises(ParameterError) as info:
        call()
    msg = str(info.value)
    want = "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
    assert msg.startswith(f"{name} must have shape {want}"), msg


def test_a_transposed_array_is_named_as_such() -> None:
    with pytest.raises(ParameterError, match=r"markers must have shape \(5, 301\).*transposed"):
        balance_test(MUSCLE, SIM_REC.t, X.T, SIM_REC.P_ext)


# -- plots: ax= and fig=, a ControlPlot back -------------------------------------------
def _plots():  # noqa: ANN202
    """Each plot of the package, as (name, draw(**kw), number of panels)."""
    sim = figure_c(dt=1e-4, t_end=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        forces = invert(MUSCLE, SIM_REC, "unbalanced")
    grey = _greybox(NOISY_REC, PARAMS.m)
    paper = paper_identify(PROTO_REC, PARAMS.m)
    grey_steps = dataclasses.replace(grey, steps=paper.steps)  # the per-step branch
    seg = segment_recording(PROTO_REC)
    piece = PiecewiseMuscle.from_parameters(PARAMS).simulate(T, {"P_ext": 1.0})
    noisy = X[:2, :150] + 1e-6 * np.random.default_rng(1).standard_normal((2, 150))
    kin = estimate_kinematics(SIM_REC.t[:150], noisy)  # two markers are enough to draw
    ver = verify(MUSCLE, SIM_REC, forces)
    return [
        ("SimulationResult", sim.plot, 4),
        ("ModalAnalysis", modes(MUSCLE).plot, 1),
        ("FrequencyResponse", frequency_response(MUSCLE, "x0:P_ext", [1.0, 10.0]).plot, 2),
        ("GainTable", dc_gain(MUSCLE).plot, 1),
        ("StepAnalysis", step_analysis(MUSCLE, "x0:P_ext,x4:P11,F_ins:P_ext").plot, 3),
        ("ConvolutionKernels", as_kernels(MUSCLE).plot, 1),
        ("StepProtocol", PROTOCOL.plot, 1),
        ("Segmentation", seg.plot, 1),
        ("Segmentation with recording", lambda **kw: seg.plot(PROTO_REC, **kw), 2),
        ("PaperResult", paper.plot, 10),
        ("GreyboxResult residuals", grey.plot, 5),
        ("GreyboxResult per step", lambda **kw: grey_steps.plot(PARAMS, **kw), 10),
        ("PiecewiseResult", piece.plot, 2),
        ("InternalForces", forces.plot, 2),
        ("Verification", ver.plot, 6),
        ("KinematicsResult", kin.plot, 3),
    ]


PLOTS = _plots()


@pytest.mark.parametrize(("name", "draw", "n"), PLOTS, ids=[p[0] for p in PLOTS])
def test_plot_draws_into_given_axes_without_a_new_figure(name: str, draw, n: int) -> None:  # noqa: ANN001
    fig, axes = plt.subplots(n, 1)
    axes = list(np.atleast_1d(axes))
    before = plt.get_fignums()
    cp = draw(ax=axes, title="mine")
    assert plt.get_fignums() == before, "a figure was created"
    assert isinstance(cp, control.ControlPlot)
    assert cp.figure is fig
    assert list(cp.axes.flat) == axes
    assert all(a.has_data() for a in axes if a.get_visible())
    assert fig.get_suptitle() == "mine"
    assert cp.lines.shape == cp.axes.shape
    assert sum(len(lines) for lines in cp.lines.flat) == sum(len(a.lines) for a in axes)
    plt.close(fig)


@pytest.mark.parametrize(("name", "draw", "n"), PLOTS, ids=[p[0] for p in PLOTS])
def test_plot_fills_a_given_figure(name: str, draw, n: int) -> None:  # noqa: ANN001
    fig = plt.figure()
    before = plt.get_fignums()
    cp = draw(fig=fig)
    assert plt.get_fignums() == before
    assert cp.figure is fig and cp.axes.size >= n and len(fig.axes) == cp.axes.size
    assert fig.get_suptitle()
    plt.close(fig)


@pytest.mark.parametrize("name", ["ModalAnalysis", "InternalForces", "PaperResult"])
def test_plot_makes_its_own_figure_by_default(name: str) -> None:
    draw = {p[0]: p[1] for p in PLOTS}[name]
    before = set(plt.get_fignums())
    cp = draw()
    assert isinstance(cp, control.ControlPlot)
    assert set(plt.get_fignums()) - before == {cp.figure.number}
    plt.close(cp.figure)


def test_plot_refuses_the_wrong_number_of_axes() -> None:
    fig, axes = plt.subplots(3, 1)
    with pytest.raises(ParameterError, match=r"ax must hold 4 axes"):
        figure_c(dt=1e-3, t_end=0.01).plot(ax=axes)
    with pytest.raises(TypeError, match="ax must be a matplotlib Axes"):
        modes(MUSCLE).plot(ax="left")
    with pytest.raises(TypeError, match="not both"):
        modes(MUSCLE).plot(ax=axes[0], fig=fig)
    plt.close(fig)

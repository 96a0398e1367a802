"""invert(): options, result object, EMG closure, and bad input."""

import numpy as np
import pandas as pd
import pytest
from _forces_cases import exact_recording, figure_c_fine, true_forces

from myochain import Muscle, MuscleParameters, ParameterError, Recording, RecordingError
from myochain.forces import InternalForces, emg_envelope, invert


@pytest.fixture(scope="module")
def rec():
    return exact_recording(figure_c_fine(), step=10)  # 1e-4 s, exact derivatives


@pytest.fixture(scope="module")
def truth():
    return true_forces(figure_c_fine(), step=10)


def test_result_object(rec):
    res = invert(Muscle(), rec, "unbalanced", kernel_residual=False)
    assert isinstance(res, InternalForces)
    assert res.names == ("f1", "f2", "f3", "f4", "P11", "P12", "P2", "P31", "P32")
    assert res.closure == "least-imbalance"
    assert res.kinematics.startswith("exact derivatives")
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns[:5]) == ["t", "f1", "f2", "f3", "f4"]
    assert np.array_equal(df["t"].to_numpy(), rec.t)
    assert "rank 4" in res.summary()
    fig = res.plot().figure
    assert fig.axes[0].get_ylabel().endswith("[N]")
    assert fig.axes[-1].get_xlabel() == "Time [s]"
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_line1_residual_small_away_from_steps(rec):
    # line 1 of eq. 7 with the kernels: residual ~0 except at the P_ext step samples
    res = invert(Muscle(), rec, "unbalanced")
    r = np.abs(res.line1_residual)
    assert np.median(r) <= 1e-3 * 30.0


def test_emg_closure_used_when_emg2_present(rec, truth):
    # an EMG "envelope" proportional to the true P2 (non-negative: used as envelope)
    cols = dict(rec.columns)
    cols["emg2"] = 0.01 * truth["P21"] + 1e-3
    res = invert(Muscle(), Recording(rec.t, cols), "unbalanced", kernel_residual=False)
    assert res.closure == "emg"
    # the closure's definition: P2 = s env, s fitted to the least-imbalance P2, which on
    # balanced data is the true P2 (= P21); the reference uses the true forces
    env = emg_envelope(cols["emg2"], rec.dt)
    s_ref = float(env @ truth["P21"]) / float(env @ env)
    assert np.abs(res["P2"] - s_ref * env).max() <= 1e-6 * 10.0
    assert 0.01 * s_ref == pytest.approx(1.0, abs=0.15)  # the envelope's own scale, roughly
    assert any("EMG-informed" in n for n in res.notes)


def test_emg_closure_without_emg2_is_an_error(rec):
    with pytest.raises(RecordingError, match="emg2"):
        invert(Muscle(), rec, "unbalanced", closure="emg")


def test_missing_p_ext(rec):
    cols = {k: v for k, v in rec.columns.items() if k != "P_ext"}
    with pytest.raises(RecordingError, match="P_ext"):
        invert(Muscle(), Recording(rec.t, cols))


def test_gap_in_p_ext(rec):
    cols = dict(rec.columns)
    cols["P_ext"] = cols["P_ext"].copy()
    cols["P_ext"][300] = np.nan
    with pytest.raises(RecordingError, match="P_ext is missing"):
        invert(Muscle(), Recording(rec.t, cols))


def test_gap_in_exact_derivatives(rec):
    cols = dict(rec.columns)
    cols["v2"] = cols["v2"].copy()
    cols["v2"][10] = np.nan
    with pytest.raises(RecordingError, match="v2 is missing"):
        invert(Muscle(), Recording(rec.t, cols))


def test_emg_of_wrong_length(rec):
    data = {"t": rec.t, **rec.columns, "emg1": np.ones(rec.t.size - 3)}
    with pytest.raises(RecordingError, match="emg1"):
        invert(Muscle(), data)


def test_bad_model_and_types(rec):
    with pytest.raises(ParameterError, match="model"):
        invert(Muscle(), rec, "hill")
    with pytest.raises(TypeError, match="muscle"):
        invert("paper", rec)
    with pytest.raises(TypeError, match="recording"):
        invert(Muscle(), 42)


def test_parameters_accepted_directly(rec):
    a = invert(MuscleParameters.paper(), rec, kernel_residual=False)
    b = invert(Muscle(), rec, kernel_residual=False)
    assert np.array_equal(a.nodal, b.nodal)


def test_mismatched_parameters_fail_the_balance_test(rec):
    # documented handling: parameters that do not match the data show as an imbalance
    wrong = MuscleParameters.paper().replace(L=[3100, 500, 150, 500, 4000])
    res = invert(wrong, rec, "balanced")
    assert not res.balance.balanced


def test_kinematics_argument_shape_checked(rec):
    class Kin:
        position = np.zeros((5, 3))
        velocity = np.zeros((5, 3))
        acceleration = np.zeros((5, 3))

    cols = {k: v for k, v in rec.columns.items() if k[0] not in "va"}
    with pytest.raises(ParameterError, match="kinematics.position"):
        invert(Muscle(), Recording(rec.t, cols), kinematics=Kin())


def test_joint_refuses_piecewise_muscle(rec):
    pytest.importorskip("myochain.identification.piecewise")
    from myochain.identification.piecewise import PiecewiseMuscle

    pw = PiecewiseMuscle.from_parameters(MuscleParameters.paper())
    with pytest.raises(ParameterError, match="single parameter set"):
        invert(pw, rec, "joint")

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
    """Line 1 of eq. 7 evaluated with the kernels on exact data must vanish, except where
    the 1e-4 s grid cannot resolve the stiff tendon's answer to a load step.

    Reference: the forces the data were simulated with satisfy line 1 exactly, so the
    residual is the error of the kernel route. Within 5 ms of a step of P_ext or of the
    internal forces it decays from thousands of newtons (the kernel amplifies the
    interpolation of x0 across the step by L0^2/m1 ~ 8e8 N/m); beyond, it must sit at the
    relative precision the kernel route reaches on smooth data (about 1e-7 of the load:
    8e-6 N measured for the 30 N of figure C; bound 1e-6 of the load, 3e-5 N). Near the
    steps it must decay: every 1 ms away it falls by at least a factor 10 (measured about 1000).
    """
    res = invert(Muscle(), rec, "unbalanced")
    r = np.abs(res.line1_residual)
    steps = np.array([0.0, 1e-5, 0.1, 0.25, 0.4])
    dist = np.min(np.abs(rec.t[:, None] - steps[None, :]), axis=1)
    assert r[dist > 5e-3].max() <= 1e-6 * 30.0
    peaks = [r[(dist > d) & (dist <= d + 1e-3)].max() for d in (0.0, 1e-3, 2e-3)]
    assert peaks[1] <= 0.1 * peaks[0] and peaks[2] <= 0.1 * peaks[1]
    assert r.max() > 1e2  # the unresolved step is really there (a residual of ~5e3 N)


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
    # Independent route for the scale: without the low-pass the envelope is e = 0.01 P21 +
    # 1e-3, and the least-squares scale has the closed form <e, P21> / <e, e> (99.0). The
    # 6 Hz zero-phase filter blurs the two steps of P21 over about +/-30 ms each, 12 % of
    # the 0.5 s record, where the envelope errs by up to half a step: a bound of 3 %
    # (measured 1.9 %).
    e = cols["emg2"]
    s_closed = float(e @ truth["P21"]) / float(e @ e)
    assert s_ref == pytest.approx(s_closed, rel=0.03)
    assert any("EMG-informed" in n for n in res.notes)


def test_emg_closure_without_emg2_is_an_error(rec):
    with pytest.raises(RecordingError, match="emg2"):
        invert(Muscle(), rec, "unbalanced", closure="emg")


def test_flat_emg_is_not_the_default_closure_and_named_when_asked_for(rec):
    # A flat emg2 channel (unplugged, or zeroed by an export) has a zero envelope, which
    # cannot scale P2: the default closure is then least imbalance, with a note; asked
    # for by name, the EMG closure is an error that names the closure that works.
    cols = dict(rec.columns)
    cols["emg2"] = np.zeros(rec.t.size)
    flat = Recording(rec.t, cols)
    res = invert(Muscle(), flat, "unbalanced", kernel_residual=False)
    ref = invert(Muscle(), rec, "unbalanced", kernel_residual=False)  # no EMG at all
    assert res.closure == "least-imbalance" == ref.closure
    np.testing.assert_array_equal(res["P2"], ref["P2"])
    assert any("emg2 is zero throughout" in n for n in res.notes)
    with pytest.raises(RecordingError, match="least-imbalance"):
        invert(Muscle(), flat, "unbalanced", closure="emg", kernel_residual=False)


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
    from myochain.identification.piecewise import PiecewiseMuscle

    pw = PiecewiseMuscle.from_parameters(MuscleParameters.paper())
    with pytest.raises(ParameterError, match="single parameter set"):
        invert(pw, rec, "joint")

"""Segmentation of a recording into load steps and steady-state windows."""

from __future__ import annotations

import numpy as np
import pytest

from myochain import IdentificationError, Muscle, MuscleParameters, Recording
from myochain.identification import segment_recording, simulate_protocol, stepwise_protocol

PAPER = MuscleParameters.paper()


@pytest.fixture(scope="module")
def noisy():
    pr = stepwise_protocol(step_duration=1.0, rate=1000.0)
    return pr, simulate_protocol(Muscle(PAPER), pr, noise_sd=2e-5, rng=11)


def test_finds_the_protocol_steps(noisy):
    pr, rec = noisy
    seg = segment_recording(rec)
    # Reference: the protocol's own step times, loads and kinds.
    assert len(seg.steps) == pr.n_steps
    np.testing.assert_allclose([rec.t[s.start] for s in seg.steps], pr.step_times, atol=1e-12)
    assert [s.load_after for s in seg.steps] == pr.loads[1:].tolist()
    assert [s.load_before for s in seg.steps] == pr.loads[:-1].tolist()
    assert [s.work for s in seg.steps] == ["lengthening"] * 6 + ["shortening"] * 6
    assert all(s.settled for s in seg.steps)
    # steady window: the last 20 % of each 1000-sample step
    for s in seg.steps:
        assert s.steady_stop == s.stop
        assert s.steady_stop - s.steady_start == 200
    assert seg.reference == slice(800, 1000)
    df = seg.to_pandas()
    assert df.shape[0] == 12 and "settled" in df.columns


def test_steps_and_windows_by_hand(noisy):
    pr, rec = noisy
    seg = segment_recording(rec, steps=pr.step_times[:3])
    assert len(seg.steps) == 3
    # the last hand-given step runs to the end of the recording
    assert seg.steps[-1].stop == rec.t.size
    windows = [(t + 0.5, t + 0.9) for t in pr.step_times]
    seg = segment_recording(rec, steady=windows)
    first = seg.steps[0]
    assert rec.t[first.steady_start] == pytest.approx(1.5)
    assert rec.t[first.steady_stop - 1] == pytest.approx(1.9)
    with pytest.raises(IdentificationError, match="step 2: steady window"):
        bad = list(windows)
        bad[1] = (0.5, 0.9)  # before step 2 starts
        segment_recording(rec, steady=bad)
    with pytest.raises(IdentificationError, match="one window per step"):
        segment_recording(rec, steady=windows[:2])
    with pytest.raises(IdentificationError, match="increasing onset times"):
        segment_recording(rec, steps=[3.0, 2.0])


def test_no_steps_is_an_error():
    t = np.arange(1000) * 1e-3
    cols = {f"x{k}": np.zeros(t.size) for k in range(5)}
    cols["P_ext"] = np.full(t.size, 5.0)
    with pytest.raises(IdentificationError, match="no load steps found"):
        segment_recording(Recording(t, cols))


def test_missing_load_sample_is_an_error(noisy):
    _, rec = noisy
    cols = dict(rec.columns)
    P = cols["P_ext"].copy()
    P[1234] = np.nan
    cols["P_ext"] = P
    with pytest.raises(IdentificationError, match="P_ext has a missing sample at t = 1.234"):
        segment_recording(Recording(rec.t, cols))


def test_a_step_that_does_not_settle_is_reported():
    # 0.15 s steps are 1.5 time constants (tau = L/K = 0.1 s): far from steady.
    pr = stepwise_protocol((5.0, 10.0), step_duration=0.15, rate=1000.0)
    rec = simulate_protocol(Muscle(PAPER), pr, noise_sd=2e-5, rng=3)
    seg = segment_recording(rec)
    assert len(seg.steps) == 4
    assert not any(s.settled for s in seg.steps)
    # Reference: drift of an exponential over the last 20 % of a step of 1.5 tau,
    # relative to the step: about (e^-1.2 - e^-1.5) / (1 - e^-1.5) = 0.10.
    assert all(s.drift > 0.03 for s in seg.steps)
    assert seg.unsettled == seg.steps


def test_too_short_a_step_for_a_window():
    t = np.arange(100) * 1e-3
    P = np.where(t >= 0.098, 5.0, 0.0)
    cols = {f"x{k}": np.zeros(t.size) for k in range(5)}
    cols["P_ext"] = P
    # found automatically, a 2-sample level is not a plateau (at least 20 ms): no step
    with pytest.raises(IdentificationError, match="no load steps found.*at least 20 ms"):
        segment_recording(Recording(t, cols))
    # given by hand, the step is too short for its steady window
    with pytest.raises(IdentificationError, match="step 1 has only 2 samples"):
        segment_recording(Recording(t, cols), steps=[0.098])


def test_plots_have_labelled_axes(noisy):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pr, rec = noisy
    fig = segment_recording(rec).plot(rec).figure
    assert fig.axes[0].get_ylabel() == "P_ext [N]"
    assert fig.axes[1].get_ylabel() == "x0 [mm]"
    assert fig.axes[-1].get_xlabel() == "Time [s]"
    plt.close(fig)
    fig = pr.plot().figure
    assert fig.axes[0].get_ylabel() == "P_ext [N]"
    plt.close(fig)

"""process_many: serial, process pool and Dask give the same results; a broken
recording is reported by name while the others finish."""

from __future__ import annotations

import functools
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
import pytest

from myochain import Muscle, simulate
from myochain.batch import BatchResult, process_many, simulate_check
from myochain.errors import ParameterError
from myochain.inputs import StepSignal
from myochain.io import Recording, read_recording

DT, T_END = 1e-3, 0.3
GOOD = ("trial_a", "trial_b", "trial_c")


def _recording(amplitude: float) -> Recording:
    t = np.arange(int(round(T_END / DT)) + 1) * DT
    res = simulate(Muscle(), t, {"P_ext": StepSignal.pulse(amplitude, 0.05, 0.2)})
    cols = {f"x{k}": res[f"x{k}"] for k in range(5)}
    cols["P_ext"] = res["P_ext"]
    cols["emg1"] = np.zeros_like(t)
    return Recording(t, cols, metadata={"amplitude": amplitude})


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("trials")
    for name, amp in zip(GOOD, (10.0, 20.0, 30.0), strict=True):
        _recording(amp).write_csv(d / f"{name}.csv")
    broken = (d / "trial_a.csv").read_text().splitlines()
    broken[10] = broken[10].replace(",", ",oops", 1)  # a cell that is not a number
    (d / "broken.csv").write_text("\n".join(broken) + "\n")
    return d


@functools.lru_cache(maxsize=1)
def _half_sample_rms() -> float:
    """RMS of (dt/2) v0 for trial_c (30 N pulse), from the zoh simulation's velocity."""
    t = np.arange(int(round(T_END / DT)) + 1) * DT
    res = simulate(Muscle(), t, {"P_ext": StepSignal.pulse(30.0, 0.05, 0.2)})
    return float(np.sqrt(np.mean((0.5 * DT * res["v0"]) ** 2)))


def _paths(folder):
    return sorted(str(p) for p in folder.glob("*.csv"))


STEPS = ["summary", "simulate", functools.partial(simulate_check, hold="foh")]


def _values(result: BatchResult) -> pd.DataFrame:
    return result.to_pandas().drop(columns=["seconds"]).set_index("name")


def _check(result: BatchResult) -> None:
    assert result.failed == ["broken"]
    bad = result["broken"]
    assert bad.error.startswith("read: RecordingError")
    assert "broken.csv, line" in bad.error and "'oops" in bad.error
    assert sorted(result.succeeded) == list(GOOD)
    df = _values(result)
    # Reference: the recordings were made by simulating the same model with zoh, so the
    # zoh simulate step reproduces the markers to rounding (CSV keeps repr floats).
    for name in GOOD:
        for k in range(5):
            assert df.loc[name, f"simulate.rms_x{k}"] < 1e-15
        assert df.loc[name, "summary.n_samples"] == 301
        assert df.loc[name, "summary.rate"] == pytest.approx(1 / DT, rel=1e-9)
    assert df.loc["trial_c", "summary.P_ext_max"] == 30.0
    # foh joins the samples of a step by a ramp over one interval, so its response is the
    # zoh response delayed by half a sample: x0_foh - x0_zoh = -(dt/2) v0 to first order
    # (measured: the two rms values agree to 1.3e-4 relative; bound 1 %).
    assert df.loc["trial_c", "simulate_check.rms_x0"] == pytest.approx(_half_sample_rms(), rel=0.01)


def test_serial(folder):
    result = process_many(_paths(folder), STEPS)
    _check(result)
    assert list(result.to_pandas().columns[:5]) == ["name", "ok", "error", "seconds", "source"]


def test_process_pool_matches_serial(folder):
    serial = process_many(_paths(folder), STEPS)
    ctx = multiprocessing.get_context("spawn")  # no fork of a threaded test process
    with ProcessPoolExecutor(2, mp_context=ctx) as pool:
        pooled = process_many(_paths(folder), STEPS, pool)
        # A step that cannot travel to another process fails its trials, by name.
        unpicklable = process_many(_paths(folder)[:2], [lambda rec: {}], pool)
    _check(pooled)
    assert unpicklable.failed == ["broken", "trial_a"]
    assert all(t.error.startswith("executor: ") for t in unpicklable)
    pd.testing.assert_frame_equal(_values(pooled), _values(serial))


def peak_force(rec: Recording) -> dict[str, float]:
    """A user's own step (a plain module-level function)."""
    return {"peak": float(np.max(rec.P_ext))}


def test_dask_matches_serial(folder):
    import distributed

    steps = [*STEPS, peak_force]
    serial = process_many(_paths(folder), steps)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        on_dask = process_many(_paths(folder), steps, client.get_executor())
    _check(on_dask)
    pd.testing.assert_frame_equal(_values(on_dask), _values(serial))
    assert _values(on_dask).loc["trial_b", "peak_force.peak"] == 20.0


def test_in_memory_recordings_progress_and_step_failure():
    recs = [_recording(5.0), _recording(7.0)]
    recs[1].columns["P_ext"][3] = np.nan  # the simulate step refuses missing inputs
    seen = []
    result = process_many(
        recs,
        ["summary", "simulate"],
        names=["one", "two"],
        progress=lambda r, i, n: seen.append((r.name, i, n)),
    )
    assert seen == [("one", 1, 2), ("two", 2, 2)]
    assert result.failed == ["two"]
    assert result["two"].error.startswith("simulate: ParameterError")
    assert result["two"].values["summary.n_samples"] == 301  # earlier steps' results kept
    assert "two" in str(result)


def test_steps_returning_a_recording_feed_the_next():
    def halve(rec):
        return Recording(rec.t, {**rec.columns, "P_ext": rec.P_ext / 2})

    result = process_many([_recording(8.0)], [halve, "summary"])
    assert result.trials[0].values["summary.P_ext_max"] == 4.0


def test_named_pairs_file_results_under_their_name():
    rec = _recording(3.0)
    result = process_many([rec], [("peak", peak_force), ("foh", STEPS[2])], names=["r"])
    assert set(result["r"].values) >= {"peak.peak", "foh.rms_x0"}
    with pytest.raises(ParameterError, match=r"steps\[0\] must be a step or a pair"):
        process_many([rec], [("a", "summary", "extra")])


def test_bad_arguments():
    rec = _recording(1.0)
    with pytest.raises(ParameterError, match=r"steps\[0\] = 'nonsense' is neither"):
        process_many([rec], ["nonsense"])
    with pytest.raises(ParameterError, match="at least one step"):
        process_many([rec], [])
    with pytest.raises(TypeError, match="single one"):
        process_many("x.csv", ["summary"])
    with pytest.raises(ParameterError, match="names has 2 entries"):
        process_many([rec], ["summary"], names=["a", "b"])
    result = process_many([rec], ["no.such.module:func"])
    assert result.failed and "cannot be loaded" in result.trials[0].error


def test_csv_fixture_reads_back(folder):
    rec = read_recording(folder / "trial_b.csv")
    assert rec.metadata["amplitude"] == "20.0"

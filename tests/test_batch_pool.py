"""The local pool of ``--jobs N``: the same table as one process (the forkserver, spawn,
and this process working alongside its workers), failures by name, the modules a worker
is given ahead of its first trial."""

from __future__ import annotations

import importlib
import os

import numpy as np
import pandas as pd
import pytest

from myochain import Muscle, simulate
from myochain.batch import process_many
from myochain.batch.builtin import BUILTIN_STEPS, worker_modules
from myochain.batch.pool import local_pool, start_method
from myochain.cli import main
from myochain.errors import ParameterError
from myochain.inputs import StepSignal
from myochain.io import Recording

STEPS = ["summary", "simulate"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Five noisy recordings (pulses of 10..50 N, 0.3 s at 1 kHz) and one unreadable."""
    d = tmp_path_factory.mktemp("pool")
    t = np.arange(301) * 1e-3
    for i, amp in enumerate((10.0, 20.0, 30.0, 40.0, 50.0)):
        res = simulate(Muscle(), t, {"P_ext": StepSignal.pulse(amp, 0.05, 0.2)})
        rng = np.random.default_rng(100 + i)
        cols = {f"x{k}": res[f"x{k}"] + rng.normal(0, 2e-5, t.size) for k in range(5)}
        Recording(t, {**cols, "P_ext": res["P_ext"]}).write_csv(d / f"trial{i}.csv")
    (d / "broken.csv").write_text("t,x0\n0,1\n0.001,abc\n")
    return d


def _paths(folder):
    return sorted(str(p) for p in folder.glob("*.csv"))


def _table(result) -> pd.DataFrame:
    return result.to_pandas().drop(columns=["seconds"]).set_index("name")


@pytest.fixture(scope="module")
def serial(folder):
    return process_many(_paths(folder), STEPS)


def test_the_serial_run_checks_the_model_and_names_the_broken_file(serial):
    assert serial.failed == ["broken"] and len(serial.succeeded) == 5
    assert "line 3, column 'x0'" in serial["broken"].error
    # The simulation of the recording's own P_ext differs from its markers by the noise
    # added (2e-5 m): the RMS of 301 samples gives it to about 1/sqrt(2 * 301) = 4 %.
    df = serial.to_pandas().set_index("name")
    assert df.loc["trial2", "simulate.rms_x0"] == pytest.approx(2e-5, rel=0.2)


# On the system's start method (the forkserver, started once and reused: the spawn method
# is that of tests/test_batch.py).
@pytest.mark.parametrize(("jobs", "work_here"), [(2, False), (1, True), (2, "startup")])
def test_pools_give_the_serial_table(folder, serial, jobs, work_here):
    with local_pool(jobs, worker_modules(STEPS)) as pool:
        pooled = process_many(_paths(folder), STEPS, pool, work_here=work_here)
    # Every value to the last bit: the same code on the same data, one BLAS thread.
    pd.testing.assert_frame_equal(_table(pooled), _table(serial))


def pid(rec: Recording) -> dict[str, int]:
    """A step: the process that ran the trial."""
    return {"id": os.getpid()}


def test_this_process_takes_trials_from_the_end(folder):
    seen: list[tuple[int, str]] = []
    with local_pool(1, worker_modules(STEPS)) as pool:
        result = process_many(
            _paths(folder)[1:],  # without the broken file: every trial gets to "pid"
            [*STEPS, pid],
            pool,
            work_here=True,
            progress=lambda trial, done, total: seen.append((done, trial.name)),
        )
    assert [d for d, _ in seen] == list(range(1, 6))  # every trial reported once, in order
    assert sorted(n for _, n in seen) == [f"trial{i}" for i in range(5)]
    here = [t.values["pid.id"] == os.getpid() for t in result]
    # The worker takes the first trials; this process the last one (the executor holds
    # only 2 trials in its queue when it is cancelled) and maybe more, from the end.
    assert not here[0] and here[-1] and here == sorted(here)
    alone = process_many(_paths(folder)[1:], STEPS)
    pd.testing.assert_frame_equal(_table(result).drop(columns="pid.id"), _table(alone))


def test_work_here_is_checked():
    with pytest.raises(ParameterError, match="work_here must be True, False or 'startup'"):
        process_many([Recording(np.arange(3.0), {})], ["summary"], None, work_here="yes")


def test_the_command_with_two_jobs_writes_the_table_of_one(folder, tmp_path, capsys):
    tables = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"jobs{jobs}" / "results.csv"
        status = main(
            ["batch", str(folder), "--steps", ",".join(STEPS), "--jobs", jobs]
            + ["--out", str(out), "--quiet"]
        )
        assert status == 1  # the broken file failed; the others went on
        text = capsys.readouterr().out
        assert "6 trial(s), 1 failed" in text and "FAILED broken: read: " in text
        tables[jobs] = pd.read_csv(out).drop(columns=["seconds"])
    pd.testing.assert_frame_equal(tables["2"], tables["1"])


def test_worker_modules_name_importable_modules_of_the_steps():
    mods = worker_modules(["summary", "smooth", ("invert", object()), "pkg.mod:func", len])
    assert mods[:3] == ["myochain.batch.run", "myochain.io.readers", "pandas"]
    assert "myochain.kinematics.estimate" in mods and "myochain.forces" in mods
    assert not any(m.startswith(("pkg", "builtins")) for m in mods)  # a user's: not preloaded
    for name in worker_modules(BUILTIN_STEPS):
        importlib.import_module(name)


def test_start_method_is_one_the_system_has():
    import multiprocessing

    assert start_method() in multiprocessing.get_all_start_methods()
    assert start_method() == ("spawn" if os.name == "nt" else "forkserver")

"""``myochain batch --jobs 2`` against one process and against the previous pool, on 8
trials of 1 kHz, 10 s each.

Each trial is a noisy stepwise-protocol recording (markers at 0.02 mm noise) written to a
temporary folder; the steps are ``summary`` and ``smooth`` (the Kalman/RTS kinematics of
the five markers), the work of ``myochain batch DIR --steps summary,smooth``. Runs side by
side, interleaved, each timed from the start of the pool to its end (worker start-up
included):

* ``1 process`` (``--jobs 1``);
* ``previous(2)``: the pool ``--jobs 2`` had before, two workers started with the
  ``spawn`` method, each importing what its trials need (one BLAS thread each);
* ``--jobs 2``: :func:`myochain.batch.pool.local_pool` now, two workers forked from a
  forkserver that imported the steps' modules once (:func:`~myochain.batch.builtin.worker_modules`).

With ``--parts startup``, the time until both workers hold the steps' modules, for both
pools. With ``--parts alternatives``, also the other schedules that were weighed: one worker and
this process taking trials from the end (``work_here=True``), and two workers with this
process working only until the first result comes back (``work_here="startup"``).

Then the commands a user runs, side by side: ``myochain batch DIR --steps summary,smooth
--quiet`` with ``--jobs 1`` and ``--jobs 2``, each a fresh interpreter (its start-up and
imports included, as the user waits for them); with ``--previous-python PY`` (the Python
of an installation with the previous pool) also that installation's ``--jobs 2``.

The CPU time of a command counts its own and that of the children it waited for: the
forkserver of ``--jobs 2`` (and its workers) outlive the command by a moment and are not
counted there; the in-process runs stop the server and count it.

Every pooled table is checked against the one-process table (every value, to the bit).
Prints the wall times (best of ``--repeats``), the speed-ups over one process and over the
previous pool, the CPU time each run used (its own and its workers'), and the load average
with every timing. On a 2-core machine the target is 1.6x for two workers; it needs the
two cores free: on a machine that other jobs keep busy the wall times say little (two
workers cannot beat one process on one free core), the CPU times still do.

Run: ``python benchmarks/bench_batch.py [--trials 8] [--repeats 3]
[--parts startup,pool,command,alternatives] [--previous-python PY]``
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np
import pandas as pd

from myochain.batch import process_many
from myochain.batch.builtin import worker_modules
from myochain.batch.pool import local_pool, start_method

STEPS = ["summary", "smooth"]


def make_trials(folder: str, n: int, seconds: float = 10.0, rate: float = 1000.0) -> list[str]:
    # Imported here: a worker imports this script (as ``__mp_main__``) to find the
    # functions it runs, and should import what a user's script would, not the simulator.
    from myochain import Muscle, MuscleParameters
    from myochain.identification import simulate_protocol, stepwise_protocol
    from myochain.io import Recording

    muscle = Muscle(MuscleParameters.paper())
    protocol = stepwise_protocol((5.0, 10.0, 15.0, 20.0, 25.0), step_duration=1.0, rate=rate)
    samples = int(round(seconds * rate)) + 1
    paths = []
    for i in range(n):
        rec = simulate_protocol(muscle, protocol, noise_sd=2e-5, rng=1000 + i)
        cut = Recording(rec.t[:samples], {k: v[:samples] for k, v in rec.columns.items()})
        path = os.path.join(folder, f"trial{i}.csv")
        cut.write_csv(path)
        paths.append(path)
    return paths


def _cpu() -> float:
    """CPU seconds (user + system) of this process and of its finished children (and
    theirs, once reaped: the forkserver's workers count when the server stops)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def timed(run) -> tuple[float, float, object]:
    """(wall s, CPU s, result): the CPU time does not depend on what else the machine runs,
    so it shows the cost of start-up imports and idle-spinning threads on a busy machine."""
    c0, t0 = _cpu(), time.perf_counter()
    out = run()
    return time.perf_counter() - t0, _cpu() - c0, out


def serial(paths):
    return process_many(paths, STEPS)


def _stop_server() -> None:
    """Stop the forkserver, so that the next pool starts (and preloads) a new one, as each
    command does (without this the later repeats would reuse a warm server), and so that
    the CPU time of the server and of its workers (its children) is counted."""
    from multiprocessing import forkserver

    forkserver._forkserver._stop()


def pool_run(jobs: int, method: str, work_here: bool | str = False, preload: bool = True):
    def run(paths):
        modules = worker_modules(STEPS) if preload else ()
        try:
            with local_pool(jobs, modules, method) as pool:
                return process_many(paths, STEPS, pool, work_here=work_here)
        finally:
            if method == "forkserver":
                _stop_server()

    return run


def _ready(modules: list[str]) -> int:
    """In a worker: import ``modules`` (present already if preloaded), then hold the
    worker a moment so that the next call goes to another one; its process id."""
    import importlib

    for m in modules:
        importlib.import_module(m)
    time.sleep(HOLD)
    return os.getpid()


HOLD = 0.25  # s


def startup(args: argparse.Namespace) -> None:
    """Time until both workers of a pool hold every module of the steps (the start-up on
    the critical path), for the previous pool (spawn) and the new one, interleaved."""
    modules = worker_modules(STEPS)
    runs = {"previous(2)": ("spawn", ()), "--jobs 2": (start_method(), modules)}
    best = {k: (np.inf, np.inf) for k in runs}
    for r in range(args.repeats):
        for name, (method, preload) in runs.items():
            load = os.getloadavg()[0]
            c0, t0 = _cpu(), time.perf_counter()
            with local_pool(2, preload, method) as pool:
                pids = {f.result() for f in [pool.submit(_ready, modules) for _ in range(2)]}
            seconds = time.perf_counter() - t0 - HOLD
            if method == "forkserver":
                _stop_server()
            used = _cpu() - c0
            best[name] = (min(best[name][0], seconds), min(best[name][1], used))
            print(
                f"repeat {r + 1}: {name:14s} ready in {seconds:5.2f} s wall, {used:5.2f} s "
                f"CPU, {len(pids)} workers (load {load:.2f} before, "
                f"{os.getloadavg()[0]:.2f} after)",
                flush=True,
            )
    print(f"\nstart-up of 2 workers with {len(modules)} modules, best of {args.repeats}:")
    for name, (seconds, used) in best.items():
        print(f"  {name:14s} {seconds:5.2f} s wall   {used:5.2f} s CPU")
    print()


class _Finished:
    """A finished command: ``ok``, its standard error, and the table it wrote."""

    def __init__(self, done: subprocess.CompletedProcess, out: str) -> None:
        self.ok = done.returncode == 0
        self._stderr = done.stderr
        self.table = pd.read_csv(out).drop(columns=["seconds"]) if self.ok else None

    def __str__(self) -> str:
        return self._stderr


def command(folder: str, jobs: int, python: str = sys.executable) -> _Finished:
    """``myochain batch folder --jobs N`` in a fresh interpreter (as a user runs it)."""
    out = os.path.join(folder, "out", f"jobs{jobs}.csv")
    argv = [python, "-m", "myochain", "batch", folder, "--steps", ",".join(STEPS)]
    argv += ["--jobs", str(jobs), "--quiet", "--out", out]
    return _Finished(subprocess.run(argv, capture_output=True, text=True), out)


def _table(result) -> pd.DataFrame:
    if isinstance(result, _Finished):
        return result.table
    return result.to_pandas().drop(columns=["seconds"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--parts",
        default="pool,command",
        help="comma-separated: startup, pool, command, alternatives",
    )
    ap.add_argument(
        "--previous-python",
        metavar="PY",
        help="Python of an installation with the previous pool, for its --jobs 2 command",
    )
    args = ap.parse_args(argv)
    parts = args.parts.split(",")
    method = start_method()
    with tempfile.TemporaryDirectory() as folder:
        paths = make_trials(folder, args.trials)
        pool_runs = {
            "1 process": serial,
            "previous(2)": pool_run(2, "spawn", preload=False),
            "--jobs 2": pool_run(2, method),
        }
        alternatives = {
            "1 process": serial,
            "--jobs 2": pool_run(2, method),
            "1 worker+here": pool_run(1, method, True),
            "2 w.+startup": pool_run(2, method, "startup"),
        }
        command_runs = {"--jobs 1": lambda _: command(folder, 1)}
        if args.previous_python:
            command_runs["previous 2"] = lambda _: command(folder, 2, args.previous_python)
        command_runs["--jobs 2"] = lambda _: command(folder, 2)
        print(f"workers start with {method}; {os.cpu_count()} cores", flush=True)
        if "startup" in parts:
            startup(args)
        for part, runs, title in [
            ("pool", pool_runs, "in one process"),
            ("alternatives", alternatives, "schedules weighed"),
            ("command", command_runs, "the command"),
        ]:
            if part in parts and not compare(args, runs, paths, title):
                return 1
    return 0


def compare(args: argparse.Namespace, runs: dict, paths: list[str], title: str) -> bool:
    """Interleaved repeats of each run; prints the best times. False if a run failed or
    its table differs from the first run's."""
    best = {k: np.inf for k in runs}
    cpu = {k: np.inf for k in runs}
    reference = None
    for r in range(args.repeats):
        for name, run in runs.items():  # interleaved: the same load for each
            load = os.getloadavg()[0]
            seconds, used, result = timed(lambda run=run: run(paths))
            if not result.ok:
                print(result, file=sys.stderr)
                return False
            table = _table(result)
            if reference is None:
                reference = table
            else:  # every value as one process computes it
                pd.testing.assert_frame_equal(table, reference)
            best[name] = min(best[name], seconds)
            cpu[name] = min(cpu[name], used)
            print(
                f"repeat {r + 1}: {name:14s} {seconds:6.1f} s wall, {used:6.1f} s CPU "
                f"(load {load:.2f} before, {os.getloadavg()[0]:.2f} after)",
                flush=True,
            )
    print(
        f"\n{title}: {args.trials} trials of 1 kHz, 10 s; steps {','.join(STEPS)}; "
        f"best of {args.repeats}; every table equal to the first run's"
    )
    names = list(best)
    base = best[names[0]]
    previous = next((best[n] for n in names if n.startswith("previous")), None)
    for name in names:
        against = "" if previous is None else f"   vs previous {previous / best[name]:4.2f}x"
        print(
            f"  {name:14s} {best[name]:6.1f} s wall   vs 1 process {base / best[name]:4.2f}x"
            f"{against}   {cpu[name]:6.1f} s CPU"
        )
    print(f"(load average when done: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)\n")
    return True


if __name__ == "__main__":
    sys.exit(main())

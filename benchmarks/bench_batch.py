"""``myochain batch --jobs 2`` against one process, on 8 trials of 1 kHz, 10 s each.

Each trial is a noisy stepwise-protocol recording (markers at 0.02 mm noise) written to a
temporary folder; the steps are ``summary`` and ``smooth`` (the Kalman/RTS kinematics of
the five markers), the work of ``myochain batch DIR --steps summary,smooth``. Three runs
side by side, each timed from the start of the pool to its end (worker start-up
included):

* one process (``--jobs 1``);
* a plain ``ProcessPoolExecutor(2)`` with the spawn method and nothing else, the obvious
  alternative (and what ``--jobs 2`` was): every worker's BLAS starts one thread per core;
* :func:`myochain.batch.pool.local_pool` (``--jobs 2`` now): one BLAS thread per worker.

Then the commands a user runs, side by side: ``myochain batch DIR --steps summary,smooth
--quiet`` with ``--jobs 1`` and ``--jobs 2``, each a fresh interpreter (its start-up and
imports included, as the user waits for them).

Prints the wall times (best of ``--repeats``), the speed-ups over one process, and the
CPU time each run used (its own and its workers'). On a 2-core machine the target is 1.6x
for two workers; it needs the two cores free: on a machine that other jobs keep busy the
wall times say little, the CPU times still do.

Run: ``python benchmarks/bench_batch.py [--trials 8] [--repeats 3] [--parts pool,command]``
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from myochain import Muscle, MuscleParameters
from myochain.batch import process_many
from myochain.batch.pool import local_pool
from myochain.identification import simulate_protocol, stepwise_protocol
from myochain.io import Recording

STEPS = ["summary", "smooth"]


def make_trials(folder: str, n: int, seconds: float = 10.0, rate: float = 1000.0) -> list[str]:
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
    """CPU seconds (user + system) of this process and of its finished children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def timed(run) -> tuple[float, float, object]:
    """(wall s, CPU s, result): the CPU time does not depend on what else the machine runs,
    so it shows the cost of idle-spinning BLAS threads even on a busy machine."""
    c0, t0 = _cpu(), time.perf_counter()
    out = run()
    return time.perf_counter() - t0, _cpu() - c0, out


def serial(paths):
    return process_many(paths, STEPS)


def plain_pool(paths):
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        return process_many(paths, STEPS, pool)


def tuned_pool(paths):
    with local_pool(2) as pool:
        return process_many(paths, STEPS, pool)


class _Finished:
    """A finished command: ``ok`` and its standard error."""

    def __init__(self, done: subprocess.CompletedProcess) -> None:
        self.ok = done.returncode == 0
        self._stderr = done.stderr

    def __str__(self) -> str:
        return self._stderr


def command(folder: str, jobs: int) -> _Finished:
    """``myochain batch folder --jobs N`` in a fresh interpreter (as a user runs it)."""
    argv = [sys.executable, "-m", "myochain", "batch", folder, "--steps", ",".join(STEPS)]
    argv += ["--jobs", str(jobs), "--quiet", "--out", os.path.join(folder, f"jobs{jobs}.out")]
    return _Finished(subprocess.run(argv, capture_output=True, text=True))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--parts", default="pool,command", help="comma-separated: pool, command")
    args = ap.parse_args(argv)
    parts = args.parts.split(",")
    with tempfile.TemporaryDirectory() as folder:
        paths = make_trials(folder, args.trials)
        pool_runs = {"1 process": serial, "plain pool(2)": plain_pool, "local_pool(2)": tuned_pool}
        command_runs = {
            "--jobs 1": lambda _: command(folder, 1),
            "--jobs 2": lambda _: command(folder, 2),
        }
        if "pool" in parts and not compare(args, pool_runs, paths, "in one process"):
            return 1
        if "command" in parts and not compare(args, command_runs, paths, "the command"):
            return 1
    return 0


def compare(args: argparse.Namespace, runs: dict, paths: list[str], title: str) -> bool:
    """Interleaved repeats of each run; prints the best times. False if a run failed."""
    best = {k: np.inf for k in runs}
    cpu = {k: np.inf for k in runs}
    for r in range(args.repeats):
        for name, run in runs.items():  # interleaved: the same load for each
            seconds, used, result = timed(lambda run=run: run(paths))
            if not result.ok:
                print(result, file=sys.stderr)
                return False
            best[name] = min(best[name], seconds)
            cpu[name] = min(cpu[name], used)
            print(
                f"repeat {r + 1}: {name:14s} {seconds:6.1f} s wall, {used:6.1f} s CPU",
                flush=True,
            )
    print(
        f"\n{title}: {args.trials} trials of 1 kHz, 10 s; steps {','.join(STEPS)}; "
        f"best of {args.repeats}"
    )
    base = next(iter(best.values()))
    for name, seconds in best.items():
        print(
            f"  {name:14s} {seconds:6.1f} s wall   speed-up {base / seconds:4.2f}x   "
            f"{cpu[name]:6.1f} s CPU"
        )
    print(f"(load average when done: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)\n")
    return True


if __name__ == "__main__":
    sys.exit(main())

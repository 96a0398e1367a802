"""Fast simulation path against ``control.forced_response`` on the same system and input.

Random piecewise-constant inputs on all seven channels, dt = 1e-4 s, N = 1e4, 1e5, 1e6.
Both are run with linear interpolation between samples (``hold="foh"`` is
forced_response's convention), so the results must agree to rounding. Prints the wall
time of each (best of ``REPEATS``), the speed ratio and the maximum relative difference
(max |ours - control| / max |control| per signal, worst signal).

Run: ``python benchmarks/bench_simulate.py``
"""

from __future__ import annotations

import sys
import time

import control
import numpy as np

from myochain import Muscle, simulate
from myochain.signals import INPUTS

REPEATS = 3


def best_time(func, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = func()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(sizes=(10_000, 100_000, 1_000_000)) -> int:
    muscle = Muscle()
    rng = np.random.default_rng(2010)
    dt = 1e-4
    print(
        f"{'N':>9} {'myochain [s]':>13} {'forced_response [s]':>20} {'ratio':>7} {'max rel diff':>13}"
    )
    for N in sizes:
        t = np.arange(N) * dt
        U = np.repeat(rng.normal(scale=5.0, size=(7, N // 100 + 1)), 100, axis=1)[:, :N]
        inputs = dict(zip(INPUTS, U, strict=True))
        simulate(muscle, t[:16], inputs={k: v[:16] for k, v in inputs.items()}, hold="foh")  # warm
        ours_t, ours = best_time(
            lambda t=t, inputs=inputs: simulate(muscle, t, inputs, hold="foh"), REPEATS
        )
        ref_t, ref = best_time(
            lambda t=t, U=U: control.forced_response(muscle.ss, t, U),
            REPEATS if N < 1_000_000 else 1,
        )
        scale = np.max(np.abs(ref.y), axis=1)
        scale[scale == 0] = 1.0
        diff = np.max(np.max(np.abs(ours.y - ref.y), axis=1) / scale)
        print(f"{N:>9d} {ours_t:>13.4f} {ref_t:>20.4f} {ref_t / ours_t:>7.1f} {diff:>13.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

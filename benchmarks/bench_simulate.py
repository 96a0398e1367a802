"""Fast simulation path against ``control.forced_response``, warm and cold.

Random piecewise-constant inputs on all seven channels, dt = 1e-4 s, N = 1e4, 1e5, 1e6.
Both are run with linear interpolation between samples (``hold="foh"`` is
forced_response's convention), so the results must agree to rounding.

* **warm**: repeated calls in this process (best of ``REPEATS``), the maximum relative
  difference (max |ours - control| / max |control| per signal, worst signal) and the
  speed ratio;
* **cold**: the first call in a fresh Python process (best of ``COLD_REPEATS`` fresh
  processes; the model, its ``StateSpace`` and the inputs are built before the clock
  starts, the discretisation of the model is part of the call). For myochain the clock
  stops when the states and markers are in hand (``result.x``, ``result["x0"]``); the
  first access to all 19 outputs (``result.y``) is timed after it, and the repeated
  calls in the same process give the warm time of the cold/warm ratio (side by side).
  ``forced_response`` is run cold in its own fresh process.

Most of a cold call is the first touch of fresh memory, so the cold/warm ratio of
myochain is the figure to watch: a first call should cost at most twice a repeated one.

Run: ``python benchmarks/bench_simulate.py [--quick]`` (``--quick``: N up to 1e5).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

REPEATS = 3
COLD_REPEATS = 3
DT = 1e-4


def _problem(N: int):  # noqa: ANN202
    from myochain import Muscle
    from myochain.signals import INPUTS

    rng = np.random.default_rng(2010)
    t = np.arange(N) * DT
    U = np.repeat(rng.normal(scale=5.0, size=(7, N // 100 + 1)), 100, axis=1)[:, :N].copy()
    return Muscle(), t, U, dict(zip(INPUTS, U, strict=True))


def _cold_child(which: str, N: int) -> None:
    """Body of a fresh process: time the first call, then repeated ones; print seconds."""
    import control

    from myochain import simulate

    muscle, t, U, inputs = _problem(N)
    ss = muscle.ss
    if which == "control":
        t0 = time.perf_counter()
        control.forced_response(ss, t, U)
        print(f"{time.perf_counter() - t0!r}")
        return

    def call():  # noqa: ANN202
        result = simulate(muscle, t, inputs, hold="foh")
        _ = result.x, result["x0"], result["x4"]
        return result

    t0 = time.perf_counter()
    result = call()
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    _ = result.y
    then_y = time.perf_counter() - t0
    del result
    warm, _ = best_time(call, REPEATS)
    print(f"{first!r} {then_y!r} {warm!r}")


def cold(which: str, N: int, repeats: int) -> list[float]:
    """Best of ``repeats`` fresh processes (by the first call): the child's timings in s."""
    best: list[float] | None = None
    for _ in range(repeats):
        out = subprocess.run(
            [sys.executable, __file__, "--cold-child", which, str(N)],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.split()
        times = [float(v) for v in out]
        if best is None or times[0] < best[0]:
            best = times
    assert best is not None
    return best


def best_time(func, repeats):  # noqa: ANN001, ANN201
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = func()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(sizes=(10_000, 100_000, 1_000_000)) -> int:  # noqa: ANN001
    import control

    from myochain import simulate

    print(
        f"{'N':>9} {'warm [s]':>9} {'f_r warm [s]':>13} {'ratio':>6} {'max rel diff':>13} | "
        f"{'cold [s]':>9} {'then .y [s]':>12} {'cold/warm':>10} {'f_r cold [s]':>13} {'ratio':>6}"
    )
    for N in sizes:
        muscle, t, U, inputs = _problem(N)
        simulate(muscle, t[:16], inputs={k: v[:16] for k, v in inputs.items()}, hold="foh")

        def ours(t=t, inputs=inputs, muscle=muscle):  # noqa: ANN001, ANN202
            r = simulate(muscle, t, inputs, hold="foh")
            _ = r.x, r["x0"], r["x4"]
            return r

        warm, res = best_time(ours, REPEATS)
        ref_warm, ref = best_time(
            lambda t=t, U=U, muscle=muscle: control.forced_response(muscle.ss, t, U),
            REPEATS if N < 1_000_000 else 1,
        )
        scale = np.max(np.abs(ref.y), axis=1)
        scale[scale == 0] = 1.0
        diff = np.max(np.max(np.abs(res.y - ref.y), axis=1) / scale)
        del res, ref, muscle, t, U, inputs
        first, then_y, warm_child = cold("myochain", N, COLD_REPEATS)
        (ref_cold,) = cold("control", N, COLD_REPEATS if N < 1_000_000 else 1)
        print(
            f"{N:>9d} {warm:>9.4f} {ref_warm:>13.4f} {ref_warm / warm:>6.1f} {diff:>13.2e} | "
            f"{first:>9.4f} {then_y:>12.4f} {first / warm_child:>10.2f} {ref_cold:>13.4f} "
            f"{ref_cold / first:>6.1f}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--cold-child":
        _cold_child(sys.argv[2], int(sys.argv[3]))
        sys.exit(0)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N up to 1e5 only")
    args = parser.parse_args()
    sys.exit(main((10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)))

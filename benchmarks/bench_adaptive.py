"""The adaptive kinematics smoother against the stationary fast path, side by side.

(a) One marker of 1e4 samples at 1 kHz (a release of a spring-mass with 0.1 % noise):
    ``estimate_kinematics(model="white-snap")`` (noise levels by maximum likelihood, the
    steady-state fast path), ``model="adaptive"`` (per-interval intensities) and the
    default ``model="select"`` (every model fitted to both halves, then averaged): best of
    3 wall-clock times and the ratios to the stationary path.
(b) 5 markers x 1e5 samples at 1 kHz, ``model="adaptive"`` against
    ``model="white-snap"``, one run each (``--quick`` leaves it out). Targets: (b) in at
    most 30 s, and ``adaptive`` at most 10 times the stationary path in (a).

Run from the repository root: ``python benchmarks/bench_adaptive.py [--quick]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from myochain.kinematics import estimate_kinematics


def _record(n_markers: int, N: int, fs: float = 1000.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(N) / fs
    rng = np.random.default_rng(0)
    k, c, x0 = 900.0, 6.0, 0.02
    rows = []
    for i in range(n_markers):
        tr = 0.3 + 0.1 * i
        w, z = np.sqrt(k), c / (2 * np.sqrt(k))
        wd = w * np.sqrt(1 - z * z)
        tau = np.maximum(t - tr, 0.0)
        x = np.exp(-z * w * tau) * (x0 * np.cos(wd * tau) + z * w * x0 / wd * np.sin(wd * tau))
        rows.append(x + 1e-3 * np.ptp(x) * rng.standard_normal(N))
    return t, np.vstack(rows)


def _best_of(fn, repeat: int = 3) -> float:  # noqa: ANN001
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="leave out 5 markers x 1e5")
    args = parser.parse_args()
    t, Z = _record(1, 10_000)
    times = {
        m: _best_of(lambda m=m: estimate_kinematics(t, Z, model=m))
        for m in ("white-snap", "adaptive", "select")
    }
    base = times["white-snap"]
    print("(a) 1 marker x 1e4 samples, best of 3")
    for m, s in times.items():
        print(f"    {m:12s} {s:8.3f} s   ratio to white-snap fast path {s / base:6.1f}")
    if not args.quick:
        t, Z = _record(5, 100_000)
        big = {}
        for m in ("white-snap", "adaptive"):
            t0 = time.perf_counter()
            estimate_kinematics(t, Z, model=m)
            big[m] = time.perf_counter() - t0
        print("(b) 5 markers x 1e5 samples, one run")
        for m, s in big.items():
            print(f"    {m:12s} {s:8.1f} s   ratio to white-snap {s / big['white-snap']:6.1f}")
    print(
        f"targets: adaptive on (b) {big['adaptive'] if not args.quick else float('nan'):.1f} s "
        f"(at most 30 s); adaptive / white-snap on (a) {times['adaptive'] / base:.1f} (at most 10)"
    )


if __name__ == "__main__":
    main()

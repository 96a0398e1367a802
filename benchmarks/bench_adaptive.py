"""The adaptive kinematics smoother against the stationary fast path, side by side.

(a) One marker of 1e4 samples at 1 kHz (a release of a spring-mass with 0.1 % noise):
    ``estimate_kinematics(model="white-snap")`` (noise levels by maximum likelihood, the
    steady-state fast path), ``model="adaptive"`` (per-interval intensities) and the
    default ``model="select"`` (every model fitted to both halves, then averaged): best of
    3 wall-clock times and the ratios to the stationary path.
(b) With ``--full``: 5 markers x 1e5 samples, ``model="adaptive"``, one run.

Run from the repository root: ``python benchmarks/bench_adaptive.py [--full]``.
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
    parser.add_argument("--full", action="store_true", help="also 5 markers x 1e5 samples")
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
    if args.full:
        t, Z = _record(5, 100_000)
        t0 = time.perf_counter()
        estimate_kinematics(t, Z, model="adaptive")
        print(f"(b) 5 markers x 1e5 samples, adaptive: {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()

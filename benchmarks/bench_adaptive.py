"""The adaptive kinematics smoother against the stationary fast path, side by side.

(a) One marker of 1e4 samples at 1 kHz (a release of a spring-mass with 0.1 % noise):
    ``estimate_kinematics(model="white-snap")`` (noise levels by maximum likelihood, the
    steady-state fast path), ``model="adaptive"`` (per-interval intensities) and the
    default ``model="select"`` (every model fitted to both halves, then averaged): best of
    3 wall-clock times and the ratios to the stationary path (one thread: records this
    short are not shared among threads).
(b) 5 markers x 1e5 samples at 1 kHz, ``model="adaptive"`` against
    ``model="white-snap"``, and ``model="adaptive"`` with the markers in one thread
    instead of one thread per core, best of ``--repeat`` runs each (``--quick`` leaves
    (b) out); the CPU time over the wall time shows how far the threads overlap.
    Targets: (b) in at most 30 s, and ``adaptive`` at most 10 times the stationary path
    in (a). The load average is printed: the machine may be shared.
(c) The refined mean against the plain banded solve, side by side: at the stationary
    white-snap fit of the records of (a) and (b) (one marker; the noise is 4e6 and 5e7
    times the process variance of one sample there) and of a load step at 500 Hz in 1 %
    noise (6e8), the largest distance of either from the Kalman-RTS smoother's means at
    the same noise levels (in posterior sd, position to acceleration) and the time of one
    solve of each, best of 5.

Run from the repository root: ``python benchmarks/bench_adaptive.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import time
from unittest import mock

import numpy as np

import myochain.estimation.adaptive as adaptive
from myochain.kinematics import estimate_kinematics, pool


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


def _best_of(fn, repeat: int = 3) -> tuple[float, float]:  # noqa: ANN001
    """Best wall time and the CPU time (all threads) of that run, s."""
    best = (np.inf, np.nan)
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall = time.perf_counter() - t0
        if wall < best[0]:
            best = (wall, time.process_time() - c0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="leave out 5 markers x 1e5")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each case in (b)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    t, Z = _record(1, 10_000)
    times = {
        m: _best_of(lambda m=m: estimate_kinematics(t, Z, model=m))[0]
        for m in ("white-snap", "adaptive", "select")
    }
    base = times["white-snap"]
    print("(a) 1 marker x 1e4 samples, best of 3")
    for m, s in times.items():
        print(f"    {m:18s} {s:8.3f} s   ratio to white-snap fast path {s / base:6.1f}")
    big = {}
    if not args.quick:
        t, Z = _record(5, 100_000)
        runs = {
            "white-snap": lambda: estimate_kinematics(t, Z, model="white-snap"),
            "adaptive": lambda: estimate_kinematics(t, Z, model="adaptive"),
        }

        def one_thread() -> None:
            with mock.patch.object(pool, "cores", lambda: 1):
                estimate_kinematics(t, Z, model="adaptive")

        runs["adaptive, 1 thread"] = one_thread
        print(f"(b) 5 markers x 1e5 samples, best of {args.repeat}")
        for m, fn in runs.items():
            big[m], cpu = _best_of(fn, args.repeat)
            print(
                f"    {m:20s} {big[m]:8.1f} s   ratio to white-snap {big[m] / big['white-snap']:6.1f}"
                f"   CPU / wall {cpu / big[m]:4.2f}"
            )
        ratio = big["adaptive, 1 thread"] / big["adaptive"]
        print(f"    threads: {ratio:.2f} times faster than one thread")
        print(f"load average {os.getloadavg()[0]:.2f}")
    print(
        f"targets: adaptive on (b) {big.get('adaptive', float('nan')):.1f} s (at most 30 s); "
        f"adaptive / white-snap on (a) {times['adaptive'] / base:.1f} (at most 10)"
    )
    refinement()


def _load_step() -> tuple[np.ndarray, np.ndarray]:
    """Marker x1 of a heavy muscle under a load step, 500 Hz, 1 % noise (the test set's)."""
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    from _transients import transient

    t, z, _, _ = transient("force step", 500, 1e-2)
    return t, z


def refinement() -> None:
    print("(c) one solve at the stationary white-snap fit: refined mean against the plain one")
    records = {"(a) 1e4 at 1 kHz": _record(1, 10_000), "load step 500 Hz": _load_step()}
    records["(b) 1e5 at 1 kHz"] = _record(1, 100_000)
    for label, (t, Z) in records.items():
        z = np.atleast_2d(Z)[0]
        kal = estimate_kinematics(t, z, model="white-snap")
        chain = adaptive._Chain(t, z, 4)
        lam = np.full(t.size - 1, kal.intensity[0] * chain.h**7)
        r = kal.noise_sd[0] ** 2
        ref = (kal.position[0], kal.velocity[0], kal.acceleration[0])
        sds = (kal.sd_position[0], kal.sd_velocity[0], kal.sd_acceleration[0])
        row = []
        for steps in (0, adaptive.REFINE_STEPS):
            with mock.patch.object(adaptive, "REFINE_STEPS", steps):
                wall, _ = _best_of(lambda c=chain, q=lam, v=r: c.solve(q, v), 5)
                mu = chain.solve(lam, r)["mu"].T[:3] * chain.scale[:3, None]
            mu[0] += chain.offset
            dev = max(
                float(np.max(np.abs(m - e) / s)) for m, e, s in zip(mu, ref, sds, strict=True)
            )
            row.append((dev, wall))
        (d0, w0), (d1, w1) = row
        print(
            f"    {label:18s} plain {d0:9.2e} sd {1e3 * w0:7.1f} ms   refined {d1:9.2e} sd "
            f"{1e3 * w1:7.1f} ms   time ratio {w1 / w0:4.2f}"
        )


if __name__ == "__main__":
    main()

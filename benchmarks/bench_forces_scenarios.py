"""Benchmark: the joint force estimator on six kinds of force pattern, each record its own noise.

Run: ``python benchmarks/bench_forces_scenarios.py [--seeds 4] [--noises 2] [--jobs 2]``

What a recording determines depends on the pattern of the forces, so the joint estimator
is measured here over patterns it was not built on, with random sizes and times per seed:

* ``bursts``: one smooth (raised-cosine) burst per active part, balanced;
* ``steps``: one box per active part and a box of ``P_ext``, balanced;
* ``ramps``: one ramp per active part and a ramp of ``P_ext``, balanced;
* ``5hz``, ``20hz``: a sinusoid per active part on an offset, a box of ``P_ext``;
* ``unbalanced``: a box of each of the six element forces and of ``P_ext``, their times
  jittered by 10 ms.

Each pattern on two muscles (the paper's and one of other stiffness, damping and masses),
0.5 s at 1 kHz, simulated exactly (zero-order hold), 0.02 mm white marker noise. Every
record gets its own noise draw, seeded by the pattern, the muscle, the seed and the draw:
records that share a noise array share its errors, and their pooled figures count fewer
draws than records. ``joint_estimate`` runs with all defaults and the true parameters.

Printed per pattern and muscle: the pooled share of samples inside the 95 % band of each
nodal force (the target is 0.90-0.99), the worst NRMSE (RMSE over the true force's range,
%) of each, the number of records with a force covered below 0.85, and the mean time per
record.
"""

from __future__ import annotations

import argparse
import os
import time
import zlib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from myochain import Muscle, MuscleParameters, simulate
from myochain.forces import joint_estimate

DT = 1e-3  # s
DURATION = 0.5  # s
NOISE_SD = 2e-5  # m
#: A muscle other than the paper's: stiffer tendons, other damping and masses.
OTHER = MuscleParameters(
    K=[24000, 4500, 2000, 4000, 36000],
    L=[2400, 450, 200, 400, 3600],
    m=[5e-5, 0.01, 0.07, 0.012, 1.5e-4],
)
PATTERNS = ("bursts", "steps", "ramps", "5hz", "20hz", "unbalanced")
Signal = Callable[[np.ndarray], np.ndarray]


def _balanced(p1: Signal, p2: Signal, p3: Signal, p_ext: Signal) -> dict[str, Signal]:
    return {"P_ext": p_ext, "P11": p1, "P12": p1, "P21": p2, "P22": p2, "P31": p3, "P32": p3}


def _box(a: float, b: float, h: float) -> Signal:
    return lambda t: h * ((t >= a) & (t < b))


def inputs(pattern: str, rng: np.random.Generator) -> dict[str, Signal]:
    """The input signals (N, functions of t in s) of one record of ``pattern``."""
    u = rng.uniform
    if pattern == "bursts":

        def burst(c: float, w: float, h: float) -> Signal:
            return lambda t: (
                h
                * np.where(np.abs(t - c) < w / 2, 0.5 * (1 + np.cos(2 * np.pi * (t - c) / w)), 0.0)
            )

        p_ext = _box(0.05, u(0.3, 0.45), 10.0)
        return _balanced(
            burst(u(0.1, 0.2), u(0.1, 0.2), u(3, 8)),
            burst(u(0.2, 0.3), u(0.1, 0.2), u(4, 9)),
            burst(u(0.3, 0.4), u(0.1, 0.2), u(2, 6)),
            p_ext,
        )
    if pattern == "steps":
        return _balanced(
            _box(u(0.06, 0.1), u(0.3, 0.35), u(3, 7)),
            _box(u(0.12, 0.16), u(0.38, 0.42), u(5, 9)),
            _box(u(0.2, 0.24), u(0.44, 0.47), u(2, 5)),
            _box(0.05, u(0.2, 0.28), u(10, 20)),
        )
    if pattern == "ramps":

        def ramp(a: float, b: float, h: float) -> Signal:
            return lambda t: h * np.clip((t - a) / (b - a), 0.0, 1.0)

        return _balanced(
            ramp(u(0.05, 0.1), u(0.3, 0.4), u(3, 7)),
            ramp(u(0.1, 0.15), u(0.35, 0.45), u(4, 9)),
            ramp(u(0.15, 0.2), u(0.4, 0.48), u(2, 5)),
            ramp(0.0, u(0.3, 0.5), u(5, 15)),
        )
    if pattern in ("5hz", "20hz"):
        f = 5.0 if pattern == "5hz" else 20.0
        ph = rng.uniform(0, 2 * np.pi, 3)

        def sine(mean: float, amp: float, phase: float) -> Signal:
            return lambda t: mean + amp * np.sin(2 * np.pi * f * t + phase)

        return _balanced(
            sine(4, 3, ph[0]), sine(8, 5, ph[1]), sine(3, 2, ph[2]), _box(0.1, 0.3, 10.0)
        )
    if pattern == "unbalanced":

        def j(a: float) -> float:
            return a + u(-0.01, 0.01)

        return {
            "P_ext": _box(j(0.05), j(0.25), 20.0),
            "P11": _box(j(0.08), j(0.35), u(4, 8)),
            "P12": _box(j(0.1), j(0.4), u(2, 4)),
            "P21": _box(j(0.12), j(0.45), u(7, 11)),
            "P22": _box(j(0.18), j(0.33), u(4, 8)),
            "P31": _box(j(0.22), j(0.47), u(3, 5)),
            "P32": _box(j(0.27), j(0.42), u(5, 9)),
        }
    raise ValueError(f"pattern must be one of {PATTERNS}, got {pattern!r}")


def record(pattern: str, muscle: str, seed: int, draw: int) -> dict[str, object]:
    """One record's coverage (4,), NRMSE (4,) and time (s)."""
    tag = zlib.crc32(f"{pattern}/{muscle}".encode())
    params = Muscle().params if muscle == "paper" else OTHER
    t = np.arange(round(DURATION / DT)) * DT
    sig = inputs(pattern, np.random.default_rng([seed, tag]))
    sim = simulate(Muscle(params), t, {k: f(t) for k, f in sig.items()})
    X = np.vstack([sim[f"x{k}"] for k in range(5)])
    noise = np.random.default_rng([seed, tag, draw, 1]).standard_normal(X.shape)
    F = sim.muscle.nodal_force_matrix @ sim.u
    t0 = time.perf_counter()
    est = joint_estimate(Muscle(params), t, X + NOISE_SD * noise, sim["P_ext"])
    elapsed = time.perf_counter() - t0
    inside = np.mean(np.abs(est.forces - F) <= 1.96 * est.sd, axis=1)
    nrmse = np.sqrt(np.mean((est.forces - F) ** 2, axis=1)) / np.ptp(F, axis=1)
    return {"cov": inside, "nrmse": nrmse, "time": elapsed}


def _run(args: tuple[str, str, int, int]) -> tuple[tuple[str, str, int, int], dict]:
    return args, record(*args)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4, help="random patterns per kind and muscle")
    ap.add_argument("--noises", type=int, default=2, help="noise draws per pattern")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    opts = ap.parse_args()
    cases = [
        (p, m, s, d)
        for p in PATTERNS
        for m in ("paper", "other")
        for s in range(opts.seeds)
        for d in range(opts.noises)
    ]
    with ProcessPoolExecutor(opts.jobs) as pool:
        results = dict(pool.map(_run, cases))
    n = opts.seeds * opts.noises
    print(f"joint_estimate, all defaults: {n} records per row (0.5 s at 1 kHz, 0.02 mm)")
    print(f"{'pattern':11s} {'muscle':6s} {'coverage f1..f4':>27s}   {'worst NRMSE % f1..f4':>23s}")
    for p in PATTERNS:
        for m in ("paper", "other"):
            rows = [r for (pp, mm, _, _), r in results.items() if (pp, mm) == (p, m)]
            cov = np.mean([r["cov"] for r in rows], axis=0)
            worst = 100 * np.max([r["nrmse"] for r in rows], axis=0)
            low = sum(float(np.min(r["cov"])) < 0.85 for r in rows)
            sec = np.mean([r["time"] for r in rows])
            print(
                f"{p:11s} {m:6s} {' '.join(f'{c:6.3f}' for c in cov)}   "
                f"{' '.join(f'{w:5.1f}' for w in worst)}   below 0.85: {low:2d}/{len(rows)}"
                f"   {sec:.2f} s per record"
            )


if __name__ == "__main__":
    main()

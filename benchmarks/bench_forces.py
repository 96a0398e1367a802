"""Benchmark: internal forces from a noisy figure-C recording, and the joint estimator's speed.

Run: ``python benchmarks/bench_forces.py [--seeds 5] [--samples 1000000]``

Part 1, accuracy. Figure C simulated at dt = 1e-5 s, markers sampled at 1 kHz with white
noise of sd 0.02 mm (seeded). NRMSE = RMSE / (max - min) of the true force, per nodal
force, for each method:

* joint (default): element basis (P1, P2, P3, imbalance), ML intensities, step detection;
* joint, nodal basis, with step detection;
* joint without step detection (ML random walk per component), both bases;
* plain random walk: nodal basis, one hand-picked intensity (100 N^2/s), no steps;
* balanced / unbalanced algebra (eqs. 5, 7) on the kinematics estimator's derivatives.

Part 2, speed. The joint estimator on a 1e6-sample record (figure C repeated), with
maximum likelihood on the first 5000 samples (steps true and found, NRMSE, 95 % band
coverage), and with given intensities; filterpy's
KalmanFilter loop and rts_smoother timed on 2000 samples and scaled to the same length.

Part 3, gaps. The default joint estimate (ML intensities, step detection) of a 1 s and a
5 s record at 1 kHz (figure-C forces repeated every 0.5 s, 0.02 mm noise) with one 50 ms
gap in marker x2, between two load steps and starting at one, side by side with the same
record without the gap: the ratio of the best wall times and of the best CPU times (of
5; the CPU time is the process's own, whatever else the machine runs), and the median
of the ratios of the 5 pairs run back to back, in alternating order ("paired": on a
shared machine, identical runs of one record spread by up to a half over tens of
seconds, and a pair shares its moment); the filter runs of each estimate and the
nodal-force NRMSE. Before the estimation core, such a gap switched the whole record to
the time-varying loop with step detection off (1 s: 5 s -> 62 s; 5 s: 100 s).

Part 4, window. The exact window after a gap (the longest of the joint estimate of a 5 s
record of the paper's muscle with a 50 ms gap in x4, where a slow pole keeps the windows
open for seconds): its plan in the factored form ``M_j = Z C_j Z'`` against the general solve ``(I + D0 O_j)^-1 D0``
of the same plan, side by side (best of the repeats), and their largest difference.

Part 5, dropouts. One log-likelihood evaluation of the joint model (what its
maximum-likelihood fit repeats some 250 times) on a 2 s figure-C record at 1 kHz with 5 % of
each marker's samples missing at random: the run that keeps only the likelihood (the gaps
in the tight time-varying loop) against the same run keeping the filtered means (the
general path: the loop through each gap, the closed form between gaps), side by side (best
of the repeats), their difference, and the complete record's evaluation for scale.
"""

from __future__ import annotations

import argparse
import contextlib
import time

import numpy as np

from myochain import Muscle, figure_c, simulate
from myochain.estimation import steady_state
from myochain.forces import JointOptions, invert, joint, joint_estimate
from myochain.forces.joint import augmented_model
from myochain.inputs import figure_c_inputs
from myochain.presets import figure_c_recording
from myochain.signals import NODAL_FORCES


def nrmse(truth: np.ndarray, est: np.ndarray) -> float:
    """RMSE / (max - min) of the true force."""
    return float(np.sqrt(np.mean((est - truth) ** 2)) / (truth.max() - truth.min()))


def accuracy(seeds: int) -> None:
    muscle = Muscle()
    fine = figure_c()
    methods = {
        "joint (element, steps)": ("joint", JointOptions()),
        "joint (nodal, steps)": ("joint", JointOptions(basis="nodal")),
        "joint (element, no steps)": ("joint", JointOptions(jumps=False)),
        "joint (nodal, no steps)": ("joint", JointOptions(basis="nodal", jumps=False)),
        "plain RW q=100 N^2/s": (
            "joint",
            JointOptions(basis="nodal", jumps=False, intensity=(100.0,) * 4),
        ),
        "balanced (eq. 5)": ("balanced", None),
        "unbalanced (eq. 7)": ("unbalanced", None),
    }
    table = {m: [] for m in methods}
    times = {m: [] for m in methods}
    from myochain.kinematics import estimate_kinematics

    for seed in range(seeds):
        rec, truth = figure_c_recording(fine, np.random.default_rng(1000 + seed))
        kin = estimate_kinematics(rec.t, rec.markers)
        for name, (model, opts) in methods.items():
            t0 = time.perf_counter()
            res = invert(
                muscle, rec, model, joint_options=opts, kinematics=kin, kernel_residual=False
            )
            times[name].append(time.perf_counter() - t0)
            table[name].append([nrmse(truth[n], res[n]) for n in NODAL_FORCES])
    print(f"Figure C, 1 kHz, marker noise 0.02 mm, {seeds} seeds: NRMSE [%] mean (max)")
    print(f"{'method':28s}" + "".join(f"{n:>15s}" for n in NODAL_FORCES) + "   time [s]")
    for name in methods:
        a = 100 * np.array(table[name])
        cells = "".join(f"{m:8.2f} ({x:5.2f})" for m, x in zip(a.mean(0), a.max(0), strict=True))
        print(f"{name:28s}{cells}   {np.mean(times[name]):.2f}")


def speed(n_samples: int) -> None:
    muscle = Muscle()
    dt = 1e-3
    t = np.arange(n_samples) * dt
    period = 0.5
    base = figure_c_inputs()
    inputs = {k: (lambda tt, f=f: f(np.mod(tt, period))) for k, f in base.items()}
    sim = simulate(muscle, t, inputs)
    rng = np.random.default_rng(7)
    Y = sim.y[:5] + 2e-5 * rng.standard_normal((5, n_samples))
    P = sim["P_ext"]
    f_true = muscle.nodal_force_matrix @ sim.u
    print(f"\nJoint estimator on {n_samples} samples (figure C repeated, 1 kHz):")
    t0 = time.perf_counter()
    est = joint_estimate(muscle, t, Y, P)
    t_ml = time.perf_counter() - t0
    err = [nrmse(f_true[i], est.forces[i]) for i in range(4)]
    true = np.flatnonzero(np.abs(np.diff(f_true, axis=1)).max(axis=0) > 1e-6) + 1
    found = np.array([s.sample for s in est.steps])
    false = int((np.abs(found[:, None] - true[None, :]).min(axis=1) > 3).sum())
    cover = np.mean(np.abs(est.forces - f_true) <= 1.96 * est.sd, axis=1)
    print(
        f"  ML (first 5000 samples) + step detection + smoother: {t_ml:.2f} s, "
        f"{len(est.jumps)} steps ({true.size} true, {false} more than 3 samples from one), "
        "NRMSE [%] "
        + " ".join(f"{100 * e:.2f}" for e in err)
        + ", 95 % band coverage "
        + " ".join(f"{c:.2f}" for c in cover)
    )
    t0 = time.perf_counter()
    est2 = joint_estimate(
        muscle, t, Y, P, intensity=est.intensity, noise_sd=est.noise_sd, jumps=False
    )
    t_fix = time.perf_counter() - t0
    print(f"  given intensities, no step detection (filter + smoother): {t_fix:.2f} s")
    del est2
    # filterpy reference loop on a short piece, scaled
    from filterpy.kalman import KalmanFilter

    model = augmented_model(muscle, dt, "element")
    Q = model.Q(est.intensity)
    R = est.noise_sd**2 * np.eye(5)
    ss = steady_state(model.state_space(est.intensity, est.noise_sd**2))
    n_ref = 2000
    kf = KalmanFilter(dim_x=14, dim_z=5, dim_u=5)
    kf.F, kf.H, kf.Q, kf.R, kf.B = model.F, model.H, Q, R, model.Gu
    kf.x, kf.P = np.zeros(14), ss.P.copy()
    U = model.inputs(P[:n_ref], [])
    t0 = time.perf_counter()
    xs, Ps = [], []
    for k in range(n_ref):
        kf.predict(u=U[:, k])
        kf.update(Y[:, k])
        xs.append(kf.x.copy())
        Ps.append(kf.P.copy())
    t_filter = time.perf_counter() - t0
    t0 = time.perf_counter()
    # filterpy's smoother inverts the predicted covariance, singular along the flushed fast
    # modes: it overflows here (timed anyway); the steady-state route uses a pseudo-inverse
    with np.errstate(all="ignore"):
        kf.rts_smoother(np.array(xs), np.array(Ps))
    t_rts = time.perf_counter() - t0
    scale = n_samples / n_ref
    t_loop = (t_filter + t_rts) * scale
    print(
        f"  filterpy KalmanFilter loop + rts_smoother: {1e6 * t_filter / n_ref:.1f} + "
        f"{1e6 * t_rts / n_ref:.1f} us/sample -> {t_loop:.1f} s for {n_samples} samples "
        f"(x{t_loop / t_fix:.0f} slower than the steady-state route, "
        f"x{t_loop / t_ml:.0f} slower than the full default estimate)"
    )


def _repeated_figure_c(muscle: Muscle, seconds: float, seed: int) -> tuple:
    """Figure-C forces repeated every 0.5 s at 1 kHz: t, noisy markers, P_ext, true f."""
    dt = 1e-3
    N = int(round(seconds / dt))
    t = np.arange(N) * dt
    base = figure_c_inputs()
    inputs = {k: (lambda tt, f=f: f(np.mod(tt, 0.5))) for k, f in base.items()}
    sim = simulate(muscle, t, inputs)
    rng = np.random.default_rng(seed)
    Y = sim.y[:5] + 2e-5 * rng.standard_normal((5, N))
    return t, Y, sim["P_ext"], muscle.nodal_force_matrix @ sim.u


@contextlib.contextmanager
def _counting_runs():
    """Count the joint estimate's filter runs (likelihood, detection, smoothing)."""
    count = [0]
    run = joint._Problem.run

    def counted(self, *args, **kwargs):
        count[0] += 1
        return run(self, *args, **kwargs)

    joint._Problem.run = counted
    try:
        yield count
    finally:
        joint._Problem.run = run


def gaps(repeats: int = 5) -> None:
    muscle = Muscle()
    print(
        "\nOne 50 ms gap in marker x2 (default joint estimate: ML intensities, step "
        f"detection; best of {repeats}):"
    )
    print(
        f"  {'record':7s} {'no gap [s]':>10s} {'gap [s]':>8s} {'ratio':>6s} {'CPU ratio':>9s} "
        f"{'paired':>6s} {'steps':>6s}   NRMSE f1..f4 [%] no gap | gap (worst ratio)"
    )
    for seconds, start, where in (
        (1.0, 0.25, "between steps"),
        (5.0, 2.25, "between steps"),
        (1.0, 0.5, "at a step"),
        (5.0, 2.5, "at a step"),
    ):
        t, Y, P, f_true = _repeated_figure_c(muscle, seconds, seed=11)
        Yg = Y.copy()
        g0 = int(round(start / 1e-3))
        Yg[2, g0 : g0 + 50] = np.nan
        best = {"no gap": np.inf, "gap": np.inf}
        cpu = {"no gap": np.inf, "gap": np.inf}  # the process's own work, whatever else runs
        est, runs, pairs = {}, {}, []
        for i in range(repeats):
            wall = {}
            order = (("no gap", Y), ("gap", Yg))
            for name, data in order if i % 2 == 0 else order[::-1]:
                t0, c0 = time.perf_counter(), time.process_time()
                est[name] = joint_estimate(muscle, t, data, P)
                wall[name] = time.perf_counter() - t0
                best[name] = min(best[name], wall[name])
                cpu[name] = min(cpu[name], time.process_time() - c0)
            pairs.append(wall["gap"] / wall["no gap"])
        for name, data in (("no gap", Y), ("gap", Yg)):  # the filter runs, counted apart
            with _counting_runs() as count:
                joint_estimate(muscle, t, data, P)
            runs[name] = count[0]
        err = {k: [nrmse(f_true[i], e.forces[i]) for i in range(4)] for k, e in est.items()}
        worst = max(g / b for g, b in zip(err["gap"], err["no gap"], strict=True))
        steps = f"{len(est['no gap'].jumps)}/{len(est['gap'].jumps)}"
        print(f"  gap at {start:g} s ({where}):")
        print(
            f"  {seconds:4.0f} s  {best['no gap']:10.2f} {best['gap']:8.2f} "
            f"{best['gap'] / best['no gap']:6.2f} {cpu['gap'] / cpu['no gap']:9.2f} "
            f"{np.median(pairs):6.2f} {steps:>6s}   "
            + " ".join(f"{100 * e:.2f}" for e in err["no gap"])
            + " | "
            + " ".join(f"{100 * e:.2f}" for e in err["gap"])
            + f" (x{worst:.2f}); filter runs {runs['no gap']}/{runs['gap']}"
        )


def window(repeats: int = 5) -> None:
    from myochain.estimation import recovery

    muscle = Muscle()
    t, Y, P, _ = _repeated_figure_c(muscle, 5.0, seed=8)
    Y[4, 1460:1510] = np.nan
    calls = []
    plan = recovery.Recovery._plan

    def record(self, D0, limit):
        out = plan(self, D0, limit)
        calls.append((out.T, self, D0, limit))
        return out

    recovery.Recovery._plan = record
    try:
        joint_estimate(muscle, t, Y, P)
    finally:
        recovery.Recovery._plan = plan
    _, rec, D0, limit = max(calls, key=lambda c: c[0])  # the longest window

    def best() -> tuple[float, recovery.Plan]:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = plan(rec, D0, limit)
            times.append(time.perf_counter() - t0)
        return min(times), out

    t_fac, fac = best()
    factor = recovery.factor
    recovery.factor = lambda D0, P: None  # the general solve
    try:
        t_gen, gen = best()
    finally:
        recovery.factor = factor
    diff = np.abs(fac.Sj - gen.Sj).max() / np.abs(gen.Sj).max()
    print(
        f"\nThe window after a 50 ms gap in x4 (5 s, paper's muscle; {fac.T} samples, "
        f"deviation of rank {fac.Z.shape[1]} of {D0.shape[0]}; best of {repeats}):\n"
        f"  factored {1e3 * t_fac:.1f} ms, general solve {1e3 * t_gen:.1f} ms "
        f"(x{t_gen / t_fac:.1f}); innovation covariances within {diff:.1e} of the largest"
    )


def dropouts(repeats: int) -> None:
    from myochain.estimation import kalman_filter

    muscle = Muscle()
    dt = 1e-3
    t = np.arange(2000) * dt
    period = 0.5
    base = figure_c_inputs()
    inputs = {k: (lambda tt, f=f: f(np.mod(tt, period))) for k, f in base.items()}
    sim = simulate(muscle, t, inputs)
    rng = np.random.default_rng(3)
    Y = sim.y[:5] + 2e-5 * rng.standard_normal((5, t.size))
    Yd = Y.copy()
    Yd[rng.uniform(size=Y.shape) < 0.05] = np.nan
    model = augmented_model(muscle, dt, "element")
    ssm = model.state_space(np.array([30.0, 50.0, 80.0, 1e-3]), 4e-10)
    U = model.inputs(sim["P_ext"], [])
    ss = steady_state(ssm)

    def best(data: np.ndarray, keep: tuple[str, ...]) -> tuple[float, float]:
        times, ll = [], 0.0
        for _ in range(repeats):
            t0 = time.perf_counter()
            ll = kalman_filter(ssm, data, U, steady=ss, keep=keep, likelihood_only=not keep).loglik
            times.append(time.perf_counter() - t0)
        return min(times), ll

    t_tight, ll_tight = best(Yd, ())
    t_general, ll_general = best(Yd, ("filtered",))
    t_full, _ = best(Y, ())
    print(
        f"\nOne likelihood of a 2 s record with 5 % of each marker's samples missing "
        f"(best of {repeats}):\n"
        f"  tight loop {1e3 * t_tight:.0f} ms, general path {1e3 * t_general:.0f} ms "
        f"(x{t_general / t_tight:.1f}); log-likelihoods within "
        f"{abs(ll_tight - ll_general) / abs(ll_general):.1e}; the complete record "
        f"{1e3 * t_full:.1f} ms"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--samples", type=int, default=1_000_000)
    p.add_argument("--repeats", type=int, default=5, help="repeats of the gap timings")
    p.add_argument(
        "--parts",
        default="accuracy,speed,gaps,window,dropouts",
        help="comma-separated parts to run",
    )
    args = p.parse_args()
    parts = args.parts.split(",")
    if "accuracy" in parts:
        accuracy(args.seeds)
    if "speed" in parts:
        speed(args.samples)
    if "gaps" in parts:
        gaps(args.repeats)
    if "window" in parts:
        window(args.repeats)
    if "dropouts" in parts:
        dropouts(args.repeats)


if __name__ == "__main__":
    main()

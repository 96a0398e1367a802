"""Kinematics from noisy markers: accuracy on Pezzack's benchmark and speed against filterpy.

(a) Pezzack, Norman & Winter (1977) angle data with Lanshammar's noise, as reprinted by
    Vint & Hinrichs (1996): acceleration RMSE and %RMSE (RMSE / RMS of the
    accelerometer, samples 2..end) of ``estimate_kinematics`` (each process model, and
    their likelihood-weighted average ``model="auto"``) against two baselines:
    Savitzky-Golay (order 4, window 11) and a 2nd-order Butterworth filter (zero lag)
    with the cut-off of Winter's residual analysis, differentiated by central
    differences (and, as a check of the error pipeline, at the published 3.93 Hz).
(b) Speed: 5 markers x 1e5 samples at 1 kHz, the estimation core's fast path
    (:func:`myochain.estimation.smooth`) against filterpy's ``KalmanFilter.batch_filter``
    + ``rts_smoother`` with the same model and noise, from the steady-state covariance
    (same gains: identical estimates) and from the diffuse prior (estimates compared
    after the first 1000 samples).
(c) Gaps: ``estimate_kinematics`` (noise levels by maximum likelihood, smoother) on 5
    markers of 1 s and 5 s at 1 kHz, 0.02 mm noise, with and without one 50 ms gap in one
    marker, side by side: time ratio and acceleration RMSE against the noise-free truth
    (the gap's marker over the whole record and over the gap).

Run from the repository root: ``python benchmarks/bench_kinematics.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import scipy.signal

from myochain.estimation import smooth, steady_state
from myochain.kinematics import (
    diffuse_prior,
    estimate_kinematics,
    filterpy_smoother,
    process_model,
)

HERE = os.path.dirname(os.path.abspath(__file__))
PEZZACK = os.path.join(HERE, "..", "..", "shared", "benchmarks", "pezzack.txt")
if not os.path.exists(PEZZACK):  # the copy shipped with the tests
    PEZZACK = os.path.join(HERE, "..", "tests", "data", "pezzack.txt")


def load_pezzack(path: str = PEZZACK) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time (s), noisy angle (rad) and accelerometer angular acceleration (rad/s^2)."""
    d = np.loadtxt(path, skiprows=6)
    return d[:, 0], d[:, 2], d[:, 3]


def pct_rmse(a: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """RMSE and %RMSE of ``a`` against ``ref`` over samples 2..end."""
    e = a[2:] - ref[2:]
    rmse = float(np.sqrt(np.mean(e * e)))
    return rmse, 100.0 * rmse / float(np.sqrt(np.mean(ref[2:] ** 2)))


def savitzky_golay(z: np.ndarray, dt: float, order: int = 4, window: int = 11) -> np.ndarray:
    """Second derivative by a Savitzky-Golay filter (polynomial fits at the ends)."""
    return scipy.signal.savgol_filter(z, window, order, deriv=2, delta=dt, mode="interp")


def butterworth(z: np.ndarray, dt: float, fc: float) -> np.ndarray:
    """Zero-lag 2nd-order Butterworth low-pass at ``fc`` (Hz); no filtering at Nyquist."""
    nyq = 0.5 / dt
    if fc >= nyq:
        return z.copy()
    b, a = scipy.signal.butter(2, fc / nyq)
    return scipy.signal.filtfilt(b, a, z)


def second_derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """Central second differences (one-sided at the ends)."""
    return np.gradient(np.gradient(x, dt), dt)


def butterworth_winter(z: np.ndarray, dt: float) -> tuple[np.ndarray, float]:
    """Second derivative after a zero-lag 2nd-order Butterworth filter at Winter's cut-off.

    Winter's residual analysis (as automated in BMClab's ``residual_analysis``): the rms
    residual ``R(fc)`` between the data and the data filtered at ``fc`` falls roughly
    exponentially to a straight line where only noise is removed. The noise region
    starts three decay lengths into an exponential fitted up to 0.9 x Nyquist; a line is
    fitted there, and the cut-off is where ``R`` falls to the line's intercept.
    """
    nyq = 0.5 / dt
    fcs = np.linspace(nyq / 101, nyq, 101)

    R = np.array([np.sqrt(np.mean((z - butterworth(z, dt, fc)) ** 2)) for fc in fcs])
    i2 = int(np.flatnonzero(fcs >= 0.9 * nyq)[0])
    decay = np.polyfit(fcs[: i2 + 1], np.log(np.abs(R[: i2 + 1] - R[i2]) + 1e-15), 1)[0]
    i1 = int(np.flatnonzero(fcs >= -3.0 / decay)[0])
    intercept = np.polyfit(fcs[i1:i2], R[i1:i2], 1)[1]
    j = int(np.flatnonzero(R <= intercept)[0])  # first crossing, interpolated
    fc = float(np.interp(intercept, [R[j], R[j - 1]], [fcs[j], fcs[j - 1]]))
    return second_derivative(butterworth(z, dt, fc), dt), fc


def accuracy() -> None:
    t, z, acc = load_pezzack()
    dt = (t[-1] - t[0]) / (t.size - 1)
    rows = []
    for model in ("white-jerk", "constant-acceleration", "white-snap", "auto", "adaptive"):
        res = estimate_kinematics(t, z, model=model)
        label = f"RTS {model}, ML noise"
        if model == "auto":
            label = "RTS auto (model average, ML weights and noise)"
            print("    model log-likelihoods:", res.model_log_likelihood)
            print("    model weights:        ", res.model_weights)
        if model == "adaptive":
            label = "adaptive (an intensity per interval, type-II ML)"
        rows.append((label, *pct_rmse(res.acceleration[0], acc)))
    res = estimate_kinematics(t, z)
    print("    the default:", res.choice())
    rows.append(("the default, select (held-out prediction)", *pct_rmse(res.acceleration[0], acc)))
    rows.append(("Savitzky-Golay order 4, window 11", *pct_rmse(savitzky_golay(z, dt), acc)))
    a_bw, fc = butterworth_winter(z, dt)
    rows.append((f"Butterworth 2nd order, Winter cut-off {fc:.2f} Hz", *pct_rmse(a_bw, acc)))
    a_pub = second_derivative(butterworth(z, dt, 3.93), dt)
    rows.append(("Butterworth 2nd order at the published cut-off 3.93 Hz", *pct_rmse(a_pub, acc)))
    print(f"(a) Pezzack benchmark, {t.size} samples, dt = {dt:g} s; acceleration error")
    print(f"    {'method':56s} {'RMSE [rad/s^2]':>15s} {'%RMSE':>7s}")
    for name, rmse, pct in rows:
        print(f"    {name:56s} {rmse:15.3f} {pct:7.2f}")
    print("    published: Whittaker 3rd difference GCV 18.7 %, RTS white-jerk ML 21.5 %")


def rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference per state, relative to that state's largest magnitude."""
    return float(np.max(np.abs(a - b) / np.max(np.abs(b), axis=0)))


def _step_markers(rng: np.random.Generator, n_markers: int, N: int, dt: float) -> np.ndarray:
    """Smooth step-like marker motions (m): piecewise-constant levels, 10 Hz low-pass."""
    Z = np.empty((n_markers, N))
    for i in range(n_markers):
        steps = np.cumsum(rng.normal(scale=1e-3, size=N // 5000 + 1))
        level = np.repeat(steps, 5000)[:N]
        b, a = scipy.signal.butter(2, 10 * 2 * dt)
        Z[i] = scipy.signal.lfilter(b, a, level)
    return Z


def speed(n_markers: int, N: int, repeats: int) -> None:
    dt = 1e-3
    rng = np.random.default_rng(20100101)
    Z = _step_markers(rng, n_markers, N, dt) + rng.normal(scale=2e-5, size=(n_markers, N))
    model = process_model("white-jerk", dt)
    r, q = (2e-5) ** 2, 1e2
    ssm = model.state_space(r, q)
    P_ss = steady_state(ssm).P
    x0 = np.zeros(model.n_states)

    def ours(z: np.ndarray, start: np.ndarray | None, P0: np.ndarray | None) -> np.ndarray:
        if start is None:
            start, P0 = diffuse_prior(model, z, r)
        return smooth(ssm, z[None, :], x0=start, P0=P0).smoothed.T

    def timed(x0: np.ndarray | None, P0: np.ndarray | None) -> tuple[list, float]:
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = [ours(Z[i], x0, P0) for i in range(n_markers)]
            best = min(best, time.perf_counter() - t0)
        return out, best

    print(
        f"(b) {n_markers} markers x {N} samples, white-jerk, dt = {dt:g} s "
        f"(ours: best of {repeats}; filterpy: one run)"
    )
    for label, start, P0 in (("steady-state start", x0, P_ss), ("diffuse start", None, None)):
        mine, t_ours = timed(start, P0)
        t0 = time.perf_counter()
        ref = [
            filterpy_smoother(Z[i], model, r, q, x0=start, P0=P0).smoothed.T
            for i in range(n_markers)
        ]
        t_fp = time.perf_counter() - t0
        d_all = max(rel_diff(o, f) for o, f in zip(mine, ref, strict=True))
        d_1000 = max(rel_diff(o[1000:], f[1000:]) for o, f in zip(mine, ref, strict=True))
        print(
            f"    {label:19s} filterpy {t_fp:6.2f} s, ours {t_ours * 1e3:6.1f} ms, ratio "
            f"{t_fp / t_ours:4.0f}x; max relative difference {d_all:.1e} (all samples), "
            f"{d_1000:.1e} (after 1000)"
        )


def gaps(repeats: int) -> None:
    """estimate_kinematics with one 50 ms gap in one marker against the same record."""
    dt = 1e-3
    print(
        "(c) one 50 ms gap in marker x2 (5 markers, 0.02 mm noise, ML noise levels), "
        f"best of {repeats}"
    )
    print(
        f"    {'record':8s} {'no gap [s]':>11s} {'gap [s]':>9s} {'ratio':>6s}   "
        "acc. RMSE x2 [m/s^2]: no gap, gap (all), gap (in the gap)"
    )
    for seconds in (1.0, 5.0):
        N = int(round(seconds / dt))
        rng = np.random.default_rng(77)
        # smooth random motions (m): integrated white noise through a 3 Hz low-pass
        b, a = scipy.signal.butter(4, 3 * 2 * dt)
        walk = np.cumsum(rng.standard_normal((5, N + 2000)), axis=1) * 1e-4
        truth = scipy.signal.lfilter(b, a, walk, axis=1)[:, 2000:]
        acc = np.gradient(np.gradient(truth, dt, axis=1), dt, axis=1)
        t = np.arange(N) * dt
        Z = truth + rng.normal(scale=2e-5, size=truth.shape)
        Zg = Z.copy()
        g0 = N // 2
        Zg[2, g0 : g0 + 50] = np.nan
        timings: dict[str, list[float]] = {"no gap": [], "gap": []}
        res = {}
        for _ in range(repeats):  # interleaved, so that both see the same machine load
            for name, data in (("no gap", Z), ("gap", Zg)):
                t0 = time.perf_counter()
                res[name] = estimate_kinematics(t, data)
                timings[name].append(time.perf_counter() - t0)
        best = {name: min(v) for name, v in timings.items()}
        inner = slice(2, N - 2)  # the truth's second differences at the ends are one-sided
        e0 = res["no gap"].acceleration[2, inner] - acc[2, inner]
        e1 = res["gap"].acceleration[2, inner] - acc[2, inner]
        gap = slice(g0 - 2, g0 + 48)
        e2 = res["gap"].acceleration[2, gap.start + 2 : gap.stop + 2] - acc[2, g0 : g0 + 50]
        rms = [float(np.sqrt(np.mean(e * e))) for e in (e0, e1, e2)]
        print(
            f"    {seconds:4.0f} s   {best['no gap']:11.3f} {best['gap']:9.3f} "
            f"{best['gap'] / best['no gap']:6.2f}   {rms[0]:.4f}, {rms[1]:.4f} "
            f"(x{rms[1] / rms[0]:.2f}), {rms[2]:.4f}"
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1e4 samples instead of 1e5")
    args = p.parse_args()
    accuracy()
    speed(5, 10_000 if args.quick else 100_000, repeats=5)
    gaps(repeats=3)


if __name__ == "__main__":
    main()

"""Non-stationary marker records with their true acceleration, each from its own route.

* ``impact``: a mass coasting into a compliant stop (a unilateral spring-damper), its
  trajectory integrated by scipy's DOP853 at tight tolerances with the contact as an
  event (the equation of motion, not a smoother, gives the acceleration);
* ``force step``: marker x1 of the muscle with the default stiffness and damping and its
  masses a thousand times the default (so that its accelerations last longer than a
  sampling interval: with the default grams a force step gives a velocity step) under a
  step in ``P_ext``, by the exact zero-order-hold simulation of :func:`myochain.simulate`
  on a fine grid, acceleration from the state equation ``A x + B u``;
* ``release``: a damped spring-mass held off its rest position and released, in closed form
  (the acceleration jumps from zero at the release).

Every record is sampled at ``fs`` (Hz) and gets white noise of ``noise`` times its
displacement range, seeded.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from myochain import Muscle, MuscleParameters, simulate

KINDS = ("impact", "force step", "release")


def _impact(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m, k, c, v0, t0 = 1.0, 4e4, 20.0, 0.5, 0.5

    def push(tt: float) -> float:  # a slow push before, during and after the contact
        return 2.0 * np.sin(2 * np.pi * tt)

    def contact_force(s: np.ndarray) -> float:  # the stop pushes, never pulls
        return min(-(k * s[0] + c * s[1]), 0.0)

    def free(tt: float, s: np.ndarray) -> list[float]:
        return [s[1], push(tt)]

    def contact(tt: float, s: np.ndarray) -> list[float]:
        return [s[1], contact_force(s) / m + push(tt)]

    def touch(tt: float, s: np.ndarray) -> float:
        return s[0]

    touch.terminal, touch.direction = True, 1.0

    def leave(tt: float, s: np.ndarray) -> float:
        return s[0]

    leave.terminal, leave.direction = True, -1.0
    # Free flight until the stop is touched, contact until it is left, free flight: each
    # phase integrated on its own so that no step straddles the kink.
    x, a = np.full(t.size, np.nan), np.full(t.size, np.nan)
    start, state = 0.0, np.array([-v0 * t0, v0])
    for rhs, event in ((free, touch), (contact, leave), (free, None)):
        sol = solve_ivp(
            rhs,
            (start, t[-1]),
            state,
            method="DOP853",
            rtol=1e-11,
            atol=1e-13,
            events=event,
            dense_output=True,
            max_step=1e-3,
        )
        end = sol.t[-1]
        sel = (t >= start) & (t <= end)
        y = sol.sol(t[sel])
        x[sel] = y[0]
        a[sel] = [rhs(ti, yi)[1] for ti, yi in zip(t[sel], y.T, strict=True)]
        start, state = end, sol.y[:, -1]
        if end >= t[-1]:
            break
    return x, a


def _force_step(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    base = Muscle().params
    muscle = Muscle(MuscleParameters(K=base.K, L=base.L, m=np.asarray(base.m) * 1000.0))
    sub = 20  # a fine grid: exact ZOH steps on it
    dt = (t[1] - t[0]) / sub
    fine = np.arange((t.size - 1) * sub + 1) * dt
    u = np.where(fine >= 0.3, 3.0, 0.0)
    res = simulate(muscle, fine, {"P_ext": u})
    X = res.states
    U = np.zeros((muscle.B.shape[1], fine.size))
    U[muscle.input_index("P_ext")] = u
    acc = (muscle.A @ X + muscle.B @ U)[6]
    return X[1, ::sub], acc[::sub]


def _release(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m, k, c, x0, tr = 1.0, 900.0, 6.0, 0.02, 0.3
    w = np.sqrt(k / m)
    z = c / (2 * np.sqrt(k * m))
    wd = w * np.sqrt(1 - z * z)
    tau = np.maximum(t - tr, 0.0)
    e = np.exp(-z * w * tau)
    x = e * (x0 * np.cos(wd * tau) + z * w * x0 / wd * np.sin(wd * tau))
    v = -e * x0 * w * w / wd * np.sin(wd * tau)
    a = -(c * v + k * x) / m
    a[t < tr] = 0.0  # held still before the release
    return x, a


def transient(kind: str, fs: float, noise: float, seed: int = 0):  # noqa: ANN201
    """``(t, z, x, a)``: times (s), noisy and true positions (m), true acceleration (m/s^2)."""
    t = np.arange(round(0.8 * fs)) / fs
    x, a = {"impact": _impact, "force step": _force_step, "release": _release}[kind](t)
    rng = np.random.default_rng(seed)
    z = x + noise * np.ptp(x) * rng.standard_normal(t.size)
    return t, z, x, a


def pct_rmse(est: np.ndarray, ref: np.ndarray) -> float:
    """RMSE of ``est`` relative to the RMS of ``ref``, in %."""
    return float(100 * np.sqrt(np.mean((est - ref) ** 2)) / np.sqrt(np.mean(ref**2)))

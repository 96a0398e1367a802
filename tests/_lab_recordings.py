"""Stepwise-protocol recordings with the imperfections of a laboratory, for the tests.

Two muscles of our own (neither the paper's nor any published set), loads up and down in
1 s steps, and the imperfections one at a time: a protocol that starts already loaded, a
load linear between samples (first-order hold) at 250 and 100 Hz, ramps between the
levels, an overshoot, dynamometer noise, marker drift. The truth is simulated by
:func:`myochain.simulate` (ramps on a grid 16 times finer, first-order hold there).
"""

from __future__ import annotations

import numpy as np

from myochain import Muscle, MuscleParameters, Recording, simulate

__all__ = ["MUSCLE_A", "MUSCLE_B", "MUSCLE_C", "CASES", "lab_recording", "DRIFT_DIRECTION"]

MUSCLE_A = MuscleParameters(
    K=[28000, 6200, 2100, 4300, 26000],
    L=[2200, 700, 260, 380, 3400],
    m=[8e-5, 0.009, 0.06, 0.015, 9e-5],
)
MUSCLE_B = MuscleParameters(
    K=[45000, 9000, 3200, 7500, 52000],
    L=[3000, 520, 240, 610, 4100],
    m=[4e-5, 0.015, 0.09, 0.01, 1.5e-4],
)
#: A third muscle, kept out of the design of the checks (their tests use it once).
MUSCLE_C = MuscleParameters(
    K=[36000, 5400, 2600, 6100, 41000],
    L=[2800, 610, 200, 450, 3000],
    m=[6e-5, 0.012, 0.07, 0.02, 1.2e-4],
)

#: Direction of the marker drift (m/s per unit rate).
DRIFT_DIRECTION = np.array([1.0, -0.6, 0.8, -1.0, 0.4])


def _load(t, loads, onsets, ramps, overshoot=0.0, tau=0.03):
    P = np.full(t.shape, float(loads[0]))
    for i, (T, r) in enumerate(zip(onsets, ramps, strict=True)):
        a, b = loads[i], loads[i + 1]
        frac = np.clip((t - T) / r, 0.0, 1.0) if r > 0 else (t >= T).astype(float)
        P = P + (b - a) * frac
        if overshoot:
            s = np.clip(t - (T + r), 0.0, None)
            P = P + overshoot * (b - a) * np.where(
                s > 0, np.exp(-s / tau) * np.sin(1.2 * s / tau), 0
            )
    return P


def lab_recording(
    params: MuscleParameters,
    *,
    levels=(5.0, 10.0, 15.0, 20.0, 25.0, 30.0),
    rate: float = 1000.0,
    rest: bool = True,
    ramp=0.0,
    hold: str = "zoh",
    noise_sd: float = 2e-5,
    force_noise_sd: float = 0.0,
    drift=0.0,
    overshoot: float = 0.0,
    seed: int = 0,
) -> Recording:
    """A recording of ``params`` under loads up and down in 1 s steps.

    ``rest``: a rest segment (0 N) first, else the first level from the first sample
    (muscle at rest when it is applied). ``hold``: ``"zoh"``/``"foh"`` for steps held or
    linear between samples, ``"ramp"`` for ramps of ``ramp`` s (or uniform in a
    ``(low, high)`` range) simulated on a finer grid. ``drift``: marker drift in m/s
    (scalar or per marker).
    """
    rng = np.random.default_rng(seed)
    lv = list(levels)
    loads = ([0.0] if rest else []) + lv + lv[-2::-1] + [0.0]
    n_steps = len(loads) - 1
    onsets = np.arange(1, len(loads)) * 1.0
    ramps = np.full(n_steps, float(ramp)) if np.ndim(ramp) == 0 else rng.uniform(*ramp, n_steps)
    n = int(round(len(loads) * rate)) + 1
    t = np.arange(n) / rate
    muscle = Muscle(params)
    if hold in ("zoh", "foh"):
        P = _load(t, loads, onsets, np.zeros(n_steps))
        sim = simulate(muscle, t, {"P_ext": P}, hold=hold)
        X = np.vstack([sim[f"x{k}"] for k in range(5)])
    else:
        q = 16
        tf = np.arange((n - 1) * q + 1) / (rate * q)
        Pf = _load(tf, loads, onsets, ramps, overshoot)
        sim = simulate(muscle, tf, {"P_ext": Pf}, hold="foh")
        X = np.vstack([sim[f"x{k}"][::q] for k in range(5)])
        P = Pf[::q]
    d = np.broadcast_to(np.asarray(drift, float), (5,))
    cols = {f"x{k}": X[k] + rng.normal(0, noise_sd, n) + d[k] * t for k in range(5)}
    cols["P_ext"] = P + (rng.normal(0, force_noise_sd, n) if force_noise_sd else 0.0)
    return Recording(t, cols)


#: The imperfections, one at a time (the clean case first).
CASES = {
    "clean": dict(),
    "starts loaded": dict(rest=False),
    "foh 250 Hz": dict(rate=250.0, hold="foh"),
    "foh 100 Hz": dict(rate=100.0, hold="foh"),
    "ramps 20-150 ms": dict(ramp=(0.02, 0.15), hold="ramp"),
    "ramps 200-500 ms": dict(ramp=(0.2, 0.5), hold="ramp"),
    "ramps + overshoot": dict(ramp=(0.03, 0.1), hold="ramp", overshoot=0.1),
    "force noise 2 %": dict(force_noise_sd=0.6),
    "drift 0.05 mm/s": dict(drift=5e-5 * DRIFT_DIRECTION),
    "drift 0.005 mm/s": dict(drift=5e-6 * DRIFT_DIRECTION),
}

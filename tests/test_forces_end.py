"""The bands at the end of a record, where a late step's size is poorly determined.

With no data after the end, an error in the size of a step in the last tens of
milliseconds stays in the estimate to the last sample. Reference: the forces the
simulations were driven with (six unbalanced element forces, their times jittered per
record, on a muscle of our own and on the paper's), and the 95 % band's nominal rate.
"""

import numpy as np
import pytest
from _forces_cases import NOISE_SD, OWN, UNBALANCED_STEPS

from myochain import Muscle, MuscleParameters, simulate
from myochain.forces import joint_estimate

DT = 1e-3
T = 0.5
#: Samples at the record's end whose coverage is measured: the last step of the
#: pattern (P31 off, near 0.47 s) lies 20-40 samples before the end.
TAIL = 40
#: Samples at the record's start whose coverage is measured (the first force steps of
#: the pattern come at 70-110 ms).
HEAD = 100


def _jittered(seed: int) -> dict:
    """UNBALANCED_STEPS with each element force's on and off times moved by up to 10 ms."""
    rng = np.random.default_rng(seed)
    out = {}
    for name, f in UNBALANCED_STEPS.items():
        t = np.arange(round(T / DT)) * DT
        v = f(t)
        on, off = t[np.flatnonzero(v)[[0, -1]]]
        a, b = on + rng.uniform(-0.01, 0.01), off + DT + rng.uniform(-0.01, 0.01)
        h = float(v.max())
        out[name] = lambda t, a=a, b=b, h=h: h * ((t >= a) & (t < b))
    return out


@pytest.fixture(scope="module")
def covered():
    """Per record, whether each nodal force's band holds the truth, (4, N) per record."""
    out = []
    for params in (OWN, MuscleParameters.paper()):
        for seed in (31, 32, 33, 34):
            t = np.arange(round(T / DT)) * DT
            res = simulate(Muscle(params), t, {k: v(t) for k, v in _jittered(seed).items()})
            X = np.vstack([res[f"x{k}"] for k in range(5)])
            noise = np.random.default_rng([seed, 1]).standard_normal(X.shape)
            F = res.muscle.nodal_force_matrix @ res.u
            est = joint_estimate(Muscle(params), t, X + NOISE_SD * noise, res["P_ext"])
            out.append(np.abs(est.forces - F) <= 1.96 * est.sd)
    return out


def test_band_after_a_late_step_covers_f4(covered):
    tails = np.array([c[:, -TAIL:].mean(axis=1) for c in covered])
    # f4's share of the last step is not determined by the samples left after it, and
    # the band must say so. Pooled over the eight records, measured 1.0, 1.0, 0.94,
    # 0.94 for f1..f4; 1.0, 1.0, 0.91, 0.69 when the band took a size error's response
    # from the middle of a record, where data after the step correct it (two records
    # had f4 outside its band over all 40 samples). Bound: the acceptance figure of a
    # 95 % band, 0.90.
    pooled = tails.mean(axis=0)
    assert np.all(pooled >= 0.90), pooled


def _f4_late_step(params, seed: int, back: int | None):
    """Markers of a record with a box of P1 and P_ext and, ``back`` samples before its end,
    P32 switched on (a step of f4 alone, 6 N); none when ``back`` is None."""
    t = np.arange(round(0.3 / DT)) * DT
    k = None if back is None else t.size - back
    inputs = {
        "P_ext": lambda t: 15.0 * ((t >= 0.04) & (t < 0.2)),
        "P11": lambda t: 5.0 * ((t >= 0.06) & (t < 0.22)),
        "P12": lambda t: 5.0 * ((t >= 0.06) & (t < 0.22)),
        "P32": lambda t: 6.0 * (np.arange(t.size) >= k) if k is not None else 0.0 * t,
    }
    res = simulate(Muscle(params), t, {n: f(t) for n, f in inputs.items()})
    X = np.vstack([res[f"x{k}"] for k in range(5)])
    noise = np.random.default_rng([seed, 2]).standard_normal(X.shape)
    return t, X + NOISE_SD * noise, res["P_ext"]


@pytest.mark.parametrize("params", [OWN, MuscleParameters.paper()], ids=["own", "paper"])
def test_end_reach_is_what_the_detector_misses(params):
    t, Y, P = _f4_late_step(params, 41, None)
    est = joint_estimate(Muscle(params), t, Y, P)
    reach = est.end_reach()
    # f1-f3 show a step within a few samples; f4, next to the stiff tendon, does not
    # (measured 2-4 and 12-27 samples on three muscles): a note names it alone
    assert (reach["blind_samples"][["f1", "f2", "f3"]] <= 5).all(), reach
    blind = int(reach.loc["f4", "blind_samples"])
    assert 8 <= blind <= 60, reach
    note = est.end_note()
    assert note is not None and "f4" in note and "f1" not in note
    # The independent route, the detector itself: a step of f4 of about the reference
    # size placed at half the blind span goes undetected at least half the time, one at
    # twice the span is found. Four noise draws each; measured 0 and 4 of 4 on both
    # muscles (2 and 3 of 4 at the span itself, where the claim is one half).
    step = float(reach.loc["f4", "step"])
    assert 4.0 <= step <= 8.0, step  # the P1 box's 5 N, or the record's range

    def found(back: int, seed: int) -> bool:
        t, Y, P = _f4_late_step(params, seed, back)
        e = joint_estimate(Muscle(params), t, Y, P)
        k = t.size - back
        return any(
            abs(s.sample - k) <= 5 and abs((e.steps_frame()["f4"])[i]) >= 3.0
            for i, s in enumerate(e.steps)
        )

    inside = sum(found(max(1, blind // 2), seed) for seed in (51, 52, 53, 54))
    beyond = sum(found(2 * blind, seed) for seed in (51, 52, 53, 54))
    assert inside <= 2, inside
    assert beyond >= 3, beyond


def test_untaken_advice_is_for_the_nearer_end(monkeypatch):
    import pandas as pd

    t, Y, P = _f4_late_step(OWN, 41, None)
    est = joint_estimate(Muscle(OWN), t, Y, P)

    def frame(time):
        row = {"time_s": time, "probability": 0.8, "stepped": "f3", "f1": 0.0, "f2": 0.0}
        return lambda: pd.DataFrame([{**row, "f3": 2.5, "f4": 0.0}])

    monkeypatch.setattr(est, "untaken_frame", frame(t[-14]))  # 14 ms before the end
    late = est.untaken_warning()
    assert "record longer past the last change" in late and "start the record" not in late
    monkeypatch.setattr(est, "untaken_frame", frame(t[10]))
    early = est.untaken_warning()
    assert "start the record earlier" in early and "record longer" not in early


def test_band_before_the_first_steps_covers_f4(covered):
    # The start value and the sizes of the steps in its window are fitted together: the
    # level before the first steps (70-110 ms in) is what the samples before them say.
    # Pooled share of the first HEAD samples inside the band, f1..f4: measured 0.90,
    # 0.93, 1.0, 0.99 with the joint covariance; 0.89, 0.92, 1.0, 0.88 with each taken
    # given the other. f4, the weakly observable force, is held to the nominal 0.95; f1
    # and f2 stay under it (a start level pulled by steps a few samples apart), bound 0.85.
    heads = np.array([c[:, :HEAD].mean(axis=1) for c in covered]).mean(axis=0)
    assert heads[3] >= 0.95, heads
    assert np.all(heads[:3] >= 0.85), heads

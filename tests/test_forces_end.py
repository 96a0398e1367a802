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
def tails():
    """Per record, the share of the last TAIL samples inside each nodal force's band."""
    out = []
    for params in (OWN, MuscleParameters.paper()):
        for seed in (31, 32, 33, 34):
            t = np.arange(round(T / DT)) * DT
            res = simulate(Muscle(params), t, {k: v(t) for k, v in _jittered(seed).items()})
            X = np.vstack([res[f"x{k}"] for k in range(5)])
            noise = np.random.default_rng([seed, 1]).standard_normal(X.shape)
            F = res.muscle.nodal_force_matrix @ res.u
            est = joint_estimate(Muscle(params), t, X + NOISE_SD * noise, res["P_ext"])
            inside = np.abs(est.forces - F) <= 1.96 * est.sd
            out.append(inside[:, -TAIL:].mean(axis=1))
    return np.array(out)


def test_band_after_a_late_step_covers_f4(tails):
    # f4's share of the last step is not determined by the samples left after it, and
    # the band must say so. Pooled over the eight records, measured 1.0, 1.0, 0.94,
    # 0.94 for f1..f4; 1.0, 1.0, 0.91, 0.69 when the band took a size error's response
    # from the middle of a record, where data after the step correct it (two records
    # had f4 outside its band over all 40 samples). Bound: the acceptance figure of a
    # 95 % band, 0.90.
    pooled = tails.mean(axis=0)
    assert np.all(pooled >= 0.90), pooled

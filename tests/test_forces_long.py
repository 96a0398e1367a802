"""Step detection on a record much longer than the likelihood window.

The intensities are fitted on the first samples (``ml_max_samples``, 5000) and the steps
of the whole record are detected with the same detector. References: the steps the
simulation was driven with (the paper's figure-C force pattern repeated every 0.5 s, on a
muscle of its own) and the detector's family-wise false-alarm probability ``alpha``.
"""

import numpy as np
import pytest

from myochain import Muscle, MuscleParameters, simulate
from myochain.forces.joint import joint_estimate
from myochain.inputs import figure_c_inputs

NOISE = 2e-5  # 0.02 mm
DT = 1e-3
MUSCLE = MuscleParameters(
    K=[30000, 5000, 2500, 3500, 30000],
    L=[3000, 500, 250, 350, 3000],
    m=[5e-5, 0.012, 0.06, 0.01, 1.5e-4],
)
#: The first samples, where a step at sample 1 and the prior mean are confounded.
START = 25


@pytest.fixture(scope="module", params=["own", "default"])
def long_steps(request):
    """12 s at 1 kHz (48 steps) on a muscle of its own and on the default one, markers
    with seeded noise; the true step samples, the true nodal forces and the estimate."""
    muscle = Muscle(MUSCLE) if request.param == "own" else Muscle()
    N = 12_000
    t = np.arange(N) * DT
    inputs = {k: (lambda tt, f=f: f(np.mod(tt, 0.5))) for k, f in figure_c_inputs().items()}
    res = simulate(muscle, t, inputs)
    rng = np.random.default_rng(3)
    Y = np.array([res[f"x{k}"] for k in range(5)]) + NOISE * rng.standard_normal((5, N))
    f = res.muscle.nodal_force_matrix @ res.u
    times = np.flatnonzero(np.abs(np.diff(f, axis=1)).max(axis=0) > 1e-6) + 1
    est = joint_estimate(muscle, t, Y, res["P_ext"])
    return times, f, est


def test_long_record_finds_the_true_steps_and_no_others(long_steps):
    times, f, est = long_steps
    found = np.array([s.sample for s in est.steps])
    dist = np.abs(found[:, None] - times[None, :])
    # every true step after the start within 3 samples (the time posteriors are ~1
    # sample wide here)
    assert dist.min(axis=0)[times > START].max() <= 3
    # alpha = 0.01 over the whole record: with the model right, any false alarm after
    # the start has probability ~0.01. Measured: 2 on the own muscle (4 and 8 samples
    # from a true step: a split the pair test keeps), 0 on the default one; rounds of
    # detection that ran away, and greedy detection that split steps, found 51 and 1.
    false = (dist.min(axis=1) > 3) & (found > START)
    assert false.sum() <= 2, found[false]


def test_long_record_is_accurate_and_its_bands_cover(long_steps):
    times, f, est = long_steps
    for i in range(4):
        err = est.forces[i] - f[i]
        # 95 % bands: at least 90 % coverage (measured 0.96-1.00: wider than needed, the
        # fitted random walk is rougher than the constant forces between the steps)
        assert np.mean(np.abs(err) <= 1.96 * est.sd[i]) >= 0.90, i
        if f"f{i + 1}" in est.observability.floor_sd:
            continue  # said to be not determined: its band has a floor, its error no bound
        # NRMSE: measured 1.0-1.8 % (the runaway: 2.2-4.3 %)
        assert np.sqrt(np.mean(err**2)) / np.ptp(f[i]) <= 0.025, i


def test_a_long_clean_protocol_gets_no_warning():
    # 20 s of a contraction protocol repeated every 0.5 s (activation of the three parts
    # 0.02-0.40 s, a load pulse 0.10-0.25 s, the levels varied per cycle), the paper's
    # muscle, true parameters. Before: the innovation checks named x3 (beyond chi^2 with
    # 2e4 samples, an effect too small to bear on the forces), and the steps' harmonic at
    # 14 Hz had f4 "not determined" with its band widened to cover 100 %. Now no line, and
    # every band covers at its rate (measured 0.95-0.98, f4 0.953; bounds 0.90-0.99, the
    # acceptance's).
    from myochain import Recording
    from myochain.forces import invert

    rng = np.random.default_rng(1003)
    N = 20_000
    t = np.arange(N) * DT
    cycle = np.floor(t / 0.5 + 1e-9).astype(int)
    phase = np.round(t - 0.5 * cycle, 9)
    level = rng.uniform(0.6, 1.4, size=(cycle[-1] + 1, 3))
    on = (phase >= 0.02) & (phase < 0.40)
    load = rng.uniform(20, 40, size=cycle[-1] + 1)[cycle] * ((phase >= 0.1) & (phase < 0.25))
    inputs = {"P_ext": load}
    for part, size in zip(("1", "2", "3"), (5.0, 10.0, 5.0), strict=True):
        inputs[f"P{part}1"] = inputs[f"P{part}2"] = size * level[cycle, int(part) - 1] * on
    res = simulate(Muscle(), t, inputs)
    noise = np.random.default_rng(3).standard_normal((5, N)) * NOISE
    cols = {f"x{k}": res[f"x{k}"] + noise[k] for k in range(5)}
    cols["P_ext"] = res["P_ext"]
    out = invert(Muscle(), Recording(t, cols), kernel_residual=False)
    assert out.warnings == []
    f = res.muscle.nodal_force_matrix @ res.u
    for i, n in enumerate(("f1", "f2", "f3", "f4")):
        cover = np.mean(np.abs(out[n] - f[i]) <= 1.96 * out.sd[n])
        assert 0.90 <= cover <= 0.99, n

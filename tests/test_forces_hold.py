"""How the joint model takes P_ext between samples: held (a staircase) or linear.

References: the simulation of the muscle with each hold (``simulate``'s own exact
discretisation of the muscle alone, not the augmented model's), and the forces it was
driven with.
"""

import numpy as np
import pytest
from _forces_cases import OWN

from myochain import Muscle, simulate
from myochain.forces import invert, joint_estimate
from myochain.forces.augmented import N_MUSCLE, augmented_model

DT_FINE = 1e-5


def _burst(t, t0=0.3, width=0.3, size=15.0):
    """A raised-cosine burst of the load on 2 N (N): a dynamometer's smooth force."""
    s = (t - t0) / width
    return 2.0 + np.where((s >= 0) & (s <= 1), 0.5 * size * (1 - np.cos(2 * np.pi * s)), 0.0)


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_the_model_propagates_the_load_as_the_simulation_holds_it(hold):
    # Noise-free: the augmented model's transition and input matrices, run from the
    # simulation's state with the force components at their (constant) values, give the
    # simulated states at the next samples. Measured 4e-16 to 7e-16 of the largest state
    # (both holds); bound 5e-15. With the other hold the load's path between samples
    # differs: measured 3.1e-2 of the largest velocity; bound 3e-3.
    muscle = Muscle(OWN)
    dt = 2e-3
    t = np.arange(200) * dt
    P = _burst(t)
    forces = {"P11": 1.0, "P12": 1.0, "P21": 2.0, "P22": 2.0, "P31": 0.5, "P32": 0.5}
    sim = simulate(muscle, t, {"P_ext": P, **forces}, hold=hold, initial_state="static")
    x = np.vstack([sim[f"x{k}"] for k in range(5)] + [sim[f"v{k}"] for k in range(5)])
    f = muscle.nodal_force_matrix @ sim.u
    for h in ("zoh", "foh"):
        m = augmented_model(muscle, dt, "nodal", "random-walk", h)
        z = np.vstack([x, f])  # the nodal basis: the components are the nodal forces
        U = m.inputs(P, [])
        pred = m.F @ z[:, :-1] + m.G @ U[: m.G.shape[1], :-1]
        err = np.abs(pred[:N_MUSCLE] - x[:, 1:]).max(axis=1) / np.abs(x).max(axis=1)
        if h == hold:
            assert err.max() <= 5e-15
        else:
            assert err[5:].max() >= 3e-3


def _record(muscle, rate, P_fine, seed):
    """Markers at ``rate`` (Hz), 0.02 mm noise, of a muscle at constant balanced forces
    under the load ``P_fine`` on a 10 us grid (simulated linear between its points);
    true nodal forces constant."""
    tf = np.arange(int(round(1.0 / DT_FINE)) + 1) * DT_FINE
    n = int(round(1 / rate / DT_FINE))
    forces = {"P11": 1.0, "P12": 1.0}
    sim = simulate(muscle, tf, {"P_ext": P_fine(tf), **forces}, hold="foh", initial_state="static")
    rng = np.random.default_rng(seed)
    t = tf[::n]
    Y = np.vstack([sim[f"x{k}"][::n] for k in range(5)]) + 2e-5 * rng.standard_normal((5, t.size))
    f = (muscle.nodal_force_matrix @ sim.u)[:, ::n]
    return t, Y, P_fine(tf)[::n], f


@pytest.mark.parametrize(("params", "rate", "seed"), [(None, 200, 5), (OWN, 500, 6)])
def test_a_smooth_load_is_taken_as_linear(params, rate, seed):
    # A load that changes smoothly, sampled at 200-500 Hz. Held between samples, it is
    # half a sample late on average, and the markers' response to that shows as forces:
    # at 200 Hz f1 was 0.16 N off (RMS) with its band covering 80 % (a user's trial).
    # Linear between samples (chosen here by likelihood, gaining 48-56 nats): measured
    # RMS errors 0.004-0.033 N of f1..f4 (f1 0.004-0.007 N), bands covering 100 %.
    muscle = Muscle() if params is None else Muscle(params)
    t, Y, P, f = _record(muscle, rate, _burst, seed)
    est = joint_estimate(muscle, t, Y, P)
    assert est.hold == "foh"
    assert est.hold_loglik["foh"] > est.hold_loglik["zoh"] + 10.0
    rms = np.sqrt(np.mean((est.forces - f) ** 2, axis=1))
    assert rms.max() <= 0.1  # measured up to 0.033 N (f4)
    assert rms[0] <= 0.02  # f1: measured 0.004-0.007 N, against 0.16 N held
    cover = np.mean(np.abs(est.forces - f) <= 1.96 * est.sd, axis=1)
    assert cover.min() >= 0.9


@pytest.mark.parametrize(
    ("load", "why"),
    [
        (lambda t: 2.0 + 10.0 * ((t >= 0.4) & (t < 0.7)), "steps at samples"),
        (lambda t: np.full(t.shape, 3.0), "constant"),
    ],
)
def test_a_load_that_steps_or_stays_is_held(load, why):
    # A load that steps at the samples is a staircase: held is exact, linear smears
    # each step over an interval (measured 270 nats less likely; bound 50). A constant
    # load is the same model either way (4e-12 nats apart when both were fitted): it
    # stays held, and invert says nothing about the hold.
    muscle = Muscle()
    t, Y, P, f = _record(muscle, 500, load, 7)
    est = joint_estimate(muscle, t, Y, P)
    assert est.hold == "zoh", why
    rec = {"t": t, "P_ext": P, **{f"x{k}": Y[k] for k in range(5)}}
    notes = invert(muscle, rec, "joint").notes
    held = [n for n in notes if n.startswith("P_ext held")]
    if why == "constant":  # nothing to choose: not even compared
        assert est.hold_loglik == {} and not held
    else:
        assert est.hold_loglik["foh"] - est.hold_loglik["zoh"] <= -50.0 and len(held) == 1


def test_a_hold_can_be_given():
    muscle = Muscle()
    t, Y, P, _ = _record(muscle, 500, _burst, 8)
    est = joint_estimate(muscle, t, Y, P, hold="zoh")
    assert est.hold == "zoh" and est.hold_loglik == {}
    with pytest.raises(ValueError, match="hold"):
        joint_estimate(muscle, t, Y, P, hold="linear")

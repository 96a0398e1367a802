"""Step sizes that the final intensities reject are fitted again (the joint estimator).

The detector fits each step's size at the intensities of the round before; the estimate is
smoothed at the final ones. Independent route for the sizes: the exact log-likelihood of
the record (the Kalman filter at the final intensities, start corrected) is quadratic in
the steps' coefficients, so a central-difference Newton step on it gives their maximum and
their standard errors without the detector's signatures. Truth: the forces the
simulation was driven with.
"""

import itertools

import numpy as np
import pytest
from test_forces_honest import _balanced, _record

from myochain import Muscle
from myochain.forces import joint as J
from myochain.forces.augmented import augmented_model
from myochain.signals import NODAL_FORCES


def _box(a, b, size):
    return lambda t: size * ((t >= a) & (t < b))


def _staircase(t):
    """A load raised by 5 N every 0.5 s for 3 s, then lowered the same way (N)."""
    up = np.minimum(np.floor(t / 0.5), 6)
    return 5.0 * (up - np.clip(np.floor((t - 3.0) / 0.5), 0, 6))


#: Activation steps of the three parts under a staircase load: 6.5 s at 1 kHz.
PROTOCOL = _balanced(_box(1.2, 3.7, 3.0), _box(2.2, 5.2, 6.0), _box(1.7, 4.4, 4.0), _staircase)


def _estimate(rec, muscle, monkeypatch):
    """The joint estimate and the steps as the detector gave them to the refit."""
    seen = {}
    refit = J._refit_rejected_sizes

    def spy(*args):
        seen["detected"] = args[2]
        seen["refit"] = refit(*args)
        return seen["refit"]

    monkeypatch.setattr(J, "_refit_rejected_sizes", spy)
    t = np.asarray(rec.t)
    Y = np.vstack([rec[f"x{k}"] for k in range(5)])
    est = J.joint_estimate(muscle, t, Y, np.asarray(rec["P_ext"]))
    return est, seen, t, Y


@pytest.mark.parametrize("seed", [3, 6])
def test_rejected_sizes_are_the_maximum_likelihood_sizes(seed, monkeypatch):
    rec, truth = _record(Muscle().params, PROTOCOL, seed=seed, T=6.5)
    est, seen, t, Y = _estimate(rec, Muscle(), monkeypatch)
    assert seen["refit"] is not None
    P = np.asarray(rec["P_ext"])
    model = augmented_model(Muscle(), t[1] - t[0], est.basis, est.prior)
    prob = J._Problem(Muscle(), model, Y, P, (J._noise_guess(Y), J._noise_floor(Y)))
    q, r = est.intensity, est.noise_sd**2

    def loglik(c):
        jumps = [
            (k, B @ c[a:b]) for k, B, a, b in zip(ks, bases, edges[:-1], edges[1:], strict=True)
        ]
        prob.correct_start(q, r, jumps)
        return prob.run(q, r, jumps, mode="likelihood")[0].loglik

    def coefficients(steps):
        return np.concatenate([np.linalg.lstsq(s.directions, s.size, rcond=None)[0] for s in steps])

    detected = seen["detected"]
    ks = [s.sample for s in detected]
    bases = [s.directions for s in detected]
    edges = np.cumsum([0] + [B.shape[1] for B in bases])
    c0, c1 = coefficients(detected), coefficients(est.steps)
    h, n = 0.01, c0.size  # N; the likelihood is quadratic: the differences are exact
    f0 = loglik(c0)
    fp = np.array([loglik(c0 + h * e) for e in np.eye(n)])
    fm = np.array([loglik(c0 - h * e) for e in np.eye(n)])
    H = np.diag((fp - 2 * f0 + fm) / h**2)
    for i, j in itertools.combinations(range(n), 2):
        H[i, j] = H[j, i] = (
            loglik(c0 + h * (np.eye(n)[i] + np.eye(n)[j])) - fp[i] - fp[j] + f0
        ) / h**2
    c_ml = c0 - np.linalg.solve(H, (fp - fm) / (2 * h))
    sd = np.sqrt(np.diag(np.linalg.inv(-H)))
    f_ml = loglik(c_ml)
    # the detector's sizes: 4-18 sd from the maximum, 91 and 175 nats below it (seeds 3,
    # 6); the refitted ones within 0.31 and 0.003 sd of it, 0.05 and 0.00 nats below:
    # bounds 1 sd and 0.5 nat
    assert f_ml - f0 >= 10.0
    assert np.max(np.abs(c1 - c_ml) / sd) <= 1.0
    assert f_ml - loglik(c1) <= 0.5
    # the reported log-likelihood is that of the refitted sizes (measured 0.000 nat apart
    # on both; bound 0.01)
    assert est.loglik == pytest.approx(loglik(c1), abs=0.01)
    # f4 (next to the stiff tendon) before: its band covered 0.73 of the samples on both
    # seeds; now 0.99 and 0.89 (bound: 0.85 per seed)
    f4 = NODAL_FORCES.index("f4")
    assert np.mean(np.abs(est.forces[f4] - truth["f4"]) <= 1.96 * est.sd[f4]) >= 0.85

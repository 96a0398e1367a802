"""Averaging the joint estimator's two priors where the data cannot tell them apart.

Reference: the forces the simulations were driven with (balanced force steps of random
sizes and times on the sampling grid, our own muscle and the paper's, 0.02 mm at 1 kHz),
and, for the variance of the average, the law of total variance over its parts.
"""

import functools

import numpy as np
import pytest
from _forces_cases import NOISE_SD, OWN

from myochain import Muscle, MuscleParameters, Recording, simulate
from myochain.forces import invert, joint_estimate
from myochain.forces.joint import PRIOR_WEIGHT_CUTOFF

DT, T = 1e-3, 0.5


def _box(a, b, h):
    return lambda t: h * ((t >= a) & (t < b))


MUSCLES = {"own": OWN, "paper": MuscleParameters.paper()}


@functools.cache
def _steps(muscle: str, seed: int):
    """Four force pulses of random sizes and times (one in each balanced part and the
    load), the noisy markers and the true nodal forces."""
    params = MUSCLES[muscle]
    rng = np.random.default_rng(seed)
    u = rng.uniform
    p1 = _box(u(0.06, 0.1), u(0.3, 0.35), u(3, 7))
    p2 = _box(u(0.12, 0.16), u(0.38, 0.42), u(5, 9))
    p3 = _box(u(0.2, 0.24), u(0.44, 0.47), u(2, 5))
    pe = _box(0.05, u(0.2, 0.28), u(10, 20))
    inputs = {"P_ext": pe, "P11": p1, "P12": p1, "P21": p2, "P22": p2, "P31": p3, "P32": p3}
    t = np.arange(int(round(T / DT))) * DT
    res = simulate(Muscle(params), t, {k: v(t) for k, v in inputs.items()})
    Y = np.vstack([res[f"x{k}"] for k in range(5)]) + NOISE_SD * rng.standard_normal((5, t.size))
    return t, Y, np.asarray(res["P_ext"]), res.muscle.nodal_force_matrix @ res.u


#: Records on which the two priors tie (the one behind has a weight of 0.14-0.47), found
#: among 24 such records: two of our muscle's (seeds 41 and 43 of 40-43, and 64 of 60-67)
#: and one of the paper's (64 of 60-67).
TIES = [("own", 41961), ("own", 43961), ("own", 64961), ("paper", 64961)]


def _coverage(est, F) -> np.ndarray:
    return np.mean(np.abs(est.forces - F) <= 1.96 * est.sd, axis=1)


@functools.cache
def _tie(i: int):
    t, Y, P, F = _steps(*TIES[i])
    return joint_estimate(Muscle(MUSCLES[TIES[i][0]]), t, Y, P), F


@pytest.mark.slow
def test_tied_priors_are_averaged_and_their_bands_cover() -> None:
    # Measured: the leader alone covers f1 on 62 % of the samples of the first record (its
    # integrated random walk is 1.5 units ahead; the random walk covers 100 %); averaged,
    # 88 %. Pooled over the four records the average covers f1 and f2 at 95 % and 94 %
    # (asserted the acceptance's 90 %), no force of any record below 83 % (asserted 80 %).
    # f3 and f4 cover 98.5-99.2 % pooled, as the random walk alone does on such records:
    # the steps' bands err wide, which the average does not change.
    covs = []
    for i in range(len(TIES)):
        est, F = _tie(i)
        w = est.prior_weights
        assert set(w) == {"random-walk", "integrated-random-walk"}
        assert sum(w.values()) == pytest.approx(1.0, rel=1e-12)
        assert min(w.values()) >= 0.1 and len(est._mixture) == 2
        lead = est._mixture[0][1]
        assert lead.prior == est.prior == max(w, key=w.get)
        if i == 0:  # the leader alone, far too narrow
            assert _coverage(lead, F)[0] <= 0.70
        covs.append(_coverage(est, F))
    covs = np.array(covs)
    assert covs.min() >= 0.80
    assert np.all(covs.mean(axis=0)[:2] >= 0.90)


@pytest.mark.slow
def test_average_variance_is_the_law_of_total_variance() -> None:
    # Independent route: each prior's own variance of the combination (its bands) plus
    # the squared distance of its mean from the average, weighted. For the identity the
    # same as var (built from each prior's var); for the imbalance f1+..+f4, from the
    # parts' variance(). Both are sums of the same terms: agreement to rounding.
    est, _ = _tie(0)
    np.testing.assert_allclose(est.variance(np.eye(4)), est.var, rtol=1e-12)
    c = np.ones(4)
    ref = sum(w * (e.variance(c)[0] + (c @ (e.forces - est.forces)) ** 2) for w, e in est._mixture)
    np.testing.assert_allclose(est.variance(c)[0], ref, rtol=1e-12)
    # and the mean is the weighted mean of the parts, the weights those reported
    mean = sum(w * e.forces for w, e in est._mixture)
    np.testing.assert_allclose(est.forces, mean, rtol=1e-12, atol=1e-12)
    for w, e in est._mixture:
        assert w == pytest.approx(est.prior_weights[e.prior], rel=1e-12)


def test_a_clear_leader_is_used_alone() -> None:
    # A record of steps where the random walk leads by far (the integrated random walk's
    # weight measured 3e-23): no average, and the weights still reported.
    t, Y, P, F = _steps("own", 60961)
    est = joint_estimate(Muscle(OWN), t, Y, P)
    assert est._mixture == ()
    assert max(est.prior_weights.values()) >= 1 - PRIOR_WEIGHT_CUTOFF
    # given a prior, nothing to weigh
    assert joint_estimate(Muscle(OWN), t, Y, P, prior="random-walk").prior_weights == {}


@pytest.mark.slow
def test_invert_names_the_prior_averaged_in() -> None:
    t, Y, P, _ = _steps(*TIES[0])
    rec = Recording(t, {**{f"x{k}": Y[k] for k in range(5)}, "P_ext": P})
    res = invert(Muscle(OWN), rec, kernel_residual=False)
    line = next(n for n in res.notes if n.startswith("averaged with the random-walk prior"))
    assert "weight 0.18" in line and "log-likelihood 1.5 below" in line

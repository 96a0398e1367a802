"""Consistency test of the balanced model (eq. 5; docs/model.rst) on seeded noise."""

import numpy as np
import pytest
from _forces_cases import NOISE_SD, unbalanced_simulation

from myochain import Muscle, ParameterError
from myochain.forces import balance_test

T = np.arange(501) * 1e-3  # figure C at 1 kHz
ALPHA = 0.01


@pytest.fixture(scope="module")
def balanced():
    return unbalanced_simulation(1.0, T)


@pytest.fixture(scope="module")
def unbalanced():
    return unbalanced_simulation(1.2, T)


def noisy(res, seed):
    rng = np.random.default_rng(seed)
    return res.y[:5] + NOISE_SD * rng.standard_normal((5, T.size))


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_accepts_balanced_data(balanced, seed):
    bt = balance_test(Muscle(), T, noisy(balanced, seed), balanced["P_ext"], alpha=ALPHA)
    assert bt.balanced, str(bt)
    assert bt.method == "weak form"
    # an accepted test says what it cannot vouch for: K0..K3, L0..L3 do not enter it
    # (K1..K3, L1..L3 10 % high on figure C: balance accepted, no warning, forces 30 % off)
    assert "errors in K0..K3, L0..L3 change the forces" in str(bt).splitlines()[0]


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_rejects_p11_equal_1p2_p12(unbalanced, seed):
    bt = balance_test(Muscle(), T, noisy(unbalanced, seed), unbalanced["P_ext"], alpha=ALPHA)
    assert not bt.balanced, str(bt)
    assert bt.p_value < ALPHA
    assert "K0..K3" not in str(bt)
    # the imbalance is P11 - P12 = 1 N while active; the spans inside (0, 0.4) s see it
    active = [s for s in bt.spans if s.t_end <= 0.4]
    se_mean = np.sqrt(sum(s.se**2 for s in active)) / len(active)
    mean = np.mean([s.statistic for s in active])
    assert mean == pytest.approx(1.0, abs=3.5 * se_mean)  # 3.5 standard errors


def test_standard_error_matches_monte_carlo(balanced):
    # independent check of the exact se formula: z over 300 seeded noise draws ~ N(0, 1)
    z = []
    for seed in range(300):
        bt = balance_test(
            Muscle(), T, noisy(balanced, 1000 + seed), balanced["P_ext"], noise_sd=NOISE_SD
        )
        z.extend(s.z for s in bt.spans)
    z = np.asarray(z)
    assert abs(z.mean()) < 0.1  # 1500 values: sd of the mean 0.026
    assert 0.9 < z.std() < 1.1


def test_pointwise_route_on_exact_derivatives(balanced, unbalanced):
    for res, expect in ((balanced, True), (unbalanced, False)):
        bt = balance_test(
            Muscle(), T, res.y[:5], res["P_ext"], derivatives=(res.y[5:10], res.y[10:15])
        )
        assert bt.balanced is expect
        assert bt.method == "pointwise"


def test_wrong_parameters_are_rejected(balanced):
    # data from the paper's muscle judged with a stiffer origin tendon: inconsistent
    wrong = Muscle(Muscle().params.replace(K=[31000, 5000, 1500, 5000, 45000]))
    bt = balance_test(wrong, T, noisy(balanced, 5), balanced["P_ext"])
    assert not bt.balanced


def test_parameter_errors_within_their_standard_errors_give_no_false_verdict(balanced):
    # Independent route: under balance, with K4 and L4 drawn from the covariance the test
    # is given, the record's p-value is uniform. Over 300 draws (3 % standard errors,
    # seeded noise) the share below 0.05 must be 0.05 within 3 binomial sd (0.038); the
    # same draws judged without the covariance reject far more often (the reason for
    # it: 2 % errors rejected 3 and 5 % errors 13 of 20 figure-C records at 0.01).
    # Measured: 0.047 with the covariance (0.013 below 0.01), 0.53 without.
    p0 = Muscle().params
    K4, L4 = p0.K[4], p0.L[4]
    C = np.diag([(0.03 * K4) ** 2, (0.03 * L4) ** 2])
    rng = np.random.default_rng(21)
    p_with, p_without = [], []
    for seed in range(300):
        dK, dL = rng.multivariate_normal([0.0, 0.0], C)
        K = np.array(p0.K, float)
        L = np.array(p0.L, float)
        K[4] += dK
        L[4] += dL
        drawn = Muscle(p0.replace(K=K, L=L))
        x = noisy(balanced, 5000 + seed)
        kw = dict(noise_sd=NOISE_SD, alpha=0.05)
        p_with.append(balance_test(drawn, T, x, balanced["P_ext"], tendon_cov=C, **kw).p_value)
        p_without.append(balance_test(drawn, T, x, balanced["P_ext"], **kw).p_value)
    share = np.mean(np.asarray(p_with) < 0.05)
    assert abs(share - 0.05) <= 3 * np.sqrt(0.05 * 0.95 / 300), share
    assert np.mean(np.asarray(p_without) < 0.05) > 2 * 0.05 + 3 * np.sqrt(0.05 * 0.95 / 300)
    # parameters 10 % off with 2 % standard errors (5 of them) are still rejected
    wrong = Muscle(p0.replace(K=[*p0.K[:4], 1.1 * K4], L=[*p0.L[:4], 1.1 * L4]))
    C2 = np.diag([(0.02 * 1.1 * K4) ** 2, (0.02 * 1.1 * L4) ** 2])
    bt = balance_test(wrong, T, noisy(balanced, 5), balanced["P_ext"], tendon_cov=C2)
    assert not bt.balanced
    with pytest.raises(ParameterError, match="tendon_cov"):
        balance_test(Muscle(), T, noisy(balanced, 5), balanced["P_ext"], tendon_cov=np.eye(3))


def test_bad_options(balanced):
    x = balanced.y[:5]
    with pytest.raises(ParameterError, match="alpha"):
        balance_test(Muscle(), T, x, balanced["P_ext"], alpha=1.5)
    with pytest.raises(ParameterError, match="span"):
        balance_test(Muscle(), T, x, balanced["P_ext"], span=0.002)
    gap = x.copy()
    gap[2, 40] = np.nan
    with pytest.raises(ParameterError, match="NaN"):
        balance_test(Muscle(), T, gap, balanced["P_ext"])


def test_a_gap_leaves_the_balance_test_to_the_longest_complete_stretch(unbalanced):
    # A 30 ms gap in x2 at 0.10-0.13 s: invert tests the 0.13-0.50 s stretch, and its
    # result is balance_test's on that stretch given directly (the same statistic, to
    # rounding), here on unbalanced data (P11 = 1.2 P12), which it still rejects. With a
    # gap every 0.15 s no stretch lasts 0.2 s: no test, and the note says why.
    from myochain import Recording
    from myochain.forces import invert

    Y = noisy(unbalanced, 11)
    Y[2, 100:130] = np.nan
    cols = {f"x{k}": Y[k] for k in range(5)} | {"P_ext": unbalanced["P_ext"]}
    res = invert(Muscle(), Recording(T, cols), "joint", kernel_residual=False)
    direct = balance_test(Muscle(), T[130:], Y[:, 130:], unbalanced["P_ext"][130:], alpha=ALPHA)
    assert res.balance.p_value == pytest.approx(direct.p_value, rel=1e-9, abs=1e-300)
    assert not res.balance.balanced
    assert any("balance test on 0.13-0.5 s, the longest stretch" in n for n in res.notes)
    Y2 = noisy(unbalanced, 11)
    Y2[2, 150::150] = np.nan
    cols2 = {f"x{k}": Y2[k] for k in range(5)} | {"P_ext": unbalanced["P_ext"]}
    res2 = invert(Muscle(), Recording(T, cols2), "joint", kernel_residual=False)
    assert res2.balance is None
    assert any("no stretch of 0.2 s without missing markers" in n for n in res2.notes)


@pytest.mark.parametrize("stop", [501, 201])
def test_reach_is_the_imbalance_rejected_half_the_time(balanced, stop):
    # Independent route: an imbalance the same in every span, put into the data as a
    # constant offset of P_ext (it enters every span's statistic with weight one), and the
    # share of 400 noise seeds on which the test rejects it. At the reach that share is
    # 1/2 by construction of the noncentral chi^2; 400 seeds give it an sd of 0.025
    # (measured 0.50 on the whole record, 0.49 on its first 0.2 s): bound 0.5 +- 0.1.
    # The reach of a shorter stretch is larger (fewer spans, each as noisy).
    t, P = T[:stop], balanced["P_ext"][:stop]
    x = balanced.y[:5, :stop]
    ref = balance_test(Muscle(), t, noisy(balanced, 3)[:, :stop], P, noise_sd=NOISE_SD)
    delta = ref.detectable
    assert 0 < delta and f"detect an imbalance of {delta:.3g} N" in str(ref).splitlines()[0]
    rejected = []
    for seed in range(400):
        y = x + NOISE_SD * np.random.default_rng(1000 + seed).standard_normal(x.shape)
        bt = balance_test(Muscle(), t, y, P + delta, noise_sd=NOISE_SD)
        rejected.append(not bt.balanced)
    assert abs(np.mean(rejected) - 0.5) <= 0.1, np.mean(rejected)
    if stop < T.size:
        whole = balance_test(Muscle(), T, noisy(balanced, 3), balanced["P_ext"], noise_sd=NOISE_SD)
        assert delta > whole.detectable

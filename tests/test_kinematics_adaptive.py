"""The adaptive smoother (per-interval intensities) and ``model="select"`` (the default)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from _transients import KINDS, pct_rmse, transient

from myochain.errors import ParameterError, TimeGridError
from myochain.estimation import exact_smoother
from myochain.estimation.adaptive import _Chain, adaptive_smooth, integrator_chain
from myochain.kinematics import estimate_kinematics
from myochain.kinematics.models import diffuse_prior, process_model
from myochain.kinematics.selection import (
    PREFERENCE_SE,
    prediction_groups,
    prefer_adaptive,
    selection_weights,
)

STATIONARY = ("white-jerk", "constant-acceleration", "white-snap", "auto")
# Noise sd as a fraction of the displacement range: the test set is LOW and MID, where the
# transients show in the markers; at HIGH the load step is buried (every model, adaptive or
# stationary, is 65-80 % off in acceleration) and the records are a check that the default
# does not lose much where nothing can be gained.
LOW, MID, HIGH = 1e-3, 3e-3, 1e-2
GRID = [(k, fs, noise) for k in KINDS for fs in (200, 500) for noise in (LOW, MID, HIGH)]
FAST = {("impact", 200, LOW), ("release", 200, LOW)}


@functools.cache
def _case(kind: str, fs: int, noise: float) -> dict:
    t, z, _, a = transient(kind, fs, noise)
    res = estimate_kinematics(t, z)  # the default: model="select"
    stationary = {
        m: pct_rmse(estimate_kinematics(t, z, model=m).acceleration[0], a) for m in STATIONARY
    }
    inside = np.abs(res.acceleration[0] - a) <= 2 * res.sd_acceleration[0]
    return {
        "default": pct_rmse(res.acceleration[0], a),
        "stationary": min(stationary.values()),
        "inside": inside,
        "result": res,
    }


def _marks(case: tuple[str, int, float]):  # noqa: ANN202
    return () if case in FAST else (pytest.mark.slow,)


def test_banded_posterior_is_the_kalman_rts_posterior() -> None:
    # Independent route: the Kalman filter + RTS smoother of the estimation core (steady
    # gains, practically diffuse prior) for the same white-snap model and noise levels.
    # The banded posterior has an exactly flat prior; measured differences: 7e-6 of the
    # acceleration's spread in the mean, 6e-8 relative in the sd away from the ends.
    rng = np.random.default_rng(3)
    t = np.arange(400) * 0.01
    y = np.sin(2 * np.pi * 1.3 * t) + 0.01 * rng.standard_normal(t.size)
    ref = estimate_kinematics(t, y, model="white-snap")  # noise levels by likelihood
    chain = _Chain(t, y, 4)
    lam = np.full(t.size - 1, ref.intensity[0] * chain.h**7)
    sol = chain.solve(lam, ref.noise_sd[0] ** 2)
    acc = sol["mu"][:, 2] / chain.h**2
    sd = np.sqrt(sol["S"][:, 2, 2]) / chain.h**2
    assert np.max(np.abs(acc - ref.acceleration[0])) < 5e-5 * np.std(ref.acceleration[0])
    np.testing.assert_allclose(sd[10:-10], ref.sd_acceleration[0, 10:-10], rtol=5e-7)


def test_refined_mean_keeps_its_digits_where_the_noise_dwarfs_the_process(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Independent route: the Kalman filter + RTS smoother of the estimation core (steady
    # gains, run both ways) for the stationary white snap at the same intensity and
    # noise. A load step at 500 Hz in 1 % noise puts the noise at 6e8 times the process
    # variance of one sample. The banded factor's solve alone is then 2.0 posterior sd
    # off (measured; asserted more than 0.5, so that this test can fail); refined, the
    # means are within 2.5e-6 sd (asserted 1e-4).
    import myochain.estimation.adaptive as adaptive

    t, z, _, _ = transient("force step", 500, HIGH)
    ref = estimate_kinematics(t, z, model="white-snap")
    q, r = ref.intensity[0], ref.noise_sd[0] ** 2
    kal = estimate_kinematics(t, z, model="white-snap", noise_sd=np.sqrt(r), intensity=q)
    chain = _Chain(t, z, 4)
    lam = np.full(t.size - 1, q * chain.h**7)

    def deviation() -> tuple[float, bool]:
        sol = chain.solve(lam, r)
        mean = sol["mu"].T[:3] * chain.scale[:3, None]
        mean[0] += chain.offset
        dev = max(
            float(np.max(np.abs(mean[i] - est) / sd))
            for i, (est, sd) in enumerate(
                (
                    (kal.position[0], kal.sd_position[0]),
                    (kal.velocity[0], kal.sd_velocity[0]),
                    (kal.acceleration[0], kal.sd_acceleration[0]),
                )
            )
        )
        return dev, sol["refined"]

    dev, refined = deviation()
    assert refined and dev <= 1e-4
    monkeypatch.setattr(adaptive, "REFINE_STEPS", 0)
    dev, refined = deviation()
    assert not refined and dev > 0.5


def _interval_case() -> tuple[np.ndarray, np.ndarray, float, np.ndarray, object]:
    """A white-snap chain with fixed q_k (spread over a decade, a burst of ten times over
    seven intervals, two missing samples) and its posterior by the estimation core's
    time-varying Kalman filter + RTS smoother in its plain loop (exact_smoother, a process
    covariance per interval, a practically diffuse prior): ``t, y, r, q_k, reference``."""
    rng = np.random.default_rng(7)
    N, dt = 300, 0.005
    t = np.arange(N) * dt
    x = 0.01 * np.tanh((t - 0.7) / 0.02) + 0.02 * np.sin(2 * np.pi * 1.1 * t)
    r = (2e-4) ** 2
    y = x + np.sqrt(r) * rng.standard_normal(N)
    y[[40, 41, 150]] = np.nan
    q0 = 1e3
    qk = q0 * 10.0 ** rng.uniform(-1, 0, N - 1)
    qk[135:142] *= 10
    pm = process_model("white-snap", dt)
    m = pm.state_space(r, q0)
    x0, P0 = diffuse_prior(pm, y, r)
    ref = exact_smoother(m, y[None, :], x0=x0, P0=P0, Q=(qk / q0)[:, None, None] * m.Q[None])
    return t, y, r, qk, ref


def _states(chain: _Chain, sol: dict) -> tuple[np.ndarray, np.ndarray]:
    """Means and sd of a solve in the chain's units (m, m/s, ...)."""
    mean = sol["mu"].T * chain.scale[:, None]
    mean[0] += chain.offset
    return mean, np.sqrt(np.einsum("kii->ik", sol["S"])) * chain.scale[:, None]


def test_banded_posterior_with_interval_intensities_is_the_exact_rts_posterior() -> None:
    # Independent route: the time-varying Kalman filter + RTS smoother of the estimation
    # core in its plain loop (exact_smoother, a process covariance per interval, a
    # practically diffuse prior) for the same white-snap chain and fixed q_k: spread
    # over a decade, a burst of ten times over seven intervals, two missing samples.
    # Both are exact up to rounding; the precision has condition number about 1.6e12,
    # and a dense LAPACK solve of it differs from either by as much as they differ from
    # each other. Measured (samples 20 to N - 20, relative to each state's spread): means
    # 1.8e-5, 4.8e-5, 1.3e-4, 2.3e-4 (position to jerk), sd 1e-5 relative; asserted
    # three times that.
    t, y, r, qk, ref = _interval_case()
    chain = _Chain(t, y, 4)
    mean, sd = _states(chain, chain.solve(qk * chain.h**7, r))
    inner = slice(20, -20)
    xs, sds = ref.smoothed, np.sqrt(ref.variances("smoothed"))
    for i, tol in enumerate((6e-5, 1.5e-4, 4e-4, 7e-4)):
        err = np.max(np.abs(mean[i, inner] - xs[i, inner])) / np.std(xs[i])
        assert err <= tol, (i, err)
    np.testing.assert_allclose(sd[:, inner], sds[:, inner], rtol=3e-5)


def test_selected_inverse_is_the_inverse() -> None:
    # Independent route: the dense precision assembled entry by entry and inverted by
    # LAPACK; uneven intervals, intensities spread over two decades, a missing sample.
    # Tolerance: the precision has condition number about 7e9 (either inverse may carry
    # relative errors up to cond * eps = 1.5e-6); measured agreement 1.4e-8 of each
    # block's largest entry; asserted 1e-7.
    rng = np.random.default_rng(5)
    N, n = 30, 4
    t = np.cumsum(rng.uniform(0.5, 1.5, N)) * 0.01
    y = rng.standard_normal(N)
    y[7] = np.nan
    lam = 10.0 ** rng.uniform(-2, 0, N - 1)
    chain = _Chain(t, y, n)
    S = chain.solve(lam, 0.3)["S"]
    F, C = integrator_chain(n, np.diff(t) / chain.h)
    J = np.zeros((N * n, N * n))
    for k in range(N - 1):
        D = np.hstack([-F[k], np.eye(n)])
        blk = slice(k * n, (k + 2) * n)
        J[blk, blk] += D.T @ np.linalg.inv(lam[k] * C[k]) @ D
    for k in np.flatnonzero(~np.isnan(y)):
        J[k * n, k * n] += 1 / 0.3
    Sd = np.linalg.inv(J)
    err = 0.0
    for k in range(N):
        blk = slice(k * n, (k + 1) * n)
        ref = Sd[blk, blk]
        err = max(err, np.max(np.abs(S[k] - ref)) / np.max(np.abs(ref)))
    assert err <= 1e-7


#: Measured margins of the default over the best stationary model (points of %RMSE,
#: stationary minus default) at 200 and 500 Hz. LOW: impact 12.3 and 17.6, load step 3.7
#: and 4.4, release 1.8 and 1.9. MID: impact 11.0 and 9.1, load step 2.1 and 0.73,
#: release 1.5 and 2.8. Asserted: half the smaller of the two per kind and level. Over
#: seeds 0-7 at 200, 300 and 500 Hz (144 records at LOW and MID, 132 of them kept out of
#: the test) the default was better on every one, by at least 0.90 (LOW) and 0.55 points
#: (MID).
MARGIN = {
    LOW: {"impact": 6.0, "force step": 1.8, "release": 0.9},
    MID: {"impact": 4.5, "force step": 0.36, "release": 0.75},
}
#: How much worse than the best stationary model the default may be at HIGH: there the
#: margin has the sign of the seed (measured here: impact 3.3 and 5.1 better, load step 1.5
#: better and 0.06 worse, release 0.1 and 0.8 better; over seeds 0-7 at 200, 300 and
#: 500 Hz the default lost on 9 of 72 such records, 7 of them load steps, by 0.06-4.1
#: points, the worst a load step at 300 Hz where white jerk, which the held-out scores
#: cannot tell from white snap at that noise, is the better smoother).
BOUND_HIGH = 1.5


@pytest.mark.parametrize("case", [pytest.param(c, marks=_marks(c)) for c in GRID])
def test_default_follows_transients(case: tuple[str, int, float]) -> None:
    # Truth from an independent route per kind (tests/_transients.py). Reference: the
    # best stationary model for that record (white-jerk, constant-acceleration,
    # white-snap or their likelihood average, whichever is best in hindsight). Asserted:
    # on the test set (LOW, MID) the default beats it by MARGIN; at HIGH it is never
    # worse by more than BOUND_HIGH.
    c = _case(*case)
    if case[2] in MARGIN:
        assert c["default"] <= c["stationary"] - MARGIN[case[2]][case[0]]
    else:
        assert c["default"] <= c["stationary"] + BOUND_HIGH


@pytest.mark.slow
def test_acceleration_band_covers_at_its_rate_on_the_test_set() -> None:
    # +-2 sd is a 95 % band; pooled over the test set's twelve records (LOW, MID: several
    # thousand samples, strongly correlated) the share inside must lie in 90-99 %;
    # measured 97.5 %. With the six HIGH records too: measured 95.7 %.
    test_set = [c for c in GRID if c[2] in MARGIN]
    for cases in (test_set, GRID):
        inside = np.concatenate([_case(*c)["inside"] for c in cases])
        assert 0.90 <= inside.mean() <= 0.99
    # No record far off: the worst measured 0.93 on the test set (the load step at 500 Hz,
    # MID) and 0.81 at HIGH (the load step at 200 Hz, where every model rounds the buried
    # step over tens of milliseconds and the band does not cover that bias).
    assert min(_case(*c)["inside"].mean() for c in test_set) >= 0.90
    assert min(_case(*c)["inside"].mean() for c in GRID) >= 0.80


def test_band_covers_on_the_fast_records() -> None:
    # Same band on the two fast records (measured 0.994 each); 90-99.6 % each.
    for c in sorted(FAST):
        assert 0.90 <= _case(*c)["inside"].mean() <= 0.996


def test_selection_reports_what_it_chose_and_why() -> None:
    c = _case("impact", 200, LOW)["result"]
    stationary = {"white-jerk", "constant-acceleration", "white-snap"}
    assert c.model == "select" and set(c.selection) == stationary | {"adaptive"}
    # The impact: every stationary model predicts the held-out samples worse than the
    # adaptive one (by 17-35 nats here), so the adaptive model is kept, alone; each
    # reported margin is the score difference, and its standard error is positive.
    assert set(c.preference) == stationary
    for name, (diff, se) in c.preference.items():
        assert diff == pytest.approx(c.selection[name] - c.selection["adaptive"], rel=1e-12)
        assert diff <= PREFERENCE_SE * se and se > 0
    assert c.model_weights == {"adaptive": 1.0} | dict.fromkeys(stationary, 0.0)
    assert c.best_model == "adaptive" and c.interval_intensity.shape == (1, c.t.size - 1)
    text = c.summary()
    line = text.splitlines()[1]
    assert "held-out" in line and line.startswith("chose adaptive") and "standard errors" in line
    assert c.choice() == line
    assert "selected by" in c.metadata()


def test_selection_weighs_the_models_when_a_stationary_one_predicts_better() -> None:
    # A smooth record sampled finely with little noise (a 1.5 Hz sine at 500 Hz, 0.2 %
    # of the amplitude): white snap predicts the held-out samples better than the adaptive model by
    # more than two standard errors (measured +10.2 +- 3.5 nats), so the models are
    # averaged with weights exp(score - max) per group of candidates with the same
    # predictions (white jerk and constant acceleration form one: their held-out means
    # differ by about 1e-6 of the noise), shared equally in the group, normalised.
    t = np.arange(1000) / 500.0
    z = 0.01 * np.sin(2 * np.pi * 1.5 * t)
    z = z + 2e-5 * np.random.default_rng(5).standard_normal(t.size)
    c = estimate_kinematics(t, z)
    assert max(d - PREFERENCE_SE * se for d, se in c.preference.values()) > 0
    s = c.selection
    group = np.exp(max(s["white-jerk"], s["constant-acceleration"]) - max(s.values()))
    raw = {
        "white-jerk": group / 2,
        "constant-acceleration": group / 2,
        "white-snap": np.exp(s["white-snap"] - max(s.values())),
        "adaptive": np.exp(s["adaptive"] - max(s.values())),
    }
    for k, v in raw.items():
        assert c.model_weights[k] == pytest.approx(v / sum(raw.values()), rel=1e-12, abs=1e-300)
    assert c.choice().startswith(f"chose {c.best_model} (weight")
    # The line names the models ahead by more than two standard errors, and only them.
    ahead = [k for k, (d, se) in c.preference.items() if d > PREFERENCE_SE * se]
    verb = "predicts" if len(ahead) == 1 else "predict"
    phrase = f"; {' and '.join(ahead)} {verb} better than the adaptive one by more than 2"
    assert ahead and phrase in c.choice()


def test_adaptive_is_kept_unless_clearly_out_predicted() -> None:
    # Closed form: the margin of a candidate is the sum of its pointwise differences to
    # the adaptive model, its standard error sqrt(n) * sd of those differences (NaN
    # samples left out). Differences 0.12 +- 0.5 over 100 samples: margin 12, se 5, so
    # 12 > 2 se = 10 and the adaptive model is not kept; at 0.08: margin 8 < 10, kept.
    base = np.zeros(101)
    base[-1] = np.nan
    wiggle = 0.5 * np.where(np.arange(101) % 2 == 0, 1.0, -1.0)
    for mean, kept in ((0.12, False), (0.08, True)):
        other = base + mean + wiggle
        other[-1] = 3.0  # not predicted by the adaptive model: left out
        keep, margins = prefer_adaptive({"adaptive": base, "white-jerk": other})
        diff, se = margins["white-jerk"]
        assert keep is kept
        assert diff == pytest.approx(100 * mean, rel=1e-12)
        assert se == pytest.approx(np.sqrt(100) * 0.5, rel=1e-12)
    assert prefer_adaptive({"white-jerk": base}) == (False, {})


def test_same_predictions_share_one_weight() -> None:
    # Closed form: two candidates with identical predictions are one group, a third
    # with a mean shifted by 0.3 of its sd at 10 samples has Jeffreys divergence
    # 10 * 0.3^2 = 0.9 nat and stays apart; weights exp(score - max) per group, shared.
    m, v = np.zeros(10), np.ones(10)
    preds = {"a": [(m, v)], "b": [(m.copy(), v)], "c": [(m + 0.3, v)]}
    groups = prediction_groups(preds)
    assert groups == [["a", "b"], ["c"]]
    w = selection_weights({"a": 0.0, "b": -1e-3, "c": -np.log(2.0)}, groups)
    assert w == pytest.approx({"a": 1 / 3, "b": 1 / 3, "c": 1 / 3}, rel=1e-12)
    assert prediction_groups({"a": [(m, v)], "c": [(m + 0.05, v)]}) == [["a", "c"]]


@pytest.mark.slow
def test_slow_sinusoid_loses_nothing() -> None:
    # A smooth record: the default must be within 1 point of the best stationary model
    # (measured: 3.50 % against 3.51 % for white snap, which takes 98 % of the weight).
    rng = np.random.default_rng(2)
    t = np.arange(0, 3, 0.005)
    w = 2 * np.pi * 0.7
    z = 0.05 * np.sin(w * t) + 1e-3 * rng.standard_normal(t.size)
    a = -0.05 * w * w * np.sin(w * t)
    best = min(pct_rmse(estimate_kinematics(t, z, model=m).acceleration[0], a) for m in STATIONARY)
    assert pct_rmse(estimate_kinematics(t, z).acceleration[0], a) <= best + 1.0


def test_edges_are_clean() -> None:
    # A flat prior on the first state and the end intervals at the stationary intensity:
    # at the first and last samples the error stays within 3 sd and below the RMS of the
    # acceleration (a diffuse start gave errors of ten times the signal there).
    t, z, _, a = transient("release", 500, LOW)
    res = estimate_kinematics(t, z, model="adaptive")
    err = np.abs(res.acceleration[0] - a)
    rms = np.sqrt(np.mean(a**2))
    for k in (0, 1, -2, -1):
        assert err[k] <= 3 * res.sd_acceleration[0, k] and err[k] < rms


def test_rounded_time_stamps_and_gaps() -> None:
    # Time stamps rounded to 0.1 ms (up to 2.6 % of the interval at 512 Hz) and 10 % of the
    # samples missing plus a gap of 8: the stamps are taken as the uniform grid they round
    # (myochain.io.timegrid), so every model applies and "select" compares them.
    # Reference: the default on the exact uniform stamps and complete data; within 3 points
    # (measured 13.8 % against 11.9 %).
    t, z, _, a = transient("release", 512, LOW)
    rng = np.random.default_rng(11)
    zg = z.copy()
    zg[rng.random(z.size) < 0.1] = np.nan
    zg[200:208] = np.nan
    tr = np.round(t, 4)
    assert estimate_kinematics(tr, zg, model="white-jerk").notes  # the grid, rebuilt
    res = estimate_kinematics(tr, zg, model="select")
    assert res.selection and res.notes
    ref = pct_rmse(estimate_kinematics(t, z).acceleration[0], a)
    assert pct_rmse(res.acceleration[0], a) <= ref + 3.0
    # In the gap the band widens (the bridge is less certain than its ends).
    sd = res.sd_acceleration[0]
    assert sd[204] > sd[195] and sd[204] > sd[215]


def test_uneven_time_stamps_and_gaps() -> None:
    # Intervals drawn from 0.9-1.1 of 1/512 s (no uniform grid to round to) and the same
    # gaps: the stationary models refuse the grid, "select" uses the adaptive model with
    # the stamps as given. Reference: the adaptive model on the exact uniform stamps and
    # complete data; within 3 points (the record is resampled at the uneven times; measured
    # 13.4 % against 11.9 %).
    from _transients import _release

    rng = np.random.default_rng(11)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.9, 1.1, 409) / 512)])
    x, a = _release(t)
    z = x + LOW * np.ptp(x) * rng.standard_normal(t.size)
    zg = z.copy()
    zg[rng.random(z.size) < 0.1] = np.nan
    zg[200:208] = np.nan
    with pytest.raises(TimeGridError, match="takes any spacing"):
        estimate_kinematics(t, zg, model="white-jerk")
    res = estimate_kinematics(t, zg, model="select")
    assert res.best_model == "adaptive" and not res.selection
    tu, zu, _, au = transient("release", 512, LOW)
    ref = pct_rmse(estimate_kinematics(tu, zu, model="adaptive").acceleration[0], au)
    assert pct_rmse(res.acceleration[0], a) <= ref + 3.0
    sd = res.sd_acceleration[0]
    assert sd[204] > sd[195] and sd[204] > sd[215]


def test_bad_input_is_named() -> None:
    t = np.arange(50) * 0.01
    with pytest.raises(ParameterError, match="intensity=None"):
        estimate_kinematics(t, np.sin(t), model="adaptive", intensity=1.0)
    with pytest.raises(ParameterError, match="order"):
        adaptive_smooth(t, np.sin(t), order=9)
    with pytest.raises(ParameterError, match="strictly increasing"):
        adaptive_smooth(t[::-1], np.sin(t))
    with pytest.raises(ParameterError, match="max_iter"):
        adaptive_smooth(t, np.sin(t), max_iter=0)
    with pytest.raises(ParameterError, match="tol"):
        adaptive_smooth(t, np.sin(t), tol=-1.0)


def test_the_adaptive_model_refuses_a_record_it_cannot_compute() -> None:
    # Independent route: the Kalman filter of the stationary white snap computes the same
    # likelihood as the banded posterior at one intensity, up to the prior of the first
    # samples (flat there, practically diffuse here) and rounding: with the refined mean,
    # measured 3e-6 to 2e-4 nats per sample on 52 transients with ratios of the noise to
    # the process variance of one sample up to 1e9 (1.1e-5 on the impact at 500 Hz,
    # 0.1 % noise: bound 1e-3). A load step at 1 kHz in 1 % noise puts that ratio at 5e10:
    # the refinement of the mean does not converge there (unrefined, the means were 130
    # sd off and the acceleration error 2127 %), and the loss is infinite.
    from myochain.estimation.adaptive import precision_loss
    from myochain.kinematics.likelihood import fit_noise

    for kind, fs, noise, bad in (("impact", 500, LOW, False), ("force step", 1000, HIGH, True)):
        t, z, _, a = transient(kind, fs, noise)
        f = fit_noise(z, process_model("white-snap", t[1] - t[0]))
        loss = precision_loss(t, z, f.q, f.r, f.log_likelihood)
        assert (loss == np.inf) if bad else (loss <= 1e-3), (kind, loss)
        res = estimate_kinematics(t, z)
        if not bad:
            assert res.left_out == {} and "left out" not in res.choice()
            continue
        # the default leaves it out and says so in its one line; asked for by name, it
        # runs on the Kalman filter's route (below)
        assert set(res.left_out) == {"adaptive"} and "adaptive" not in res.selection
        assert "adaptive left out" in res.choice() and "ill-conditioned" in res.choice()
        # and the stationary models it chooses among are as good as they are alone (the
        # rule for high noise of test_default_follows_transients: within 1.5 points of
        # white jerk; measured 65.47 % against 65.17 %)
        wj = pct_rmse(estimate_kinematics(t, z, model="white-jerk").acceleration[0], a)
        assert pct_rmse(res.acceleration[0], a) <= wj + 1.5
        # by name: the time-varying Kalman filter and smoother, which keeps its digits at
        # that ratio; the same rule against white jerk (measured 64.71 % against 65.17 %)
        ada = estimate_kinematics(t, z, model="adaptive")
        assert pct_rmse(ada.acceleration[0], a) <= wj + 1.5
        assert not adaptive_smooth(t, z, route="banded").accurate


def _jittered_sine(fs: float, seed: int = 7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 1.5 Hz sine of 10 mm with 0.1 mm noise, intervals uniform in 0.7-1.3 / fs."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.7, 1.3, 799) / fs)])
    w = 2 * np.pi * 1.5
    y = 0.01 * np.sin(w * t) + 1e-4 * rng.standard_normal(t.size)
    return t, y, -(w**2) * 0.01 * np.sin(w * t)


def test_uneven_time_stamps_beyond_the_banded_precision_take_the_kalman_route() -> None:
    # At 1 kHz the noise is some 1e10 times the process variance of one sample: the
    # banded precision does not factor at the stationary intensity, and raising the
    # intensity until it did gave an acceleration 1e4 % off with nothing said (a user's
    # trial). Uneven stamps leave no stationary model to fall back on; the fit sees that
    # it is inaccurate and runs again on the time-varying Kalman filter and smoother.
    # Reference: the closed form; on the even grid of the same rate the stationary white
    # snap gives 2.1 % on this sine; within 8 % (measured 4.2 %, the band covering 99.8 %).
    t, y, a = _jittered_sine(1000.0)
    assert not adaptive_smooth(t, y, route="banded").accurate
    fit = adaptive_smooth(t, y)
    assert fit.accurate and fit.route == "Kalman filter"
    assert pct_rmse(fit.mean[2], a) <= 8.0
    assert np.mean(np.abs(fit.mean[2] - a) <= 2 * np.sqrt(fit.variance[2])) >= 0.9
    # At 200 Hz the same motion is within the banded precision: computed on that route,
    # and against the closed form within 10 % (measured 4.6 %; the stationary white snap
    # on the even grid of the same rate gives 3.4 %; the uneven stamps cost about a point).
    t, y, a = _jittered_sine(200.0)
    fit = adaptive_smooth(t, y)
    assert fit.accurate and fit.route == "banded"
    assert pct_rmse(estimate_kinematics(t, y).acceleration[0], a) <= 10.0


def test_kalman_route_is_the_exact_rts_posterior() -> None:
    # Independent route: the estimation core's time-varying Kalman filter + RTS smoother in
    # its plain loop (exact_smoother) for the same chain and fixed q_k as the banded test
    # above (a decade of spread, a burst, two missing samples). Measured (samples 20 to
    # N - 20, relative to each state's spread): means 4e-8 to 1.2e-6 (position to jerk),
    # sd 2.7e-6 relative; the intervals' tr(Ci Cov w) against the banded posterior's
    # 6.7e-6 relative (the banded one forms it as a difference of state covariances).
    # Asserted 7-8 times that.
    from myochain.estimation.adaptive import _KalmanChain

    t, y, r, qk, ref = _interval_case()
    banded = _Chain(t, y, 4)
    sol = _KalmanChain(banded).solve(qk * banded.h**7, r)
    mean, sd = _states(banded, sol)
    inner = slice(20, -20)
    xs, sds = ref.smoothed, np.sqrt(ref.variances("smoothed"))
    for i in range(4):
        err = np.max(np.abs(mean[i, inner] - xs[i, inner])) / np.std(xs[i])
        assert err <= 1e-5, (i, err)
    np.testing.assert_allclose(sd[:, inner], sds[:, inner], rtol=2e-5)
    tr_b = banded.solve(qk * banded.h**7, r)["tr"][20:-20]
    np.testing.assert_allclose(sol["tr"][20:-20], tr_b, rtol=5e-5)

"""Steps the detector did not take: their statistic, their response, the estimate with them.

Independent routes: the exact log-likelihood of the record (the Kalman filter at the final
intensities, the start fitted again by its own least squares at every evaluation) is
quadratic in a step's size, so its central differences give the information and the score
of a candidate step without the signatures' algebra; the smoother run again with the step
as a known input (start fitted again) gives the change of the estimate that the band's
response must equal. Truth: the forces the simulation was driven with.
"""

import numpy as np
import pytest
from test_forces_honest import OWN, _balanced, _record

from myochain import Muscle
from myochain.forces import invert
from myochain.forces import joint as J
from myochain.forces import untaken as U
from myochain.forces.augmented import augmented_model
from myochain.forces.steps import TIME_WINDOW, step_directions


def _box(a, b, size):
    return lambda t: size * ((t >= a) & (t < b))


def _early(params, seed, t0=0.01):
    """P1 up by 3 N ``t0`` s after the start of the record, then P2, P3 and a load."""
    inputs = _balanced(
        _box(t0, 1.0, 3.0), _box(0.3, 0.8, 5.0), _box(0.5, 1.2, 4.0), _box(0.2, 0.9, 6.0)
    )
    return _record(params, inputs, seed=seed, T=1.5)


def _arrays(rec):
    return np.vstack([rec[f"x{k}"] for k in range(5)]), np.asarray(rec["P_ext"])


def _problem(params, rec, est):
    Y, P = _arrays(rec)
    model = augmented_model(Muscle(params), rec.t[1] - rec.t[0], est.basis, est.prior)
    return J._Problem(Muscle(params), model, Y, P, (J._noise_guess(Y), J._noise_floor(Y)))


# a force at its intensity's floor (the paper's muscle, seed 1: f4 at 1.4e-9) and one off
# it (ours, seed 4)
@pytest.fixture(scope="module", params=[("paper", 1), ("own", 4)])
def early(request):
    name, seed = request.param
    params = Muscle().params if name == "paper" else OWN
    rec, truth = _early(params, seed)
    est = J.joint_estimate(Muscle(params), rec.t, *_arrays(rec))
    return params, rec, truth, est


def _candidates(prob, est, monkeypatch):
    """Every candidate the data determine (no odds cut), with the estimate's steps out."""
    q, r = est.intensity, est.noise_sd**2
    jumps = [(s.sample, s.size) for s in est.steps]
    prob.correct_start(q, r, jumps)
    out, ss = prob.run(q, r, jumps, mode="detect")
    monkeypatch.setattr(U, "ODDS_KEPT", 1e-300)
    D = step_directions(prob.model)
    return U.untaken_steps(prob.model, ss, out.whitened, -1e3, D, 1e4), jumps, q, r


def _one(cand, k, u):
    return np.flatnonzero((cand.sample == k) & (cand.index == u))[0]


#: Candidates inside the start's signature (its fit takes part), beyond it and near the end,
#: along one element force (f1) and one part's balanced force (P1).
SAMPLES, DIRECTIONS = (6, 12, 40, 700, 1470), (0, 4)


def _rerun(prob, jumps, q, r, mode):
    """The estimate's run (``mode``) with extra steps, the start fitted again."""

    def run(extra):
        js = sorted(jumps + extra, key=lambda j: j[0])
        prob.correct_start(q, r, js)
        out = prob.run(q, r, js, mode=mode)[0]
        return out.loglik if mode == "likelihood" else out.smoothed

    return run


def _each(cand):
    """(sample, index into the candidates) for every sample and direction tested."""
    return [(k, _one(cand, k, u)) for k in SAMPLES for u in DIRECTIONS]


def _setup(early, monkeypatch, mode):
    """The candidates, the estimate's run with extra steps and that run without any."""
    params, rec, _, est = early
    prob = _problem(params, rec, est)
    cand, jumps, q, r = _candidates(prob, est, monkeypatch)
    run = _rerun(prob, jumps, q, r, mode)
    return cand, run, run([])


def test_statistic_is_the_exact_likelihood_gain(early, monkeypatch):
    cand, loglik, l0 = _setup(early, monkeypatch, "likelihood")
    for k, i in _each(cand):
        e = cand.direction[i]
        up, down = loglik([(k, e)]) - l0, loglik([(k, -e)]) - l0
        info, score = -(up + down), (up - down) / 2
        c = 1 / cand.size_var[i] - 1e-4  # the information (the prior's 1e-4 taken off)
        # measured within 0.7 % (information) and 7 % of the larger of the score and 1
        # (score) on these records; up to 2 % and 13 % on two others. The rest: the
        # start's signature cut per column here, all columns together in its fit
        assert c == pytest.approx(info, rel=0.05)
        assert abs(cand.size[i] * (c + 1e-4) - score) <= 0.3 * max(abs(score), 1.0)


def test_response_is_the_smoother_run_again(early, monkeypatch):
    cand, smoothed, x0 = _setup(early, monkeypatch, "mean")
    bands = early[3]._bands
    for k, i in _each(cand):
        exact = smoothed([(k, cand.direction[i])]) - x0
        lo, X = bands.response(k, cand.direction[i], cand.start[i])
        mine = np.zeros_like(exact)
        mine[:, lo : lo + X.shape[0]] = X.T
        # one linear smoother two ways: measured 2e-7 of the response's largest value
        assert np.abs(mine - exact).max() <= 1e-5 * np.abs(exact).max()


def test_groups_of_alternatives_and_their_probability():
    # closed form: candidates within TIME_WINDOW of each other share one group; a group
    # is likely when its probabilities sum to LIKELY or more
    w = TIME_WINDOW
    samples = np.array([10, 12, 10 + 2 * w, 500, 500 + w, 500 + 2 * w + 1])
    p = np.array([0.3, 0.25, 0.1, 0.2, 0.2, 0.9])
    u = U.UntakenSteps(
        sample=samples,
        direction=np.zeros((6, 4)),
        index=np.zeros(6, dtype=int),
        probability=p,
        size=np.ones(6),
        size_var=np.ones(6),
        passes=np.ones(6, bool),
        start=np.zeros((6, 14)),
    )
    # groups {10, 12} (0.55), {10 + 2w} (0.1), {500, 500 + w} (0.4), {500 + 2w + 1} (0.9)
    assert u.likely() == [(0, pytest.approx(0.55)), (5, pytest.approx(0.9))]
    rest = u.without_groups_of([12])
    assert rest.sample.tolist() == samples[2:].tolist()
    assert u.weight == pytest.approx(p * 2.0)


def test_a_step_just_after_the_start(monkeypatch):
    # Before: on all six records the start's fit took the step, and the estimate read the
    # later level from the first sample on, 2.6-2.9 N off for 10 ms with an sd of 0.1 N,
    # no sample covered, no word. Measured now: the step taken on four (the first samples
    # then within 0.2-1.5 N), a likely step named on one, one unchanged; of the first ten
    # samples the bands cover 68 % pooled. Bounds: at least half covered and at least
    # four of six records taken or named.
    covered, told = [], 0
    for name, seed in (
        ("paper", 1),
        ("own", 2),
        ("paper", 3),
        ("own", 4),
        ("paper", 5),
        ("own", 6),
    ):
        params = Muscle().params if name == "paper" else OWN
        rec, truth = _early(params, seed)
        res = invert(Muscle(params), rec, "joint", kernel_residual=False)
        e = res["f1"][:10] - truth["f1"][:10]
        covered.append(np.abs(e) <= 1.96 * res.sd["f1"][:10])
        took = any(abs(s.sample - 10) <= 2 for s in res.joint.steps)
        named = any(w.startswith("likely steps the detector did not take") for w in res.warnings)
        told += took or named
    assert np.mean(covered) >= 0.5
    assert told >= 4

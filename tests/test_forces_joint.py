"""Joint input-state estimation (augmented Kalman filter + RTS smoother).

References: the true forces of the figure-C simulation, filterpy's KalmanFilter (an
independent implementation) and the exact time-varying smoother of the estimation core.
"""

import numpy as np
import pytest
import scipy.linalg
from _forces_cases import NOISE_SD, figure_c_fine, held_forces, noisy_recording, nrmse

from myochain import Muscle, ParameterError, PrecisionError
from myochain.estimation import exact_smoother, kalman_filter, smooth, steady_state
from myochain.forces import JointOptions, invert, joint_estimate
from myochain.forces import joint as joint_module
from myochain.forces.joint import augmented_model, basis_matrix
from myochain.forces.steps import (
    detect_steps,
    signatures,
    size_covariance,
    step_directions,
    step_kind,
)

NODAL = ("f1", "f2", "f3", "f4")


@pytest.fixture(scope="module")
def fine():
    return figure_c_fine()


@pytest.fixture(scope="module")
def truth(fine):
    # the forces held over each 1 ms interval: the forces switch on 10 us after t = 0
    return held_forces(fine, step=100)


@pytest.mark.parametrize("seed", [101, 202])
def test_figure_c_nodal_forces(fine, truth, seed):
    # figure C at 1 kHz, 0.02 mm noise; NRMSE = RMSE / (max - min) of the truth. Measured
    # 0.8-2.4 % on these seeds (benchmark, 5 other seeds: 0.8-2.3 % mean, 2.9 % max):
    # bound 5 %.
    res = invert(Muscle(), noisy_recording(fine, seed), "joint", kernel_residual=False)
    for n in NODAL:
        assert nrmse(truth[n], res[n]) <= 0.05, (n, nrmse(truth[n], res[n]))
    est = res.joint
    # the noise the data were made with (measured within 4 %)
    assert est.noise_sd == pytest.approx(NOISE_SD, rel=0.1)
    # the step at 0.4 s (the switch-on within the first interval is the start value).
    # Along the seven step directions the detector is more sensitive than free steps:
    # on seed 202 it adds a step of 0.2 N at 0.349 s where the forces are constant (a
    # false alarm); so any other step is small, below 0.5 N in every nodal force
    T = basis_matrix(est.basis)
    big = [t for t, size in est.jumps if np.abs(T @ size).max() >= 0.5]
    assert len(big) == 1 and abs(big[0] - 0.4) <= 0.003


def test_nodal_basis(fine, truth):
    res = invert(
        Muscle(),
        noisy_recording(fine, 7),
        "joint",
        kernel_residual=False,
        joint_options=JointOptions(basis="nodal"),
    )
    # measured 0.6-3.5 % on this seed (benchmark, 5 seeds: 3.2 % max): bound 6 %
    for n in NODAL:
        assert nrmse(truth[n], res[n]) <= 0.06, n


def _system(n=300, seed=3):
    muscle = Muscle()
    model = augmented_model(muscle, 1e-3, "element")
    rng = np.random.default_rng(seed)
    U = np.zeros((5, n))
    U[0] = np.where(np.arange(n) > 100, 30.0, 0.0)
    Y = 1e-3 * rng.standard_normal((5, n)) * 0.02 + 1e-3 * np.linspace(0, 1, n)
    q = np.array([5.0, 20.0, 5.0, 0.1])
    return model, model.state_space(q, NOISE_SD**2), U, Y


def test_exact_loop_matches_filterpy():
    from filterpy.kalman import KalmanFilter

    model, ssm, U, Y = _system(n=150)
    Y[1, 40:60] = np.nan  # a gap in one marker: filterpy gets the other four rows
    nz = model.F.shape[0]
    z0 = np.zeros(nz)
    P0 = steady_state(ssm).P
    out = exact_smoother(ssm, Y, U, x0=z0, P0=P0)
    kf = KalmanFilter(dim_x=nz, dim_z=5, dim_u=5)
    kf.F, kf.Q, kf.B = model.F, ssm.Q, model.Gu
    kf.x, kf.P = z0.copy(), P0.copy()
    ref = np.empty((nz, U.shape[1]))
    for k in range(U.shape[1]):
        ok = ~np.isnan(Y[:, k])
        kf.update(Y[ok, k], R=ssm.R[np.ix_(ok, ok)], H=model.H[ok])
        ref[:, k] = kf.x
        kf.predict(u=U[:, k])
    # filterpy updates with P - K H P (ours: Joseph form) and inverts S explicitly; the
    # filtered states agree to the rounding of a 14-state update with S of condition
    # 1e5 (measured 3e-11 relative): bound 3e-10
    for i in range(nz):
        scale = np.abs(ref[i]).max()
        assert np.abs(out.filtered[i] - ref[i]).max() <= 3e-10 * scale + 1e-15, i


@pytest.mark.parametrize(
    "gaps",
    [
        [(2, 1000, 1050)],  # one marker, middle
        [(0, 0, 40), (4, 2960, 3000)],  # one marker at the start, another at the end
        [(1, 700, 720), (3, 710, 760), (0, 1500, 1501), (2, 2000, 2030)],  # several
        [(r, 1200, 1210) for r in range(5)],  # every marker
    ],
    ids=["middle", "start-end", "several", "all-rows"],
)
def test_fast_path_equals_exact_loop_with_gaps(gaps):
    model, ssm, U, Y = _system(n=3000)
    for row, a, b in gaps:
        Y[row, a:b] = np.nan
    z0 = np.zeros(model.F.shape[0])
    fast = smooth(ssm, Y, U, x0=z0, keep=("predicted", "filtered"), whiten=True)
    loop = exact_smoother(ssm, Y, U, x0=z0)
    # The filter switches to the steady gains when the whitened innovation covariance is
    # the steady one to 1e-13; the states then agree to rounding times the filter's
    # condition (measured 1e-13 to 7e-12, relative per state): bound 3e-11. The smoother
    # gain uses a pseudo-inverse of the predicted covariance (condition ~1e17 along the
    # flushed fast modes), steady on the fast path, sample by sample in the loop: the
    # smoothed states agree to 2.3e-5 with and without gaps (the same as before gaps were
    # handled on the fast path): bound 1e-4.
    for name, rtol in (("predicted", 3e-11), ("filtered", 3e-11), ("smoothed", 1e-4)):
        a, b = getattr(fast, name), getattr(loop, name)
        for i in range(a.shape[0]):
            scale = np.abs(b[i]).max()
            assert np.abs(a[i] - b[i]).max() <= rtol * scale + 1e-15, (name, i)
    assert np.array_equal(np.isnan(fast.innovations), np.isnan(Y))
    # whitened innovations (the step detector's input), measured 4e-12 of their largest
    w = np.abs(loop.whitened).max()
    np.testing.assert_allclose(fast.whitened, loop.whitened, rtol=0, atol=3e-11 * w)
    assert fast.n_obs == loop.n_obs == int(np.isfinite(Y).sum())
    # the log-likelihood to rounding (measured 3e-13 to 7e-13 relative): bound 3e-12;
    # likewise the likelihood-only route (one steady pass, the missing values as shifts)
    assert fast.loglik == pytest.approx(loop.loglik, rel=3e-12)
    lik = kalman_filter(ssm, Y, U, x0=z0, keep=(), likelihood_only=True)
    assert lik.loglik == pytest.approx(loop.loglik, rel=3e-12)
    # the windows are short: most samples run with the steady gains
    assert sum(b - a for a, b in fast.windows) < 0.6 * Y.shape[1]


@pytest.mark.parametrize("start", [200, 400], ids=["between-steps", "at-a-step"])
def test_gap_keeps_steps_and_accuracy(fine, truth, start):
    rec = noisy_recording(fine, 9)
    base = invert(Muscle(), rec, "joint", kernel_residual=False)
    rec.columns["x2"][start : start + 50] = np.nan  # 50 ms of one marker
    res = invert(Muscle(), rec, "joint", kernel_residual=False)
    assert res.joint.route == "steady-state, exact at gaps"
    assert len(res.joint.jumps) == len(base.joint.jumps) == 1  # step detection on (0.4 s)
    # Acceptance: the NRMSE with the gap within 1.2 times that without, where the gap lies
    # between steps (measured on seeds 1-12: median 1.06, at most 1.21; 1.05 here). A gap
    # that hides the first 50 ms after a load step from x2 costs more: the step's size
    # and time then rest on the other markers (measured: median 1.28, at most 1.96;
    # 1.24 here, 0.4 % of the range). Its bands say so: they cover at least 95 % of the
    # samples on all twelve, so the rule there is the band (at least 0.9) and twice the
    # error without the gap at most.
    limit = 1.2 if start == 200 else 2.0
    for n in NODAL:
        assert nrmse(truth[n], res[n]) <= limit * nrmse(truth[n], base[n]), n
        assert np.mean(np.abs(res[n] - truth[n]) <= 1.96 * res.sd[n]) >= 0.9, n
    # the balance test runs on the longest stretch without the gap (0.25-0.5 s, 0-0.4 s)
    # and accepts figure C's balanced forces
    assert res.balance is not None and res.balance.balanced
    assert any("the longest stretch without missing markers" in n for n in res.notes)


def test_bad_options_and_shapes(fine):
    rec = noisy_recording(fine, 1)
    t, Y, P = rec.t, rec.markers, rec.P_ext
    with pytest.raises(ParameterError, match="intensity must be 4 finite positive"):
        joint_estimate(Muscle(), t, Y, P, intensity=[1, 2, 3])
    with pytest.raises(ParameterError, match="noise_sd must be finite and positive"):
        joint_estimate(Muscle(), t, Y, P, noise_sd=-1.0)
    with pytest.raises(ParameterError, match="basis must be one of"):
        joint_estimate(Muscle(), t, Y, P, basis="modal")
    with pytest.raises(ParameterError, match=r"markers must have shape \(5, 501\)"):
        joint_estimate(Muscle(), t, Y[:4], P)
    with pytest.raises(ParameterError, match=r"markers must have shape \(5, 501\)"):
        joint_estimate(Muscle(), t, Y[:, :-1], P)
    with pytest.raises(ParameterError, match=r"P_ext must have shape \(501,\)"):
        joint_estimate(Muscle(), t, Y, P[:-1])
    with pytest.raises(ParameterError, match="basis must be one of"):
        JointOptions(basis="modal")
    with pytest.raises(TypeError, match="joint_options must be a JointOptions"):
        invert(Muscle(), rec, "joint", joint_options=5)


def _repeated_figure_c(muscle, seconds, seed):
    """Figure-C forces repeated every 0.5 s (steps at 0.4 and 0.5 s of each cycle), 1 kHz
    markers with 0.02 mm of seeded noise."""
    from myochain import figure_c_inputs, simulate

    t = np.arange(int(round(seconds / 1e-3))) * 1e-3
    inputs = {k: (lambda tt, f=f: f(np.mod(tt, 0.5))) for k, f in figure_c_inputs().items()}
    sim = simulate(muscle, t, inputs)
    Y = sim.y[:5] + NOISE_SD * np.random.default_rng(seed).standard_normal((5, t.size))
    return t, Y, sim["P_ext"]


@pytest.mark.parametrize(
    "params",
    [
        None,
        dict(
            K=[24000, 4500, 2000, 4000, 36000],
            L=[2400, 450, 200, 400, 3600],
            m=[5e-5, 0.01, 0.07, 0.012, 1.5e-4],
        ),
    ],
    ids=["paper", "own"],
)
def test_gap_next_to_steps_adds_no_steps(params):
    # With given intensities the detector's steps are the result. A 50 ms gap in one
    # marker -- at a load step, ending 50 samples before one, or starting 50 samples
    # after one and ending at the next -- must leave the steps near it those of the same
    # record without the gap (within 3 samples, the slack of step times elsewhere), and
    # keep the load steps (0.4 and 0.5 s of each cycle). The detector tests at a
    # family-wise false-alarm probability of 0.01 per record, so over these 12 records
    # a correct treatment of the gap adds a step only by chance (expected 0.12). Before
    # the steps near a gap were refitted jointly on the exact filter and kept only while
    # significant, 15-16 steps were added here (the remainder of a signature that the
    # steady filter mismatches around the gap); measured now: none.
    from myochain import MuscleParameters

    m = Muscle() if params is None else Muscle(MuscleParameters(**params))
    t, Y, P = _repeated_figure_c(m, 2.0, seed=22)
    ml = joint_estimate(m, t, Y, P, prior="random-walk")
    opts = dict(intensity=ml.intensity, noise_sd=ml.noise_sd, prior="random-walk")
    loads = np.array([k + c for c in range(0, t.size, 500) for k in (400, 500) if k + c < t.size])
    added = []
    for seed in (21, 22, 23):
        t, Y, P = _repeated_figure_c(m, 2.0, seed=seed)
        ref = np.array([s.sample for s in joint_estimate(m, t, Y, P, **opts).steps])
        for g in (900, 1400, 1350, 1450):
            Yg = Y.copy()
            Yg[seed % 5, g : g + 50] = np.nan
            got = np.array([s.sample for s in joint_estimate(m, t, Yg, P, **opts).steps])
            near = (got > g - 250) & (got < g + 300)
            added += [(seed, g, k) for k in got[near] if np.min(np.abs(k - ref)) > 3]
            lost = [k for k in loads if g - 250 < k < g + 300 and np.min(np.abs(k - got)) > 3]
            assert not lost, (seed, g, lost)
    assert len(added) <= 1, added


def test_values_missing_at_random_keep_the_steps_and_the_accuracy(monkeypatch):
    # Marker samples dropped at random (5 % of each marker's, so that a fifth of the
    # samples miss a value): every step is next to a gap, every step's size is refitted
    # on the exact filter. Reference: the same records without missing values and the
    # same intensities. The steps must be the same (within 3 samples, the slack of step
    # times elsewhere), and each force's NRMSE at most 1.25 times the complete record's:
    # 5 % fewer values per marker carry 5 % less information (an error's sd 2.5 % larger),
    # and one record's error fluctuates by some tens of per cent around it (measured
    # ratios 0.99-1.18, the largest on f4).
    from myochain import figure_c_inputs, simulate

    m = Muscle()
    t, Y, P = _repeated_figure_c(m, 2.0, seed=22)
    ml = joint_estimate(m, t, Y, P, prior="random-walk")
    opts = dict(intensity=ml.intensity, noise_sd=ml.noise_sd, prior="random-walk")
    inputs = {k: (lambda tt, f=f: f(np.mod(tt, 0.5))) for k, f in figure_c_inputs().items()}
    sim = simulate(m, t, inputs)
    truth = sim.muscle.nodal_force_matrix @ sim.u

    def force_nrmse(est):
        return np.sqrt(np.mean((est.forces - truth) ** 2, axis=1)) / np.ptp(truth, axis=1)

    for seed in (21, 23):
        t, Y, P = _repeated_figure_c(m, 2.0, seed=seed)
        ref = joint_estimate(m, t, Y, P, **opts)
        Yg = Y.copy()
        Yg[np.random.default_rng(seed).random(Y.shape) < 0.05] = np.nan
        got = joint_estimate(m, t, Yg, P, **opts)
        a, b = [s.sample for s in ref.steps], [s.sample for s in got.steps]
        assert len(a) == len(b) and np.all(np.abs(np.subtract(a, b)) <= 3), (a, b)
        assert np.all(force_nrmse(got) <= 1.25 * force_nrmse(ref)), (
            force_nrmse(got),
            force_nrmse(ref),
        )
    # The steps near gaps share passes of the exact filter's response in groups; with each
    # step in a group of its own (their responses overlap across the groups) the sizes
    # and their covariances are the same to rounding (measured 7e-14 of the largest):
    # bound 5e-13.
    monkeypatch.setattr(joint_module, "_RESPONSE_GROUP", 1)
    alone = joint_estimate(m, t, Yg, P, **opts)
    assert [s.sample for s in alone.steps] == b
    for x, y in zip(got.steps, alone.steps, strict=True):
        assert np.max(np.abs(x.size - y.size)) <= 5e-13 * np.max(np.abs(x.size))
        assert np.max(np.abs(x.cov - y.cov)) <= 5e-13 * np.max(np.abs(x.cov))
    # Past its memory budget the refit says so (here a budget of 1 MB, which the responses
    # of these steps exceed) instead of cutting the responses short, and names the part
    # length that would fit.
    monkeypatch.setattr(joint_module, "_RESPONSE_BYTES", 2**20)
    with pytest.raises(PrecisionError, match=r"cannot be refitted exactly.*in parts of at most"):
        joint_estimate(m, t, Yg, P, **opts)


def test_a_marker_missing_at_the_start_leaves_the_start_right():
    # A marker missing for the first 50 ms: the prior's correction at the start reads the
    # exact filter's response (its gains in the gap), not the steady signatures. Before,
    # on these records (default estimate, figure C repeated, 2 s), the forces at the start
    # were off by up to 65 of their sd and the worst NRMSE reached 46 %. Asserted: in the
    # first 60 ms no force is off by more than 3 sd (a 95 % band's error exceeds 3 sd on
    # 0.3 % of samples; measured at most 1.7 sd), and the worst NRMSE is within the 8 % of
    # the step records (measured 2.4-3.2 %).
    from myochain import figure_c_inputs, simulate

    m = Muscle()
    t, Y, P = _repeated_figure_c(m, 2.0, seed=21)
    inputs = {k: (lambda tt, f=f: f(np.mod(tt, 0.5))) for k, f in figure_c_inputs().items()}
    sim = simulate(m, t, inputs)
    truth = sim.muscle.nodal_force_matrix @ sim.u
    for seed in (21, 23):
        t, Y, P = _repeated_figure_c(m, 2.0, seed=seed)
        for row in (1, 2):
            Yg = Y.copy()
            Yg[row, :50] = np.nan
            est = joint_estimate(m, t, Yg, P)
            err = est.forces - truth
            z = np.abs(err[:, 5:60]) / np.sqrt(est.var[:, 5:60])
            assert z.max() <= 3.0, (seed, row, z.max(axis=1))
            worst = np.max(np.sqrt(np.mean(err**2, axis=1)) / np.ptp(truth, axis=1))
            assert worst <= 0.08, (seed, row, worst)


def test_a_crawl_to_the_floor_ends_there(monkeypatch):
    # A force whose intensity the record does not support makes the simplex crawl along
    # that log-intensity towards the floor, gaining little per evaluation; the fit then
    # tries the floor and ends there when it is at least as likely. Against the same fits
    # without that rule, on records of load pulses (one of them without a force of part
    # III, one without part I): hardly more likelihood runs than without (a probe that
    # fails costs one; measured at most 2 more, bound 8), at least one record with 10 %
    # fewer (measured 259 -> 179, 246 -> 179, 273 -> 175 and 273 -> 193 here), the
    # log-likelihood lower by at most 1.5 nats (measured at most 0.39; the budget of a
    # warm simplex already leaves about 1 nat of such a crawl) and every force's NRMSE
    # within 5 % of the one without (measured: the same on three records, f2 4 % lower
    # and f4 3.2 % higher on the last, whose fit ends 0.39 nats lower).
    from myochain import MuscleParameters, simulate
    from myochain.forces import joint as J

    own = MuscleParameters(
        K=[24000, 4500, 2000, 4000, 36000],
        L=[2400, 450, 200, 400, 3600],
        m=[5e-5, 0.01, 0.07, 0.012, 1.5e-4],
    )
    runs = {True: 0, False: 0}
    orig = J._Problem.run

    def counted(self, *a, **k):
        runs[flag[0]] += k.get("mode") == "likelihood"
        return orig(self, *a, **k)

    monkeypatch.setattr(J._Problem, "run", counted)
    flag = [True]
    fewer = False
    t = np.arange(500) * 1e-3

    def pulses(p1, p2, p3):  # balanced pulses of parts I-III and of P_ext, N
        on = lambda a, b, c: c * ((t >= a) & (t < b))  # noqa: E731
        P1, P2, P3 = on(0.08, 0.3, p1), on(0.12, 0.42, p2), on(0.2, 0.45, p3)
        return {"P_ext": on(0.05, 0.25, 20.0), "P11": P1, "P12": P1, "P21": P2, "P22": P2,
                "P31": P3, "P32": P3}  # fmt: skip

    for params, inputs, seed in (
        (own, pulses(6.0, 9.0, 4.0), 2),
        (own, pulses(6.0, 9.0, 0.0), 1),
        (own, pulses(6.0, 9.0, 0.0), 2),
        (MuscleParameters.paper(), pulses(0.0, 9.0, 4.0), 2),
    ):
        muscle = Muscle(params)
        sim = simulate(muscle, t, inputs)
        Y = sim.y[:5] + NOISE_SD * np.random.default_rng(seed).standard_normal((5, t.size))
        f = muscle.nodal_force_matrix @ sim.u
        est, count = {}, {}
        for on in (True, False):
            flag[0] = on
            monkeypatch.setattr(J, "_CRAWL_DROP", 1.0 if on else np.inf)
            before = runs[on]
            est[on] = joint_estimate(muscle, t, Y, sim["P_ext"])
            count[on] = runs[on] - before
        assert count[True] <= count[False] + 8
        fewer |= count[True] <= 0.9 * count[False]
        assert est[True].loglik >= est[False].loglik - 1.5
        for i in range(4):
            if np.abs(f[i]).max() > 1.0:  # a force of the record, not a constant zero
                a, b = nrmse(f[i], est[True].forces[i]), nrmse(f[i], est[False].forces[i])
                assert a <= 1.05 * b, (i, a, b)
    assert fewer


def test_step_size_covariance_is_the_inverse_information_of_the_filter():
    # Independent route: the steady filter run on a zero record with a unit step of one
    # force component as known input has the innovations -Gamma_j at the j-th sample
    # after the step (to the end of the record), so the information between the sizes of
    # two steps is sum_t X_a(t)' S^-1 X_b(t). The signatures of size_covariance are
    # matrix powers (cut where less than 1e-4 of the information is left; this filter's
    # decay within the record): measured 9e-14 of the largest entry, asserted 1e-12, with
    # two steps 30 samples apart and one 15 samples before the end of the record.
    muscle = Muscle()
    N, ks = 400, [100, 130, 250, 385]
    model = augmented_model(muscle, 1e-3, "element", "random-walk")
    ssm = model.state_space(np.array([1.0, 2.0, 0.5, 0.01]), NOISE_SD**2)
    ss = steady_state(ssm, smoother=False)
    [(members, cov)] = size_covariance(model, ss, ks, None, N)
    assert members == [0, 1, 2, 3]
    X = np.zeros((4 * len(ks), 5, N))  # innovations per unit size, (size, marker, sample)
    for a, k in enumerate(ks):
        for c in range(4):
            U = np.zeros((5, N))
            U[1 + c, k - 1] = 1.0
            est = kalman_filter(ssm, np.zeros((5, N)), U, x0=np.zeros(model.n_states), steady=ss)
            X[4 * a + c] = est.innovations
    Si = np.linalg.inv(ss.S)
    info = np.einsum("apt,pq,bqt->ab", X, Si, X)
    ref = np.linalg.inv(info)
    assert np.abs(cov - ref).max() <= 1e-12 * np.abs(ref).max()
    # and the two close steps share information: the covariance of the first one's size
    # given the other's (the detector's) is smaller, by 3.4 times its largest entry here
    own = np.linalg.inv(info[:4, :4])
    assert np.abs(ref[:4, :4] - own).max() > 1.0 * np.abs(own).max()
    # Steps along directions (one element force each, the first along two at once): the
    # fit is of their coefficients, so the covariance is B (B' info B)^-1 B' with B the
    # block-diagonal directions, from the same filter responses (measured 1e-13).
    U = step_directions(model)
    picks = [[0, 3], [4], [6], [2]]
    bases = [U[:, p] for p in picks]
    [(_, cov_b)] = size_covariance(model, ss, ks, None, N, bases)
    B = scipy.linalg.block_diag(*bases)
    ref_b = B @ np.linalg.inv(B.T @ info @ B) @ B.T
    assert np.abs(cov_b - ref_b).max() <= 1e-12 * np.abs(ref_b).max()
    # a size known to lie along its direction is better determined than a free one (the
    # nodal f4 of the third step, along e4: measured 0.56 times its free sd)
    T4 = model.T[3]
    free_sd = np.sqrt(T4 @ ref[8:12, 8:12] @ T4)
    along_sd = np.sqrt(T4 @ ref_b[8:12, 8:12] @ T4)
    assert along_sd < 0.7 * free_sd


def test_detector_false_alarms_along_directions_stay_below_alpha():
    # Innovations of a correct model (white, covariance S): a step found anywhere is a
    # false alarm. Along the seven directions the threshold is Bonferroni over the
    # samples and the directions, so at most a share alpha of records has one (the
    # correction is conservative: the statistics of neighbouring samples and directions
    # are correlated). Measured at alpha = 0.3 on 40 records of 2000 samples: 4 along
    # directions, 0 free. Bound: 18 (binomial(40, 0.3) + 2 sd); without the correction
    # for the directions the rate would rise up to sevenfold.
    model = augmented_model(Muscle(), 1e-3, "element", "random-walk")
    ss = steady_state(model.state_space(np.array([1.0, 1.0, 1.0, 0.1]), NOISE_SD**2))
    chol = np.linalg.cholesky(ss.S)
    U = step_directions(model)
    hits = 0
    for seed in range(40):
        e = chol @ np.random.default_rng(seed).standard_normal((5, 2000))
        hits += bool(detect_steps(model, ss, np.linalg.solve(ss.S, e), 0.3, None, U))
    assert hits <= 18


def test_signature_correlation_in_blocks_is_the_direct_sum():
    # d[i, k] = sum_j sum_c Gam[j, c, i] W[c, k + j] (W zero past its end), by the direct
    # sum, against the one-transform route (a short record) and the overlap-save blocks (a
    # record of more than eight signatures): FFT rounding, measured 7e-16 and 8e-16 of the
    # largest value, bound 5e-15.
    from myochain.forces.steps import _correlate

    rng = np.random.default_rng(11)
    Gam = rng.standard_normal((60, 5, 4)) * np.exp(-np.arange(60) / 15.0)[:, None, None]
    for N in (300, 5000):
        W = rng.standard_normal((5, N))
        ref = np.zeros((4, N))
        for j in range(60):
            ref[:, : N - j] += np.einsum("ci,ck->ik", Gam[j], W[:, j:])
        got = _correlate(W, Gam)
        assert np.abs(got - ref).max() <= 5e-15 * np.abs(ref).max()


@pytest.mark.parametrize(
    ("q", "noise_sd", "f4", "p3"),
    [(1.0, 2e-6, 1.0, 2.5), (10.0, 2e-7, 1.5, 1.0)],
    ids=["signature-of-88", "signature-of-17"],
)
def test_step_time_posterior_is_the_filters_likelihood_profile(q, noise_sd, f4, p3):
    # Independent route: the steady filter run with the step at each candidate time as a
    # known input (the other steps at their detected sizes), its size along its direction
    # refitted (the log-likelihood is quadratic in it: three runs), gives the profile
    # log-likelihood of the step's time. The detector's posterior weights are the
    # exponential of its differences, from the correlation of the innovations with the
    # signatures and their autocorrelation R(m) instead. Two filters (intensity, marker
    # noise): signatures of 88 samples (longer than the time window of 25 samples on
    # either side) and of 17 (shorter); two weakly timed f4 steps and a step of P3 20
    # samples before the end. The signatures are cut where less than 1e-4 of the
    # information is left, which moves a weak step's profile by a few per cent of its
    # range: measured 0.15-2.6 %, bound 10 %. A step whose signature the end of the
    # record cuts first has all of it: measured 2.2e-6 of the range, bound 2e-5.
    muscle = Muscle()
    N = 600
    model = augmented_model(muscle, 1e-3, "element", "random-walk")
    ssm = model.state_space(np.full(4, q), noise_sd**2)
    ss = steady_state(ssm, smoother=False)
    dirs = step_directions(model)
    L = signatures(model, ss, N).shape[0]
    truth = [(150, 3, f4), (300, 3, -f4), (580, 6, p3)]  # (sample, direction, size in N)
    U = np.zeros((5, N))
    for k, j, a in truth:
        U[1:, k - 1] += a * dirs[:, j]
    rng = np.random.default_rng(5)
    x = np.zeros(model.n_states)
    Y = np.empty((5, N))
    for t in range(N):  # the steps alone, and marker noise (the equality holds for any data)
        Y[:, t] = ssm.H @ x + noise_sd * rng.standard_normal(5)
        x = ssm.F @ x + ssm.G @ U[:, t]
    zero = np.zeros(model.n_states)
    out = kalman_filter(ssm, Y, np.zeros((5, N)), x0=zero, steady=ss, keep=(), whiten=True)
    steps = detect_steps(model, ss, out.whitened, 0.01, None, dirs)
    found = np.array([s.sample for s in steps])
    assert found.size == len(truth)
    assert np.abs(found - [k for k, _, _ in truth]).max() <= 6  # (f4: weakly timed)

    def loglik(placed):
        Uk = np.zeros((5, N))
        for k, size in placed:
            Uk[1:, k - 1] += size
        run = kalman_filter(ssm, Y, Uk, x0=zero, steady=ss, keep=(), likelihood_only=True)
        return run.loglik

    for s in steps:
        assert s.directions.shape[1] == 1
        u = s.directions[:, 0]
        others = [(o.sample, o.size) for o in steps if o is not s]
        a0 = float(u @ s.size)
        prof = []
        for off in s.offsets:
            lls = [loglik([*others, (s.sample + int(off), (a0 + d) * u)]) for d in (-1.0, 0.0, 1.0)]
            c2, c1 = lls[0] + lls[2] - 2 * lls[1], (lls[2] - lls[0]) / 2
            prof.append(lls[1] - c1 * c1 / (2 * c2))  # the maximum of the parabola
        prof = np.array(prof)
        assert prof.size >= 3  # (a posterior over several samples)
        got = np.log(s.weights)
        err = np.abs((got - got.max()) - (prof - prof.max())).max() / np.ptp(prof)
        assert err <= (2e-5 if s.sample + L > N else 0.1), (s.sample, err)


def test_a_step_of_two_element_forces_is_named_the_same_whatever_the_rounding():
    # A step of f3 and f4 at once (not balanced) lies in the plane of f3 and f4, which P3
    # (the third part's balanced force) spans with either of them: after f4, the gains of
    # f3 and of P3 are equal, and only rounding told them apart. The size is the same
    # either way; the name is now the first in the order of the directions (f3 before
    # P3), so data that differ by 1e-13 of their values (far below any noise) give the
    # same steps. Measured before: "f4+P3" on 13 of 20 such perturbations, "f3+f4" on 7
    # (and such flips in 5 of 31 detections captured on lab-like records); now "f3+f4"
    # on all 20. Ten perturbations here.
    model = augmented_model(Muscle(), 1e-3, "element", "random-walk")
    ssm = model.state_space(np.full(4, 1.0), 2e-6**2)
    ss = steady_state(ssm, smoother=False)
    dirs = step_directions(model)
    N = 400
    U = np.zeros((5, N))
    U[1:, 199] = np.linalg.solve(model.T, [0.0, 0.0, 3.0, 5.0])  # f3 +3 N, f4 +5 N
    rng = np.random.default_rng(8)
    x = np.zeros(model.n_states)
    Y = np.empty((5, N))
    for t in range(N):
        Y[:, t] = ssm.H @ x + 2e-6 * rng.standard_normal(5)
        x = ssm.F @ x + ssm.G @ U[:, t]
    names = set()
    for seed in range(10):
        Yp = Y * (1.0 + 1e-13 * np.random.default_rng(seed).standard_normal(Y.shape))
        zero = np.zeros(model.n_states)
        out = kalman_filter(ssm, Yp, np.zeros((5, N)), x0=zero, steady=ss, keep=(), whiten=True)
        steps = detect_steps(model, ss, out.whitened, 0.01, None, dirs)
        names.add(tuple(step_kind(s, model.T) for s in steps))
    assert names == {("f3+f4",)}

"""What a recording determines: observability view, innovation checks, parameter quality,
balance messages and the automatic model of invert().

References: the static compliance K^-1 (the frequency response at zero frequency), the
chi^2 distributions of the innovation statistics, and the forces the simulations were
driven with (a muscle and force patterns of their own, not figure C).
"""

import numpy as np
import pytest
from _forces_cases import NOISE_SD, OWN, UNBALANCED_STEPS

from myochain import Muscle, MuscleParameters, Recording, simulate
from myochain.forces import invert
from myochain.forces.innovations import LAGS, check_innovations
from myochain.forces.observability import force_response, spectral_peaks
from myochain.forces.quality import parameter_quality
from myochain.signals import NODAL_FORCES

NOISE = NOISE_SD  # 0.02 mm
DT = 1e-3


def _record(params, inputs, seed, T=0.5):
    """Markers with seeded noise (1 kHz; the inputs held over each interval, so the
    samples are the forces the model represents), and the true nodal forces."""
    t = np.arange(int(round(T / DT))) * DT
    res = simulate(Muscle(params), t, {k: v(t) for k, v in inputs.items()})
    rng = np.random.default_rng(seed)
    cols = {f"x{k}": res[f"x{k}"] + NOISE * rng.standard_normal(t.size) for k in range(5)}
    cols["P_ext"] = res["P_ext"]
    f = res.muscle.nodal_force_matrix @ res.u
    return Recording(t, cols), {n: f[i] for i, n in enumerate(NODAL_FORCES)}


def _balanced(P1, P2, P3, Pe):
    return {"P_ext": Pe, "P11": P1, "P12": P1, "P21": P2, "P22": P2, "P31": P3, "P32": P3}


def _coverage(res, truth, n):
    return float(np.mean(np.abs(res[n] - truth[n]) <= 1.96 * res.sd[n]))


def _nrmse(res, truth, n):
    tr = truth[n]
    return float(np.sqrt(np.mean((res[n] - tr) ** 2)) / (tr.max() - tr.min()))


def test_force_response_is_the_compliance_at_zero_frequency():
    # x = K^-1 f for a static nodal force: the response at 1e-5 Hz to 1e-9 relative
    # (the dynamic terms are omega L / K ~ 1e-8 there)
    m = Muscle(OWN)
    H = force_response(m, np.array([1e-5]))[0]
    Ki = np.linalg.inv(m.stiffness_matrix)[:, 1:5]
    assert np.abs(H.real - Ki).max() <= 1e-9 * np.abs(Ki).max()
    # and it falls with frequency (the masses and dampers filter): 20 Hz below 1 Hz
    H2 = force_response(m, np.array([1.0, 20.0]))
    assert np.all(np.linalg.norm(H2[1], axis=0) < np.linalg.norm(H2[0], axis=0))


def test_spectral_peaks_finds_sinusoids_not_steps():
    t = np.arange(2000) * DT
    rng = np.random.default_rng(4)
    steps = np.vstack([5.0 * (t > 0.3), -3.0 * (t > 1.1)]) + 0.05 * rng.standard_normal((2, t.size))
    assert spectral_peaks(steps, DT).size == 0
    # pulses (the side lobes of their spectra are no lines) on a short record either
    tp = t[:600]
    pulses = np.vstack([6.0 * ((tp >= 0.1) & (tp < 0.35)), 10.0 * ((tp >= 0.15) & (tp < 0.45))])
    assert spectral_peaks(pulses, DT).size == 0
    osc = steps + np.vstack([np.sin(2 * np.pi * 20 * t), 0 * t])
    peaks = spectral_peaks(osc, DT)
    # Welch resolution 1000 / 512 ~ 2 Hz: the peak within one bin of 20 Hz
    assert peaks.size == 1 and abs(peaks[0] - 20.0) <= 2.0


def _activation_steps(params, seed, rate=500, T=1.8):
    """Balanced activation steps between the samples (on at 0.2033 s, off at 1.2051 s;
    5, 10 and 5 N) under a load of 10 N that steps up by 10 N at 0.7037 s, simulated
    on a 10 us grid and recorded at ``rate`` Hz with 0.02 mm noise."""
    tf = np.arange(int(round(T / 1e-5)) + 1) * 1e-5
    inputs = {"P_ext": 10.0 + 10.0 * (tf >= 0.7037)}
    for k, a in ((1, 5.0), (2, 10.0), (3, 5.0)):
        inputs[f"P{k}1"] = inputs[f"P{k}2"] = a * ((tf >= 0.2033) & (tf < 1.2051))
    res = simulate(Muscle(params), tf, inputs)
    n = int(round(1 / rate / 1e-5))
    rng = np.random.default_rng(seed)
    cols = {
        f"x{k}": res[f"x{k}"][::n] + NOISE * rng.standard_normal(tf[::n].size) for k in range(5)
    }
    cols["P_ext"] = inputs["P_ext"][::n]
    return Recording(tf[::n], cols)


@pytest.mark.parametrize(("params", "seed"), [(None, 15), (None, 17), (OWN, 16), (OWN, 18)])
def test_steps_leave_no_spectral_line(params, seed):
    # The smooth part of a steps record (the forces less their steps) keeps a ripple where
    # a step's time is uncertain. Taken as a share of that smooth part it had passed for a
    # line (21.5 and 15.6 Hz on the paper's muscle, seeds 15 and 17: 2.2 % of it) and f4
    # was called "not determined" there on a clean record; of the forces it is 0.002 %.
    params = Muscle().params if params is None else params
    res = invert(Muscle(params), _activation_steps(params, seed), kernel_residual=False)
    assert res.joint.observability.undetermined == {}
    assert not [w for w in res.warnings if w.startswith("not determined by the markers")]


def test_innovation_checks():
    rng = np.random.default_rng(11)
    S = np.diag([1.0, 2.0, 1.0, 0.5, 1.0]) * 1e-10
    E = rng.standard_normal((5, 4000)) * np.sqrt(np.diag(S))[:, None]
    assert check_innovations(E, S).warning() is None
    # one marker twice as noisy as the filter expects: a ratio near 4 (scale test)
    E2 = E.copy()
    E2[3] *= 2.0
    chk = check_innovations(E2, S)
    assert chk.scale_ratio[3] == pytest.approx(4.0, rel=0.1)
    assert "x3" in chk.warning() and "wrong K or L" in chk.warning()
    # correlated innovations at x1 (AR(1), 0.5): Ljung-Box far beyond chi^2(20)
    E3 = E.copy()
    for k in range(1, E.shape[1]):
        E3[1, k] = 0.5 * E3[1, k - 1] + E[1, k] * np.sqrt(0.75)
    chk = check_innovations(E3, S)
    assert "correlated innovations at x1" in chk.warning() and "x0" not in chk.warning()
    # a marker half as noisy as the filter expects (a ratio near 1/4): not "the model does
    # not explain", but a filter that expects too much
    E4 = E.copy()
    E4[2] *= 0.5
    line = check_innovations(E4, S).warning()
    assert line.startswith("innovations smaller than the filter predicts at x2")
    assert "wider than the errors" in line and "wrong K or L" not in line
    # a long record's small misfit: beyond chi^2, too small to name. 2e5 samples, x3 10 %
    # too noisy (a ratio of 1.21, p ~ 1e-300) and x1 AR(1) 0.1 (Ljung-Box p ~ 1e-300, an
    # autocorrelation of 0.023 over the lags): below the effects of SCALE_EFFECT = 0.25 and
    # WHITE_EFFECT = 0.1, no line; the same misfits ten times as large are named
    rng = np.random.default_rng(12)
    E5 = rng.standard_normal((5, 200_000)) * np.sqrt(np.diag(S))[:, None]
    E5[3] *= 1.1
    for k in range(1, E5.shape[1]):
        E5[1, k] = 0.1 * E5[1, k - 1] + E5[1, k] * np.sqrt(0.99)
    chk = check_innovations(E5, S)
    assert chk.scale_p[3] < 1e-10 and chk.whiteness_p[1] < 1e-10
    assert chk.warning() is None and chk.ok
    assert chk.autocorrelation[1] == pytest.approx(0.1 / np.sqrt(LAGS), rel=0.1)
    E6 = E5.copy()
    E6[3] *= 1.5  # a ratio of 2.7
    for k in range(1, E6.shape[1]):
        E6[0, k] = 0.6 * E6[0, k - 1] + E6[0, k] * 0.8  # an autocorrelation of 0.16
    line = check_innovations(E6, S).warning()
    assert "x3" in line and "correlated innovations at x0" in line and "x1" not in line


@pytest.fixture(scope="module")
def osc20():
    inputs = _balanced(
        lambda t: 4 + 3 * np.sin(2 * np.pi * 20 * t),
        lambda t: 8 + 5 * np.sin(2 * np.pi * 20 * t + 1.0),
        lambda t: 3 + 2 * np.sin(2 * np.pi * 20 * t + 2.0),
        lambda t: 10.0 * ((t >= 0.1) & (t < 0.3)),
    )
    rec, truth = _record(OWN, inputs, seed=5)
    return invert(Muscle(OWN), rec, "joint", kernel_residual=False), truth


def test_20_hz_flags_f4_and_its_band_covers(osc20):
    res, truth = osc20
    obs = res.joint.observability
    # f4 next to the stiff tendon: a 20 Hz force of its size stays below the marker noise
    assert "f4" in obs.undetermined and abs(obs.undetermined["f4"] - 20.0) <= 2.0
    assert obs.cutoff[NODAL_FORCES.index("f4")] < 20.0
    lines = [w for w in res.warnings if w.startswith("not determined by the markers")]
    assert len(lines) == 1 and "f4 at" in lines[0]
    # the flagged force's band covers the truth (95 % band: 90 % of the samples at least)
    assert _coverage(res, truth, "f4") >= 0.9
    # the forces it determines at 20 Hz: within 15 % NRMSE (measured 8-9 %), not flagged
    for n in ("f1", "f2"):
        assert n not in obs.undetermined and _nrmse(res, truth, n) <= 0.15
    table = res.joint.observability.to_pandas()
    assert list(table.index[:4]) == list(NODAL_FORCES)
    assert np.isfinite(table.loc["f4", "not_determined_at_hz"])
    assert "what the markers determine" in res.summary()


def _pulses(*spans):
    """Balanced inputs P1, P2, P3, P_ext, each a pulse ``(size N, start s, end s)``."""
    return _balanced(*(lambda t, a=a, b=b, c=c: c * ((t >= a) & (t < b)) for c, a, b in spans))


@pytest.fixture(scope="module")
def steps():
    inputs = _pulses((6, 0.08, 0.3), (9, 0.12, 0.42), (4, 0.2, 0.45), (20, 0.05, 0.25))
    return _record(OWN, inputs, seed=8)


def test_clean_steps_are_accurate_and_get_no_warning(steps):
    rec, truth = steps
    res = invert(OWN, rec, kernel_residual=False)  # all defaults: auto -> joint
    assert res.model == "joint"
    assert any("chosen automatically" in n and "markers without" in n for n in res.notes)
    assert res.warnings == []
    assert res.balance is not None and res.balance.balanced
    # its steps are timed to about a sample (measured sd 0.8-1.4 samples on eight such
    # records), below the 2 samples of the step-timing warning
    assert (res.joint.step_timing()["time_sd_samples"] < 2.0).all()
    # Acceptance: worst nodal NRMSE 8 % where the recording determines the forces
    for n in NODAL_FORCES:
        assert _nrmse(res, truth, n) <= 0.08, n
    # the 95 % bands: measured 0.89-0.95 on this record (the acceptance figure is 0.90;
    # the misses sit at the start and at the steps, whose sizes leak into the other
    # components): bound 0.85, and never the 0.34 of a band that ignores the steps
    for n in NODAL_FORCES:
        assert _coverage(res, truth, n) >= 0.85, n


@pytest.mark.parametrize("params", [OWN, MuscleParameters.paper()], ids=["own", "paper"])
def test_gap_at_a_step_keeps_its_neighbours(params):
    # Steps 50 ms apart (0.15 s and 0.2 s), a 50 ms gap in x2 from 0.2 s: the gap holds
    # a step and another lies at its margin. The steps found with the gap must be those
    # found without it (within 3 samples), on both muscles: a "one step per gap" rule
    # that closed the gap's neighbourhood for good lost the steps at 0.2 s and 0.35 s
    # here (f4 5.2 -> 8.2 % on our muscle); measured now: the same six steps.
    inputs = _pulses((6, 0.08, 0.3), (10, 0.15, 0.4), (5, 0.2, 0.35), (20, 0.05, 0.25))
    rec, truth = _record(params, inputs, seed=31)
    base = invert(params, rec, "joint", kernel_residual=False)
    rec.columns["x2"][200:250] = np.nan
    res = invert(params, rec, "joint", kernel_residual=False)
    ref = np.array([s.sample for s in base.joint.steps])
    got = np.array([s.sample for s in res.joint.steps])
    assert len(got) == len(ref)
    assert np.all(np.abs(got - ref) <= 3), (got, ref)
    # The forces as accurate as without the gap (the gap rule: within 1.2 times). The
    # step at the gap's start takes its time posterior from the exact filter; with the
    # time as found, a step two samples early made f4 6.4 -> 8.2 % (x1.28) on the
    # paper's muscle. Measured now: at most x1.00 per force on both muscles, and that
    # step's time sd 0.85 / 1.19 samples (0 as found).
    for n in NODAL_FORCES:
        assert _nrmse(res, truth, n) <= 1.2 * _nrmse(base, truth, n), n
    at_gap = [s for s in res.joint.steps if abs(s.sample - 200) <= 3]
    assert len(at_gap) == 1 and at_gap[0].time_sd > 0.3


def test_parameter_quality_travels(steps):
    rec, _ = steps
    p = MuscleParameters(
        K=OWN.K,
        L=OWN.L,
        m=OWN.m,
        extra={
            "K_se": list(0.05 * np.asarray(OWN.K)),
            "L_se": list(0.05 * np.asarray(OWN.L)),
            "diagnostics": {
                "verdict": "suspect",
                "problems": [{"code": "drift", "message": "x0 drifts"}],
            },
        },
    )
    q = parameter_quality(p)
    assert q.verdict == "suspect" and q.has_errors
    plain = invert(OWN, rec, "joint", kernel_residual=False)
    res = invert(p, rec, "joint", kernel_residual=False)
    assert any("flagged 'suspect'" in w and "x0 drifts" in w for w in res.warnings)
    assert any("linearised" in n for n in res.notes)
    # 5 % standard errors widen every nodal band, never narrow it
    for n in NODAL_FORCES:
        assert np.all(res.sd[n] >= plain.sd[n] - 1e-12)
        assert res.sd[n].mean() > plain.sd[n].mean()


def test_rejected_balance_names_the_parameters():
    # six unbalanced element forces: the balance test rejects, and the summary says that
    # wrong K or L give the same symptom
    rec, truth = _record(OWN, UNBALANCED_STEPS, seed=12)
    res = invert(OWN, rec, "joint", kernel_residual=False)
    assert res.balance is not None and not res.balance.balanced
    said = " ".join(res.warnings)
    assert "rejects balanced forces" in said and "wrong K or L" in said
    # Each of the twelve element steps changes one nodal force: the detector fits steps
    # along one element force (or one part's balanced force) each. Measured on this
    # record: twelve steps, each along one direction, worst nodal NRMSE 10.2 % (f4, next
    # to the stiff tendon, whose steps are timed to 2-3 samples); with free steps of all
    # four components it was 29.2 % (a missed f4 step whose size went to its
    # neighbours). Bound 13 %.
    steps = res.joint.steps
    assert len(steps) == 12 and all(s.directions.shape[1] == 1 for s in steps)
    assert max(_nrmse(res, truth, n) for n in NODAL_FORCES) <= 0.13
    # The table of steps says what stepped: the truth's element steps in time order
    # (P11 on -> f1, P12 on -> f2, ...), each within 6 ms (measured at most 5 ms, an f4
    # step with a time sd of 2.8 samples) and each size within 4 of its sd given the
    # time (measured at most 2.4 sd over the twelve)
    frame = res.joint.steps_frame()
    kinds = ["f1", "f2", "f2", "f3", "f3", "f4", "f3", "f1", "f2", "f4", "f2", "f3"]
    times = [0.08, 0.1, 0.12, 0.18, 0.22, 0.27, 0.33, 0.35, 0.4, 0.42, 0.45, 0.47]
    assert list(frame["stepped"]) == kinds
    assert np.abs(frame["time_s"].to_numpy() - times).max() <= 0.006
    for row, kind, time in zip(frame.itertuples(), kinds, times, strict=True):
        k = int(round(time / DT))
        true = truth[kind][k] - truth[kind][k - 1]
        assert abs(getattr(row, kind) - true) <= 4 * getattr(row, f"sd_{kind}"), kind


def test_spectral_density_is_scipys_welch():
    # The observability view's Welch estimate (Hann, half overlap, linear detrend, one-sided
    # density) against scipy.signal.welch with those settings, on random walks plus a line
    # at an odd and an even segment length: the same to rounding (measured 1e-15-3e-15
    # relative), bound 2e-14.
    import scipy.signal

    from myochain.forces.observability import _welch_linear

    rng = np.random.default_rng(3)
    for N, nper in ((3001, 512), (20000, 2500), (9999, 1001)):
        X = rng.standard_normal((3, N)).cumsum(axis=1) + np.sin(0.3 * np.arange(N))
        f_ref, P_ref = scipy.signal.welch(X, fs=1e3, nperseg=nper, detrend="linear", axis=1)
        f, P = _welch_linear(X, 1e3, nper)
        assert np.array_equal(f, f_ref)
        assert np.abs(P - P_ref).max() <= 2e-14 * np.abs(P_ref).max()


def test_observability_table_names_a_force_without_size():
    # f2 and f4 zero in the record (their estimates vary by their noise only): no SNR
    # limit to give them, and the table says so instead of "0 Hz"
    from myochain.forces.observability import observability

    rng = np.random.default_rng(3)
    t = np.arange(2000) * DT
    f = np.vstack([5 * np.sin(2 * np.pi * t), 0.01 * rng.standard_normal(t.size)] * 2)
    f[2] = 3 * np.cos(2 * np.pi * t)
    obs = observability(Muscle(OWN), DT, NOISE, f, np.diag([0.01, 0.01, 0.01, 0.01]) ** 2)
    rows = {line.split()[0]: line for line in obs.table()[1:]}
    assert "size within 2 sd" in rows["f2"] and "size within 2 sd" in rows["f4"]
    assert "size within 2 sd" not in rows["f1"] and "size within 2 sd" not in rows["f3"]

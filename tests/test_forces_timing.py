"""What the timing of detected steps costs a force, and the line that says so.

Reference: the exact likelihood of each step's time. Given the record, the other steps
at their true times and every step's size and the whole initial state fitted by
generalised least squares on the steady filter's innovations, the profile likelihood of
one step's time over the neighbouring samples is a posterior over that time (a flat
prior); a step of size ``c`` whose time has the cumulative posterior ``F`` leaves the
posterior-mean estimate an expected squared error ``c^2 F(k) (1 - F(k))`` at sample k.
That is a second route to :meth:`JointEstimate.step_timing`, which reads the spread of
the detector's time posteriors instead.
"""

import numpy as np
import pytest
from _forces_cases import NOISE_SD, OWN, UNBALANCED_STEPS

from myochain import Muscle, MuscleParameters, Recording, simulate
from myochain.estimation import kalman_filter, steady_state
from myochain.forces import invert
from myochain.forces.augmented import augmented_model
from myochain.signals import NODAL_FORCES

NOISE = NOISE_SD  # 0.02 mm
DT = 1e-3


def _record(params, seed):
    t = np.arange(500) * DT
    res = simulate(Muscle(params), t, {k: v(t) for k, v in UNBALANCED_STEPS.items()})
    rng = np.random.default_rng(seed)
    cols = {f"x{k}": res[f"x{k}"] + NOISE * rng.standard_normal(t.size) for k in range(5)}
    cols["P_ext"] = res["P_ext"]
    f = res.muscle.nodal_force_matrix @ res.u
    return Recording(t, cols), f


def _timing_share_by_likelihood(params, rec, f, est, force):
    """The route of the module notes for the steps of one nodal force: the RMS error
    their timing alone leaves, over the range of the true force."""
    muscle = Muscle(params)
    model = augmented_model(muscle, DT, est.basis, est.prior)
    ssm = model.state_space(est.intensity, est.noise_sd**2)
    ss = steady_state(ssm, smoother=False)
    N = rec.t.size
    Y = np.vstack([rec[f"x{k}"] for k in range(5)])
    Li = np.linalg.cholesky(np.linalg.inv(np.asarray(ss.S))).T  # whitening

    def innovations(y, u, x0):
        out = kalman_filter(ssm, y, u, x0=x0, steady=ss, keep=())
        return (Li @ out.innovations).ravel()

    zero_y, zero_u = np.zeros((5, N)), np.zeros((1 + 4, N))
    n = model.n_states
    # responses of the innovations to a unit offset of each initial state, and to a unit
    # step of each component at sample 1 (the filter is steady: a later step shifts it)
    start = np.stack([innovations(zero_y, zero_u, np.eye(n)[i]) for i in range(n)], axis=1)
    unit = []
    for c in range(4):
        u = zero_u.copy()
        u[1 + c, 0] = 1.0
        unit.append(innovations(zero_y, u, np.zeros(n)).reshape(5, N))
    base = innovations(Y, model.inputs(rec["P_ext"], []), np.zeros(n))
    Ti = np.linalg.inv(model.T)
    d = np.diff(f, axis=1)
    times = list(np.flatnonzero(np.abs(d).max(axis=0) > 1e-9) + 1)
    dirs = [Ti @ d[:, k - 1] for k in times]

    def column(k, v):  # a step along v at sample k
        out = np.zeros((5, N))
        for c in range(4):
            out[:, k - 1 :] += v[c] * unit[c][:, : N - k + 1]
        return out.ravel()

    cols = [column(k, v) for k, v in zip(times, dirs, strict=True)]
    mse = np.zeros(N)
    shifts = np.arange(-15, 16)
    for i, (k, v) in enumerate(zip(times, dirs, strict=True)):
        size = float(model.T[force] @ v)
        if abs(size) < 0.05 * np.abs(d[force]).max():
            continue
        chi2 = []
        for s in shifts:
            A = np.column_stack([*cols[:i], column(k + s, v), *cols[i + 1 :], start])
            coef = np.linalg.lstsq(A, -base, rcond=None)[0]
            r = base + A @ coef
            chi2.append(r @ r)
        p = np.exp(-0.5 * (np.array(chi2) - min(chi2)))
        p /= p.sum()
        F = np.zeros(N)  # P(time <= sample)
        for s, w in zip(shifts, p, strict=True):
            F[k + s :] += w
        mse += size**2 * F * (1.0 - F)
    return float(np.sqrt(mse.mean()) / np.ptp(f[force]))


@pytest.mark.parametrize(
    ("params", "seed"), [(OWN, 21), (MuscleParameters.paper(), 22)], ids=["own", "paper"]
)
def test_f4_step_timing_share_is_the_likelihoods_and_is_said(params, seed):
    rec, f = _record(params, seed)
    res = invert(params, rec, "joint", kernel_residual=False)
    est = res.joint
    frame = est.step_timing()
    share = frame.loc["f4", "timing_share"]
    ref = _timing_share_by_likelihood(params, rec, f, est, 3)
    # The two routes agree: measured tool / likelihood 0.78-1.15 over twelve records of
    # both muscles (seeds 21-26), 1.14 and 1.14 on these two. Bound 0.7-1.4.
    assert 0.7 <= share / ref <= 1.4
    # The timing alone costs f4 6.1-7.6 % of its range by the likelihood (these records:
    # 7.0 and 6.6 %): its steps move the markers through the stiff origin tendon, slowly.
    # With the true step times and directions given, f4's NRMSE is 0.6-2.5 % (measured);
    # so on such records f4 cannot be had to 8 % with certainty, and the summary says so,
    # for f4 alone (f1-f3: shares of 0-3.7 % by the tool, measured)
    assert ref >= 0.05
    said = [w for w in res.warnings if w.startswith("step times not determined")]
    assert len(said) == 1 and "f4's steps have a time sd of up to" in said[0]
    assert not any(f"{n}'s steps" in said[0] for n in NODAL_FORCES[:3])
    assert (frame["timing_share"].iloc[:3] < 0.05).all()

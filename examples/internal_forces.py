"""
Internal forces from a recording
================================

The active belly parts II, III and IV pull with internal (contractile) forces ``P11,
P12, P21, P22, P31, P32`` that no instrument measures.
:func:`~myochain.forces.inversion.invert` recovers them from the markers ``x0..x4`` and the
dynamometer's ``P_ext``, given the muscle's coefficients, and
:func:`~myochain.forces.verification.verify` checks the result by simulating the muscle
with the recovered forces (paper, sections 4-5).

What the data can and cannot determine (DESIGN.md section 5): the internal forces reach
the motion only through the four *nodal* forces, the net force on each of masses 1..4,

* ``f1 = P11``, ``f2 = P21 - P12``, ``f3 = P31 - P22``, ``f4 = -P32``.

These four are fixed uniquely by the recording. The element forces are not, in general:

* the balanced model (eq. 5, ``P_j1 = P_j2 = P_j``) has three unknowns for four nodal
  forces, so it exists only if ``f1 + f2 + f3 + f4 = 0``, which is a test on the data;
* the unbalanced model (eq. 7, ``P21 = P22 = P2``) has five unknowns and rank 4: moving
  ``(P12, P2, P31)`` together by any amount changes no nodal force, hence no motion. ``P2``
  is then fixed only by an explicit closure, which the result names.

The command-line equivalents are ``myochain invert recording.csv --model joint --out
forces.csv`` and ``myochain verify recording.csv --forces forces.csv``.
"""

# %%
# A recording of figure C
# -----------------------
# Figure C of the paper, simulated exactly on a 1e-5 s grid, sampled at 1 kHz, with
# 0.02 mm of seeded white noise on the markers; ``P_ext`` is taken as exact (a
# dynamometer is far less noisy than the markers). In figure C the parts contract with
# ``P11 = P12 = P31 = P32 = 5 N`` and ``P21 = P22 = 10 N`` from 1e-5 s to 0.4 s: balanced
# forces ``P1 = P3 = 5 N``, ``P2 = 10 N``.
import os

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from myochain import Muscle, Recording, figure_c, invert, simulate, verify  # noqa: E402
from myochain.forces import nrmse  # noqa: E402

muscle = Muscle()  # the paper's coefficients
sim = figure_c()
t = sim.t[::100]
rng = np.random.default_rng(6)
columns = {f"x{k}": sim[f"x{k}"][::100] + 2e-5 * rng.standard_normal(t.size) for k in range(5)}
columns["P_ext"] = sim["P_ext"][::100]
recording = Recording(t, columns)  # the schema of a recording CSV: t, x0..x4, P_ext

# The forces the simulation was driven with: the reference for what follows.
U = sim.u[:, ::100]  # inputs P_ext, P11, P12, P21, P22, P31, P32 (N)
f_true = muscle.nodal_force_matrix @ U
truth = {f"f{i + 1}": f_true[i] for i in range(4)}
truth.update({"P11": U[1], "P12": U[2], "P2": U[3], "P31": U[5], "P32": U[6]})

# %%
# Joint input-state estimation
# ----------------------------
# ``model="joint"`` augments the muscle's ten states with the nodal forces as random-walk
# states and runs a Kalman filter and RTS smoother over the raw markers: no numerical
# derivatives are needed. The random-walk intensities and the marker noise are found by
# maximum likelihood, and steps in the forces are detected (generalised likelihood ratio)
# and entered as known jumps, so the estimate follows the step-shaped activation without
# lag. The summary says what was done: the closure used for ``P2``, the rank of eq. 7,
# the balance test, and line 1 of eq. 7 evaluated with the kernels of eqs. 8-9 (large
# only at the load steps, where the motion has kinks).
forces = invert(muscle, recording, model="joint")
print(forces.summary())
print()
for name in ("f1", "f2", "f3", "f4"):
    err = 100 * nrmse(truth[name], forces[name])
    print(f"{name}: NRMSE {err:.2f} % (RMSE / range of the true force)")

# %%
# The nodal forces with their +/- 2 sd bands, and the element forces of the
# least-imbalance closure, against the true forces (dashed). ``forces.to_pandas()`` gives
# the table that ``myochain invert`` writes (``t, f1..f4``, the element forces and their
# ``sd_`` columns, in N).
forces.plot(truth=truth, title="Joint estimate (solid) against the true forces (dashed)")

# %%
# The algebraic models on exact data
# ----------------------------------
# Eqs. 5 and 7 are algebraic: lines 2-5 of eq. 7 are the equations of motion of masses
# 1..4, ``f_k = [M a + Lmat v + Kmat x]_k``, so they need velocities and accelerations.
# With the exact ones of the simulation (columns ``v0..v4``, ``a0..a4`` of the recording,
# here sampled at 10 kHz, no noise) the nodal forces come out to rounding error.
names = [f"x{k}" for k in range(5)] + ["P_ext"]
names += [f"v{k}" for k in range(5)] + [f"a{k}" for k in range(5)]
exact = Recording(sim.t[::10], {n: sim[n][::10] for n in names})
balanced = invert(muscle, exact, model="balanced")
print(balanced.balance)
U10 = sim.u[:, ::10]
for name, ref in (("P1", U10[1]), ("P2", U10[3]), ("P3", U10[5])):
    print(f"{name}: largest error {np.max(np.abs(balanced[name] - ref)):.2e} N")

# %%
# The unbalanced model: rank 4 and a closure
# ------------------------------------------
# Now a muscle whose part II pulls harder at its distal end: ``P11 = 1.5 P12``
# (7.5 N against 5 N). The balance test rejects eq. 5, and the unbalanced model of eq. 7
# recovers the four nodal forces exactly. The rank diagnosis evaluates the five lines of
# eq. 7 (line 1 through its kernels) over a range of frequencies: rank 4, null direction
# ``(0, 1, 1, 1, 0)/sqrt(3)`` in ``(P11, P12, P2, P31, P32)``.
tu = np.arange(5001) * 1e-4  # s, 10 kHz
active = (tu >= 1e-5) & (tu < 0.4)
pull = np.where((tu >= 0.1) & (tu < 0.25), 30.0, 0.0)
true_elements = {
    "P11": 7.5 * active,
    "P12": 5.0 * active,
    "P2": 10.0 * active,
    "P31": 5.0 * active,
    "P32": 5.0 * active,
}
sim_u = simulate(muscle, tu, {"P_ext": pull, **true_elements})
unbalanced_rec = Recording(tu, {n: sim_u[n] for n in names})
unbalanced = invert(muscle, unbalanced_rec, model="unbalanced")
print(str(unbalanced.balance).splitlines()[0])
print(unbalanced.rank)
P11, P32 = unbalanced["P11"].max(), unbalanced["P32"].max()
print(f"fixed by the data: P11 = {P11:.6f} N, P32 = {P32:.6f} N")

# %%
# The closure is a choice, not a measurement. Least imbalance,
# ``P2 = (f1 + f2 - f3 - f4)/2``, minimises ``(P11 - P12)^2 + (P31 - P32)^2`` and equals
# the balanced solution whenever one exists; here it shares the imbalance of part II
# between parts II and IV and puts ``P2`` at 11.25 N instead of 10 N. Both sets of
# element forces differ only along the null direction, and they move the muscle in
# exactly the same way: no recording can tell them apart. (With EMG of part III in a
# column ``emg2``, ``closure="emg"`` shapes ``P2`` by its envelope instead.)
closure = {n: unbalanced[n] for n in ("P11", "P12", "P2", "P31", "P32")}
k = int(np.searchsorted(tu, 0.2))
for n in closure:
    print(f"{n}: closure {closure[n][k]:6.3f} N, true {true_elements[n][k]:6.3f} N")
delta = closure["P2"] - true_elements["P2"]  # the shift along the null direction
null = {"P11": 0.0, "P12": 1.0, "P2": 1.0, "P31": 1.0, "P32": 0.0}
off = max(np.max(np.abs(closure[n] - true_elements[n] - null[n] * delta)) for n in closure)
print(f"closure - truth = delta (0, 1, 1, 1, 0), delta = {delta[k]:.3f} N, up to {off:.1e} N")
sim_closure = simulate(muscle, tu, {"P_ext": pull, **closure})
for n in ("x0", "x2", "F_or", "P_ten_or"):
    d = np.max(np.abs(sim_closure[n] - sim_u[n])) / np.max(np.abs(sim_u[n]))
    print(f"{n}: largest difference between the two motions {d:.1e} (relative)")

# %%
# The algebraic route needs exact derivatives. Fed with the smoothed derivatives of noisy
# markers, it multiplies the acceleration error by the masses and the velocity error by
# the dampers (``L0 = 3100 N s/m``), and the load steps smear; the joint estimator above
# avoids derivatives altogether and is the route for real recordings.
#
# Verification
# ------------
# :func:`~myochain.forces.verification.verify` simulates the muscle with the recorded
# ``P_ext`` and the estimated nodal forces (from the joint estimate's initial state) and
# compares the markers, velocities, accelerations and the tendon forces of eqs. 10-11
# with the recording: RMSE, NRMSE (RMSE / range of the reference) and R^2 per signal. The markers
# are reproduced within their noise (RMSE about 0.02 mm). The recording has no
# derivatives, so the references for the velocities and accelerations, and for the origin
# tendon force of eq. 11 (``-L4 v4 - K4 x4``, with ``L4 = 3100 N s/m`` amplifying the
# error of ``v4``), come from the kinematics estimator. Read the acceleration rows with
# care: the simulated accelerations hold sub-millisecond transients at the load steps
# (the stiff tendons), which no smoothed 1 kHz estimate contains, so their NRMSE and R^2
# are dominated by a few samples there and say nothing about the forces.
check = verify(muscle, recording, forces)
table = check.to_pandas()
table["nrmse [%]"] = 100 * table["nrmse"]
print(
    table[["name", "unit", "rmse", "nrmse [%]", "r2", "reference"]].to_string(
        index=False, float_format="%.4g"
    )
)

# %%
# Simulated (solid) against recorded (dashed) markers and origin tendon force.
check.plot()
plt.show()

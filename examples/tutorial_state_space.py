"""
A muscle as a state-space system
================================

Wojnicz & Wittbrodt's five-part muscle (eq. 6) is a chain of five lumped masses joined
by springs and dampers: tendon I, three belly parts, tendon V. Written as
``M xdd + Lmat xd + Kmat x = F u`` it is a linear system with ten states (the five
displacements and velocities), seven force inputs and nineteen named outputs. This
tutorial looks at it as a control engineer would: its modes, its static and frequency
responses per input/output pair, its step responses, and the convolution kernels of
eqs. 8-9 that split the external force into a passive and an active component.
"""

# %%
# The model and its modes
# -----------------------
# :class:`myochain.Muscle` builds the named :class:`control.StateSpace` from the paper's
# coefficients (SI units: N/m, N s/m, kg). :func:`myochain.analysis.modal.modes` lists the ten
# poles with their natural frequencies and damping ratios.

import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg

from myochain import Muscle, simulate
from myochain.analysis import (
    ConvolutionKernels,
    active_component,
    dc_gain,
    frequency_response,
    modes,
    passive_component,
    step_analysis,
)
from myochain.analysis.protocols import smooth_protocol

muscle = Muscle()
ma = modes(muscle)
print(ma)
ma.plot(title="Poles of the paper's muscle")

# %%
# Every pole is real (all modes are overdamped) and they span six decades: from about
# -6e7 1/s (the tiny insertion mass m0 = 5e-5 kg against the tendon's damper,
# ``-L0/m0``) down to a cluster at -10 1/s.
#
# Why the slow poles cluster at -K/L
# ----------------------------------
# In the paper every part has the same ratio ``K/L = 10`` 1/s, so the damping matrix is
# proportional to the stiffness matrix, ``Lmat = Kmat/10``. Then the undamped mode shapes
# ``phi`` (``Kmat phi = w^2 M phi``) also diagonalise the damping, and each mode obeys
# ``s^2 + (w^2/10) s + w^2 = 0``. For ``w >> 20`` rad/s its two roots are close to
# ``-w^2/10`` (fast: the mass is dragged through the damper) and ``-10`` (slow: the
# spring relaxes through the damper, with the part's time constant ``L/K = 0.1`` s).
# Five modes, five slow poles near -10.

K, L, M = muscle.stiffness_matrix, muscle.damping_matrix, muscle.mass_matrix
w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
roots = np.concatenate([np.roots([1.0, w / 10.0, w]) for w in w2])
print("w (rad/s) of the undamped modes:", np.sqrt(w2).round(1))
print("predicted poles:", np.sort(roots.real))
print("poles of A:     ", np.sort(ma.poles.real))

# %%
# The slow roots of the quadratics are ``-10 - 1000/w^2 + ...``: they differ from -10
# only in the third decimal. A transfer-function polynomial with five roots that close
# loses their digits, which is why everything here is computed in state space.
#
# Static gains
# ------------
# At rest the springs of the five parts are in series: pulling the insertion with
# ``P_ext`` moves it by ``-sum(1/K_i) P_ext`` (positive x points to the origin).

g = dc_gain(muscle, "x0:P_ext,x4:P_ext,x0:P2,P_ten_or:P_ext")
print(g.to_pandas())
print("-sum(1/K) =", -np.sum(1.0 / muscle.params.K), "m/N")

# %%
# Bode plots: what each one says about a part
# -------------------------------------------
# ``frequency_response`` evaluates ``C (jw I - A)^-1 B + D`` by linear solves.
#
# * ``x0/P_ext``, the compliance seen at the insertion: flat (the series springs) below
#   10 rad/s, then falling like ``1/w`` where the dampers of the belly dominate, and
#   finally ``-1/(m0 s^2)``: at very high frequency only the insertion mass moves.
# * ``x4/P_ext``, motion next to the origin: it passes through the whole chain, so it
#   rolls off much earlier and much faster.
# * ``x0/P2``, the middle belly's contraction seen at the insertion: the same static
#   compliance path, low-pass filtered by the parts in between.
# * ``P_ten_or/P_ext``, force transmission to the origin tendon: 1 at rest (all the
#   external force reaches the bone), lost above the parts' corner frequencies.

fr = frequency_response(muscle, "x0:P_ext,x4:P_ext,x0:P2,P_ten_or:P_ext")
fr.plot(title="Bode plot of the muscle")
w_hi = np.array([1e12])
print(
    "x0/P_ext at 1e12 rad/s:",
    frequency_response(muscle, "x0:P_ext", w_hi).response[0, 0],
    "vs -1/(m0 s^2):",
    -1.0 / (muscle.params.m[0] * (1j * w_hi[0]) ** 2),
)

# %%
# Step responses
# --------------
# ``step_analysis`` computes unit-step responses exactly (one matrix exponential per
# time) on a log time axis, so both the 10 ns and the 0.1 s scales show, with
# python-control's step metrics.

st = step_analysis(muscle, "x0:P_ext,x4:P_ext,F_ins:P_ext,P_ten_or:P_ext")
print(st.to_pandas()[["pair", "RiseTime", "SettlingTime", "Overshoot", "SteadyStateValue"]])
st.plot()

# %%
# The clamped subsystem and the kernels of eqs. 8-9
# -------------------------------------------------
# Holding the insertion motion ``x0`` as given leaves masses 1..4: an 8-state subsystem
# whose poles are the ``s_i`` of eqs. 8-9. The external force then splits into a
# passive part ``P_p`` (from the motion of the insertion) and an active part ``P_a``
# (from the internal forces), ``P_a = P_p - P_ext``. Their kernels come from a modal
# decomposition and are checked against ``c expm(A t) b`` on construction.

kern = ConvolutionKernels.from_muscle(muscle)
print(kern.table())
kern.plot()

# %%
# The kernels of ``P12``, ``P2`` and ``P31`` add up to zero: shifting these three forces
# by the same amount changes no nodal force, so the motion cannot see it.

t = np.logspace(-9, 0, 5)
print(kern("P12", t) + kern("P2", t) + kern("P31", t))

# %%
# Passive and active components from a record
# -------------------------------------------
# ``passive_component`` and ``active_component`` evaluate eqs. 8-9 from sampled signals
# by an exact recursion, never by sampling a kernel with a pole at -3.3e7 1/s. On a
# simulated record the first line of eq. 7, ``P_a = P_p - P_ext``, holds to about 1e-9.

tt = np.arange(50_001) * 2e-6
inputs = smooth_protocol(tt)
rec = simulate(muscle, tt, inputs, hold="foh")
Pp = passive_component(kern, tt, rec["x0"], rec["v0"], rec["a0"])
Pa = active_component(kern, tt, {k: v for k, v in inputs.items() if k != "P_ext"}, hold="foh")
print(
    "max |P_a - (P_p - P_ext)| / max |P_a| =",
    np.max(np.abs(Pa - (Pp - rec["P_ext"]))) / np.max(np.abs(Pa)),
)

fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(tt, rec["P_ext"], label="P_ext")
ax.plot(tt, Pp, "--", label="P_p (eq. 8)")
ax.plot(tt, Pa, label="P_a (eq. 9)")
ax.set_xlabel("Time [s]")
ax.set_ylabel("Force [N]")
ax.grid(True)
ax.legend()
fig.suptitle("Passive and active components")
fig.tight_layout()

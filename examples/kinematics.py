"""
Velocities and accelerations from noisy markers
===============================================

Marker recordings give positions; the model, the identification and the force inversion
also need velocities and accelerations. Differentiating noisy samples twice amplifies the
noise by orders of magnitude, so
:func:`~myochain.kinematics.estimate.estimate_kinematics` smooths each marker with a
Kalman filter and a Rauch-Tung-Striebel (RTS) smoother instead. The process model
is a chain of integrators driven by white noise, with no muscle model in it: by default
(``model="select"``) the stationary chains (white jerk, constant acceleration, white
snap) and an adaptive one whose intensity follows bursts are weighed by how well each
predicts held-out samples; the noise levels (marker noise and process intensity) are
estimated per marker by maximum likelihood. Every estimate comes with its standard
deviation.

This example samples the markers of the paper's figure C at 1 kHz, adds 0.02 mm of
seeded white noise, and compares the smoothed velocities and accelerations with the
exact ones of the simulation. The same is ``myochain smooth recording.csv --out
kinematics.csv [--model auto] [--plot fig.png]`` from the command line.
"""

# %%
# Noisy markers of figure C
# -------------------------
# :func:`~myochain.presets.figure_c` simulates the muscle exactly on a 1e-5 s grid;
# keeping every 100th sample gives a 1 kHz recording. The simulation also carries the
# exact velocities ``v0..v4`` and accelerations ``a0..a4``, the reference for what
# follows.
import os

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from myochain import estimate_kinematics, figure_c  # noqa: E402

NOISE_SD = 2e-5  # m (0.02 mm)
sim = figure_c()
t = sim.t[::100]  # 1 kHz
truth = {key: np.vstack([sim[f"{key}{k}"][::100] for k in range(5)]) for key in "xva"}
rng = np.random.default_rng(2010)
Z = truth["x"] + rng.normal(scale=NOISE_SD, size=truth["x"].shape)
print(
    f"{t.size} samples at {1 / (t[1] - t[0]):g} Hz, markers x0..x4 with {1e3 * NOISE_SD} mm noise"
)

# %%
# Smoothing
# ---------
# The markers are given as a 5 x N array (rows ``x0..x4``, in m); a
# :class:`~myochain.io.recording.Recording` or a mapping of names to arrays works as
# well. Neither noise level is given, so both are estimated: the measurement sd comes
# out close to the 0.02 mm that was added. The summary's second line says which model
# the default chose, with its weight, and the held-out scores it was chosen by.
res = estimate_kinematics(t, Z)
print(res.summary())

# %%
# Against the exact derivatives
# -----------------------------
# The load steps of figure C (at 0, 0.1, 0.25 and 0.4 s) make the simulated accelerations
# jump within a fraction of a millisecond (the stiff tendons: poles down to -6.2e7 1/s),
# far faster than 1 kHz markers can follow. The error figures leave out 5 ms around each
# step. "2-sd coverage" is the fraction of samples whose error lies within two posterior
# standard deviations; about 95 % means the bands are honest.
steps = np.array([0.0, 0.1, 0.25, 0.4])
away = np.all(np.abs(t[:, None] - steps[None, :]) > 0.005, axis=1)


def error_table(result):
    """RMS error and 2-sd coverage of v and a per marker, away from the steps."""
    print("marker  RMS err v [mm/s]  cover v   RMS err a [m/s^2]  cover a")
    for i, name in enumerate(result.names):
        cells = []
        for est, sd, key, scale in (
            (result.velocity, result.sd_velocity, "v", 1e3),
            (result.acceleration, result.sd_acceleration, "a", 1.0),
        ):
            err = (est[i] - truth[key][i])[away]
            cover = 100 * np.mean(np.abs(err) <= 2 * sd[i][away])
            cells += [scale * np.sqrt(np.mean(err**2)), cover]
        print(
            f"{name:6s}  {cells[0]:16.3f}  {cells[1]:6.1f} %  {cells[2]:17.4f}  {cells[3]:6.1f} %"
        )


error_table(res)

# %%
# The estimates with their +/- 2 sd bands (shaded) and the exact signals (dashed) for the
# insertion marker ``x0`` and the middle of the belly ``x2``. ``res.plot()`` draws all
# markers in the same layout; ``res.to_pandas()`` gives the estimates as a table
# (``t, x0.., v0.., a0..`` and their ``sd_`` columns); ``myochain smooth`` writes them
# beside the recording's own columns (the smoothed positions as ``xs0..xs4``).
fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
for ax, est, sd, key, unit in (
    (axes[0], res.velocity, res.sd_velocity, "v", "m/s"),
    (axes[1], res.acceleration, res.sd_acceleration, "a", "m/s^2"),
):
    for i in (0, 2):
        (line,) = ax.plot(t, est[i], lw=1.0, label=f"{key}{i} smoothed")
        ax.fill_between(
            t, est[i] - 2 * sd[i], est[i] + 2 * sd[i], color=line.get_color(), alpha=0.3
        )
        ax.plot(t, np.where(away, truth[key][i], np.nan), "k--", lw=0.8)
    ax.set_ylabel(f"{key} [{unit}]")
    ax.grid(True)
    ax.legend(loc="upper right", fontsize="small")
axes[-1].set_xlabel("Time [s]")
fig.suptitle("Kalman-RTS estimates, +/- 2 sd; dashed: exact (not drawn near the steps)")
fig.tight_layout()

# %%
# A gap in a marker
# -----------------
# A marker hidden for a while (a crystal losing contact, a marker occluded) is marked with
# NaN samples. The filter skips the update there: the estimate bridges the gap with the
# process model, and its standard deviation grows towards the middle of the gap and
# shrinks again as the smoother brings in the samples after it. Here ``x2`` misses 50 ms.
gap = slice(180, 230)
Z_gap = Z.copy()
Z_gap[2, gap] = np.nan
res_gap = estimate_kinematics(t, Z_gap)
sd_in = res_gap.sd_position[2, gap].max()
sd_out = np.median(res_gap.sd_position[2])
print(
    f"position sd of x2: {1e3 * sd_in:.3g} mm at most in the gap, {1e3 * sd_out:.3g} mm elsewhere"
)
err_gap = np.abs(res_gap.position[2, gap] - truth["x"][2, gap])
print(f"largest position error in the gap: {1e3 * err_gap.max():.3g} mm")

fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
win = slice(140, 270)
axes[0].plot(t[win], 1e3 * Z_gap[2, win], ".", ms=3, color="0.5", label="measured x2")
axes[0].plot(t[win], 1e3 * res_gap.position[2, win], label="smoothed x2")
axes[0].fill_between(
    t[win],
    1e3 * (res_gap.position[2, win] - 2 * res_gap.sd_position[2, win]),
    1e3 * (res_gap.position[2, win] + 2 * res_gap.sd_position[2, win]),
    alpha=0.3,
)
axes[0].plot(t[win], 1e3 * truth["x"][2, win], "k--", lw=0.8, label="exact")
axes[0].set_ylabel("x2 [mm]")
axes[1].plot(t[win], 1e3 * res_gap.sd_position[2, win], label="sd of x2")
axes[1].plot(t[win], 1e3 * res_gap.sd_position[0, win], label="sd of x0 (no gap)")
axes[1].set_ylabel("Position sd [mm]")
axes[1].set_xlabel("Time [s]")
for ax in axes:
    ax.axvspan(t[gap.start], t[gap.stop - 1], color="0.9", zorder=0)
    ax.grid(True)
    ax.legend(loc="upper right", fontsize="small")
fig.suptitle("50 ms of x2 missing (shaded): bridged, with growing uncertainty")
fig.tight_layout()

# %%
# Choosing the process model: ``model="auto"``
# --------------------------------------------
# Three stationary process models are available by name: ``"white-jerk"``, ``"constant-
# acceleration"`` and ``"white-snap"`` (one intensity for the record, the fastest). With ``model="auto"`` each is fitted by maximum
# likelihood and their estimates are averaged with the posterior model probabilities
# (Akaike weights: every model has the same two noise parameters). A clear winner takes
# all the weight; a near tie, as here between white jerk and constant acceleration, is
# averaged instead of decided by chance, and the spread between the models is added to
# the variance.
res_auto = estimate_kinematics(t, Z, model="auto")
for name, w in res_auto.model_weights.items():
    print(f"{name:22s} log-likelihood {res_auto.model_log_likelihood[name]:10.3f}, weight {w:.3g}")
print("best model:", res_auto.best_model)
error_table(res_auto)

# %%
# On the Pezzack benchmark
# ------------------------
# The classic test of numerical differentiation in biomechanics is Pezzack, Norman and
# Winter's (1977) arm-angle record with an accelerometer as the reference for the second
# derivative. There, with nothing tuned for the file, ``model="auto"`` reaches an
# acceleration error of 16.9 % RMSE (relative to the RMS of the accelerometer), against
# 18.7 % for the best published method (a Whittaker smoother with generalised
# cross-validation) and 21.5 % for the published RTS white-jerk smoother; the white-jerk
# model alone gives about 19.6 %, the default (``model="select"``) 16.8 %. ``benchmarks/bench_kinematics.py`` prints the
# whole table, with Savitzky-Golay and Butterworth baselines, and times the steady-state
# smoother against filterpy's.
plt.show()

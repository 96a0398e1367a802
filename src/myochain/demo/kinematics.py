"""Demo step "kinematics": smooth noisy figure-C markers and compare with the truth."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..kinematics import estimate_kinematics
from ..signals import POSITIONS

if TYPE_CHECKING:  # pragma: no cover
    from .context import DemoContext, DemoSection

__all__ = ["kinematics_section", "NOISE_SD", "RATE", "GAP", "STEP_TIMES", "STEP_MARGIN"]

#: Marker noise standard deviation of the demo, m.
NOISE_SD = 2e-5
#: Marker sampling rate of the demo, Hz.
RATE = 1000.0
#: Missing samples put into marker x2 (indices at 1 kHz).
GAP = (180, 230)
#: Load-step times of figure C (s) and the margin (s) left out of the error figures: the
#: simulated accelerations there hold sub-millisecond transients no 1 kHz marker sees.
STEP_TIMES = (0.0, 0.1, 0.25, 0.4)
STEP_MARGIN = 0.005


def kinematics_section(ctx: DemoContext) -> DemoSection:
    """Smooth figure-C markers sampled at 1 kHz with 0.02 mm noise (seeded) and a gap.

    Parameters
    ----------
    ctx : DemoContext
        The demo context; uses ``results["figure_c"]`` if an earlier step simulated it and
        stores the :class:`~myochain.kinematics.KinematicsResult` as
        ``results["kinematics"]``.

    Returns
    -------
    DemoSection
        Text, a table per marker (estimated noise, intensity, RMS errors and 2-sd coverage
        of velocity and acceleration against the simulated truth) and one figure.
    """
    import matplotlib.pyplot as plt

    from ..presets import figure_c
    from .context import DemoSection

    sim = ctx.results.get("figure_c")
    if sim is None:
        sim = figure_c(params=ctx.params)
    step = int(round(1.0 / (RATE * (sim.t[1] - sim.t[0]))))
    t = sim.t[::step]
    truth = {k: np.vstack([sim[f"{k}{i}"][::step] for i in range(5)]) for k in "xva"}
    rng = ctx.rng(4)
    Z = truth["x"] + rng.normal(scale=NOISE_SD, size=truth["x"].shape)
    Z[2, GAP[0] : GAP[1]] = np.nan
    res = estimate_kinematics(t, dict(zip(POSITIONS, Z, strict=True)))
    ctx.results["kinematics"] = res

    away = np.all(np.abs(t[:, None] - np.array(STEP_TIMES)[None, :]) > STEP_MARGIN, axis=1)
    rows = []
    for i, name in enumerate(res.names):
        row: dict[str, object] = {
            "marker": name,
            "noise sd est. [mm]": round(1e3 * float(res.noise_sd[i]), 5),
            "intensity [m^2/s^5]": float(f"{res.intensity[i]:.4g}"),
        }
        for key, est, sd in (
            ("v", res.velocity, res.sd_velocity),
            ("a", res.acceleration, res.sd_acceleration),
        ):
            err = (est[i] - truth[key][i])[away]
            row[f"RMS err {key} [{'m/s' if key == 'v' else 'm/s^2'}]"] = float(
                f"{np.sqrt(np.mean(err**2)):.3g}"
            )
            row[f"2-sd cover {key} [%]"] = round(
                100 * float(np.mean(np.abs(err) <= 2 * sd[i][away])), 1
            )
        rows.append(row)

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    for ax, key, est, sd, unit in (
        (axes[0], "v", res.velocity, res.sd_velocity, "m/s"),
        (axes[1], "a", res.acceleration, res.sd_acceleration, "m/s^2"),
    ):
        for i in (0, 2, 3):
            (line,) = ax.plot(t, est[i], lw=1.0, label=f"{key}{i} smoothed")
            ax.fill_between(
                t, est[i] - 2 * sd[i], est[i] + 2 * sd[i], color=line.get_color(), alpha=0.25
            )
            ax.plot(t, np.where(away, truth[key][i], np.nan), "--", lw=0.8, color="k")
        ax.set_ylabel(f"{'Velocity' if key == 'v' else 'Acceleration'} [{unit}]")
        ax.grid(True)
        ax.legend(loc="upper right", fontsize="small", ncol=3)
    ax = axes[2]
    ax.plot(t, 1e3 * res.sd_position[2], label="sd x2 [mm]")
    ax.plot(t, 1e3 * res.sd_position[0], label="sd x0 [mm]")
    ax.axvspan(t[GAP[0]], t[GAP[1] - 1], color="0.85", label="x2 missing")
    ax.set_ylabel("Position sd [mm]")
    ax.set_xlabel("Time [s]")
    ax.grid(True)
    ax.legend(loc="upper right", fontsize="small")
    fig.suptitle(
        "Figure-C markers, 1 kHz, 0.02 mm noise: Kalman-RTS, +/- 2 sd\n"
        f"(dashed: simulated truth, not drawn within {1e3 * STEP_MARGIN:g} ms of the load steps)"
    )
    fig.tight_layout()
    name = ctx.savefig(fig, "kinematics.png")

    gap_sd = res.sd_position[2, GAP[0] : GAP[1]].max()
    text = (
        f"Markers x0..x4 of figure C sampled at {RATE:g} Hz with seeded noise of "
        f"{1e3 * NOISE_SD:g} mm; x2 misses samples {GAP[0]}..{GAP[1] - 1} "
        f"({(GAP[1] - GAP[0]) / RATE * 1e3:g} ms).\n"
        f"{res.summary()}\n"
        f"Across the gap the position sd of x2 grows to {1e3 * gap_sd:.3g} mm "
        f"(elsewhere {1e3 * np.median(res.sd_position[2]):.3g} mm).\n"
        "Errors and 2-sd coverage in the table leave out +/- "
        f"{1e3 * STEP_MARGIN:g} ms around the load steps (t = "
        + ", ".join(f"{s:g}" for s in STEP_TIMES)
        + " s): there the simulated accelerations carry sub-millisecond transients of the "
        "stiff tendons that 1 kHz markers cannot resolve, and the white-jerk model smooths "
        "the kinks."
    )
    return DemoSection(
        "Kinematics from noisy markers (Kalman filter + RTS smoother)", text, [name], rows
    )

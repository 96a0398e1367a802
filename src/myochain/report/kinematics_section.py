"""Report step "kinematics": Kalman-RTS velocities and accelerations of the markers, with
their bands and the process model used."""

from __future__ import annotations

from typing import Any

import numpy as np

from .context import ReportContext
from .document import Section
from .figures import finish_panels
from .recording_section import missing_spans

__all__ = ["kinematics_section", "away_from_load_steps", "STEP_MARGIN"]

#: Margin (s) around the load steps left out of the comparison with a simulated truth: at
#: a step the simulated accelerations hold sub-millisecond transients no marker sees.
STEP_MARGIN = 0.005


def away_from_load_steps(
    t: np.ndarray, load: np.ndarray | None, margin: float, also: tuple[float, ...] = ()
) -> np.ndarray:
    """Samples farther than ``margin`` from a jump of the load.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times, s.
    load : numpy.ndarray, shape (N,), optional
        The external load, N; a jump is a change by more than a tenth of its range.
    margin : float
        Distance from a jump (and from the first sample), s.
    also : tuple of float
        Further step times, s (e.g. of the active forces of a simulation).

    Returns
    -------
    numpy.ndarray of bool, shape (N,)
    """
    steps = np.array([])
    if load is not None and t.size > 1 and float(np.ptp(load)) > 0:
        steps = t[1:][np.abs(np.diff(load)) > 0.1 * float(np.ptp(load))]
    steps = np.concatenate([[t[0]], steps, np.asarray(also, dtype=float)])
    return np.all(np.abs(t[:, None] - steps[None, :]) > margin, axis=1)


def _why(res: Any) -> str:
    if res.model == "select":
        return f"Process model: {res.choice()}"
    if len(res.model_weights) > 1:
        weights = ", ".join(f"{k} {v:.3g}" for k, v in res.model_weights.items())
        return (
            f"Process model: likelihood average of {len(res.model_weights)} models (weights "
            f"{weights}); the data favour {res.best_model}."
        )
    return (
        f"Process model: {res.model}; noise sd and intensity per marker by maximum "
        "likelihood. White jerk (the report's default) is what invert and verify smooth "
        "markers without derivatives with; myochain smooth's default, select (the report's "
        "--kinematics-model select), chooses the model for the record by held-out prediction."
    )


def kinematics_section(ctx: ReportContext, model: str = "white-jerk") -> Section:
    """Smooth the markers; table per marker, figure with +/- 2 sd bands.

    Parameters
    ----------
    ctx : ReportContext
        With the recording; a simulated truth (``ctx.truth``) adds errors and coverage.
        The :class:`~myochain.kinematics.KinematicsResult` is stored as
        ``results["kinematics"]``.
    model : str
        Process model of :func:`~myochain.kinematics.estimate_kinematics`.

    Returns
    -------
    Section
    """
    import matplotlib.pyplot as plt

    from ..kinematics import estimate_kinematics

    rec = ctx.recording
    t = rec.t
    res = estimate_kinematics(t, rec, model=model)
    ctx.results["kinematics"] = res
    truth = ctx.truth
    load = rec["P_ext"] if "P_ext" in rec else None
    away = away_from_load_steps(t, load, STEP_MARGIN, ctx.results.get("input_step_times", ()))
    rows = []
    for i, name in enumerate(res.names):
        row: dict[str, object] = {
            "marker": name,
            "noise sd est. [mm]": round(1e3 * float(res.noise_sd[i]), 5),
            f"intensity [{res.intensity_unit}]": float(f"{res.intensity[i]:.4g}"),
            "median position sd [mm]": round(1e3 * float(np.median(res.sd_position[i])), 5),
            "max position sd [mm]": round(1e3 * float(np.max(res.sd_position[i])), 5),
        }
        if truth is not None:
            for key, est, sd in (
                ("v", res.velocity, res.sd_velocity),
                ("a", res.acceleration, res.sd_acceleration),
            ):
                err = (est[i] - truth[f"{key}{i}"])[away]
                unit = "m/s" if key == "v" else "m/s^2"
                row[f"RMS err {key} [{unit}]"] = float(f"{np.sqrt(np.mean(err**2)):.3g}")
                row[f"2-sd cover {key} [%]"] = round(
                    100 * float(np.mean(np.abs(err) <= 2 * sd[i][away])), 1
                )
        rows.append(row)

    shown = [i for i in (0, 2, 3) if i < len(res.names)] or [0]
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(10, 8))
    for ax, key, est, sd, unit in (
        (axes[0], "v", res.velocity, res.sd_velocity, "m/s"),
        (axes[1], "a", res.acceleration, res.sd_acceleration, "m/s^2"),
    ):
        for i in shown:
            (line,) = ax.plot(t, est[i], lw=1.0, label=f"{key}{i} smoothed")
            ax.fill_between(
                t, est[i] - 2 * sd[i], est[i] + 2 * sd[i], color=line.get_color(), alpha=0.25
            )
            if truth is not None:
                ax.plot(t, np.where(away, truth[f"{key}{i}"], np.nan), "--", lw=0.8, color="k")
        if truth is not None:
            ax.plot([], [], "--", lw=0.8, color="k", label="simulated truth")
        ax.set_ylabel(f"{'Velocity' if key == 'v' else 'Acceleration'} [{unit}]")
        ax.legend()
    ax = axes[2]
    gap_lines = []
    for i, name in enumerate(res.names):
        ax.plot(t, 1e3 * res.sd_position[i], lw=0.8, label=f"sd {name} [mm]")
        spans = missing_spans(rec[name]) if name in rec else []
        for a, b in spans:
            ax.axvspan(t[a], t[min(b, t.size - 1)], color="0.85", lw=0)
        if spans:
            inside = np.concatenate([res.sd_position[i, a:b] for a, b in spans])
            gap_lines.append(
                f"Across the gaps of {name} its position sd grows to "
                f"{1e3 * inside.max():.3g} mm (elsewhere "
                f"{1e3 * np.median(res.sd_position[i]):.3g} mm)."
            )
    ax.set_ylabel("Position sd [mm]")
    ax.legend()
    finish_panels(fig, axes, f"Kalman-RTS kinematics ({res.model}), +/- 2 sd bands")
    caption = (
        "Smoothed velocities (top, m/s) and accelerations (middle, m/s^2) of markers "
        + ", ".join(f"x{i}" for i in shown)
        + " with their +/- 2 sd bands; bottom: position sd of every marker in mm (grey where "
        "a marker is missing)."
    )
    if truth is not None:
        caption += (
            f" Dashed: the simulated truth, not drawn within {1e3 * STEP_MARGIN:g} ms of the "
            "steps of the inputs, where it holds transients no marker resolves."
        )
    name = ctx.savefig(fig, "kinematics.png", caption)
    lines = [_why(res), res.summary(), *gap_lines]
    if truth is not None:
        lines.append(
            f"Errors and 2-sd coverage in the table leave out +/- {1e3 * STEP_MARGIN:g} ms "
            "around the steps of the inputs: there the simulated accelerations carry "
            "sub-millisecond transients of the stiff tendons that the markers cannot "
            "resolve, and the process model smooths the kinks."
        )
    model_opt = [] if model == "select" else ["--model", model]  # smooth's default: select
    return Section(
        "Kinematics from the markers (Kalman filter + RTS smoother)",
        "\n".join(lines),
        [name],
        rows,
        verdict=f"{res.model}; noise sd "
        + ", ".join(f"{1e3 * s:.3g}" for s in res.noise_sd)
        + " mm",
        commands=[ctx.command("smooth", ctx.recording_file, *model_opt, "--out", "kinematics.csv")],
        results=[res],
    )

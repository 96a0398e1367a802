"""Report step "verification": the model driven by the estimated forces against the
recording (markers, tendon forces, EMG envelopes)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..signals import POSITIONS
from .context import ReportContext
from .document import Section
from .figures import finish_panels
from .forces_section import params_file

__all__ = ["verification_section"]


def verification_section(ctx: ReportContext) -> Section:
    """Simulate with the estimated forces and compare with the recording.

    Parameters
    ----------
    ctx : ReportContext
        With the recording and parameters; the kinematics and forces of the earlier steps
        when they ran (else the joint estimate is made here).

    Returns
    -------
    Section
        One row per compared signal and per EMG channel; a figure of the markers (mm) and
        the tendon force at the origin (N), simulated against recorded.
    """
    import matplotlib.pyplot as plt

    from ..forces.verification import verify

    rec = ctx.recording
    kin = ctx.results.get("kinematics")
    forces = ctx.results.get("forces")
    if forces is None:  # the forces step did not run: the joint estimate it would make
        from ..forces.inversion import invert

        forces = invert(ctx.muscle, rec, "joint", kinematics=kin, kernel_residual=False)
    ver = verify(ctx.muscle, rec, forces, kinematics=kin)
    ctx.results["verification"] = ver
    rows: list[dict[str, Any]] = []
    for f in ver.fits:
        rows.append(
            {
                "signal": f.name,
                "RMSE": float(f"{f.rmse:.4g}"),
                "unit": f.unit or "-",
                "NRMSE [%]": "n/a" if f.nrmse is None else round(100 * f.nrmse, 2),
                "R^2": "n/a" if f.r2 is None else round(f.r2, 4),
                "reference": f.reference,
            }
        )
    for e in ver.emg:
        rows.append(
            {
                "signal": f"{e.force} vs envelope({e.emg})",
                "RMSE": "",
                "unit": "",
                "NRMSE [%]": "",
                "R^2": f"r = {e.correlation:+.3f}; best {e.best_correlation:+.3f} at "
                f"{1e3 * e.lag:+.1f} ms",
                "reference": f"EMG of part {e.part}",
            }
        )
    names = [n for n in (*POSITIONS, "P_ten_or") if n in ver.references]
    t = ver.simulated.t
    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(10, 1.7 * len(names) + 0.8))
    axes = np.atleast_1d(axes)
    for ax, n in zip(axes, names, strict=True):
        scale, unit = (1e3, "mm") if n in POSITIONS else (1.0, "N")
        ax.plot(t, scale * ver.references[n], color="0.6", lw=1.5, label="recorded")
        ax.plot(t, scale * np.asarray(ver.simulated[n]), "k--", lw=0.8, label="simulated")
        ax.set_ylabel(f"{n} [{unit}]")
    axes[0].legend()
    finish_panels(fig, axes, "Verification: the model driven by the estimated forces")
    name = ctx.savefig(
        fig,
        "verification.png",
        "The model driven by the recorded load and the estimated forces (black dashed) "
        "against the recording (grey): markers x0..x4 in mm and the tendon force at the "
        "origin P_ten_or in N (eq. 11 from the reference kinematics), against time in s.",
    )
    marker_fits = [f for f in ver.fits if f.name in POSITIONS and f.nrmse is not None]
    worst = max(marker_fits, key=lambda f: f.nrmse, default=None)
    verdict = (
        f"markers within NRMSE {100 * worst.nrmse:.2g} % (worst {worst.name})"
        if worst is not None
        else "no marker compared"
    )
    if ver.emg:
        verdict += "; EMG r = " + ", ".join(f"{e.correlation:+.2f}" for e in ver.emg)
    pfile = params_file(ctx)
    return Section(
        "Verification: simulation with the estimated forces",
        str(ver),
        [name],
        rows,
        verdict=verdict,
        commands=[
            ctx.command("verify", ctx.recording_file, "--params", pfile, "--forces", "forces.csv")
        ],
        results=[ver],
    )

"""Built-in batch steps that call the package's capabilities: smoothing the markers,
identifying K and L, recovering the internal forces.

Each imports its capability when it first runs (in the worker), and returns a new
recording for the following steps together with a few summary numbers for the table.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..io.recording import Recording
from .steps import _finite

__all__ = ["smooth", "identify", "invert_forces"]


def smooth(rec: Recording, model: str = "white-jerk") -> tuple[Recording, dict[str, Any]]:
    """Smooth the markers (Kalman filter + RTS smoother), adding velocities and
    accelerations.

    Parameters
    ----------
    rec : Recording
        With ``x0..x4`` in m on a uniform grid (NaN = missing).
    model : str
        Process model of :func:`myochain.kinematics.estimate_kinematics`.

    Returns
    -------
    recording : Recording
        The input unchanged (the raw markers ``x0..x4`` included), with the smoothed
        positions ``xs0..xs4``, ``v0..v4``, ``a0..a4`` and their ``sd_`` columns added
        (SI), as ``myochain smooth`` writes them
        (:func:`~myochain.io.kinematic_columns.smoothed_recording`); the following steps
        take ``v`` and ``a`` as estimates.
    values : dict
        ``noise_sd_x<k>`` (m), the noise level used per marker, and ``model``.
    """
    from ..io.kinematic_columns import smoothed_recording
    from ..kinematics import estimate_kinematics

    kin = estimate_kinematics(rec.t, rec, model=model)
    out = smoothed_recording(rec, kin, {"smoothed": kin.model})
    values: dict[str, Any] = {
        f"noise_sd_{n}": float(sd) for n, sd in zip(kin.names, kin.noise_sd, strict=True)
    }
    values["model"] = kin.best_model or kin.model
    return out, values


def identify(rec: Recording, masses: object = None) -> dict[str, Any]:
    """Fit K and L to the markers of a stepwise protocol (grey-box, maximum likelihood).

    Parameters
    ----------
    rec : Recording
        ``t`` (s), ``x0..x4`` (m) and ``P_ext`` (N) of a stepwise protocol.
    masses : array_like of 5 or MuscleParameters, optional
        Reduced masses in kg (the paper's by default).

    Returns
    -------
    dict
        ``K<k>`` (N/m), ``L<k>`` (N s/m) and their standard errors ``K<k>_se``,
        ``L<k>_se``.
    """
    from ..identification import greybox_identify

    fit = greybox_identify(rec, masses)
    out: dict[str, Any] = {}
    for k in range(5):
        out[f"K{k}"] = float(fit.params.K[k])
        out[f"K{k}_se"] = float(fit.K_se[k])
    for k in range(5):
        out[f"L{k}"] = float(fit.params.L[k])
        out[f"L{k}_se"] = float(fit.L_se[k])
    return out


def invert_forces(
    rec: Recording, params: Any = None, model: str = "auto"
) -> tuple[Recording, dict[str, Any]]:
    """Recover the internal forces from the markers and ``P_ext``.

    Parameters
    ----------
    rec : Recording
        ``t`` (s), ``x0..x4`` (m) and ``P_ext`` (N).
    params : MuscleParameters, optional
        The muscle's coefficients (the paper's by default).
    model : {"auto", "balanced", "unbalanced", "joint"}
        Which inversion of :func:`myochain.forces.inversion.invert`; ``"auto"``: the
        one :func:`myochain.forces.inversion.auto_model` chooses (eq. 5 on exact
        derivatives, the joint smoother otherwise).

    Returns
    -------
    recording : Recording
        The input with the estimated forces added as columns (N).
    values : dict
        ``mean_<force>`` and ``max_abs_<force>`` (N) for every estimated force.
    """
    from ..forces import auto_model, invert
    from ..model import Muscle

    if model == "auto":
        model = auto_model(rec)[0]
    forces = invert(Muscle(params), rec, model)
    cols = dict(rec.columns)
    cols.update({name: np.asarray(v, dtype=float) for name, v in forces.signals.items()})
    values: dict[str, Any] = {}
    for name, v in forces.signals.items():
        values[f"mean_{name}"] = _finite(np.mean, np.asarray(v, dtype=float))
        values[f"max_abs_{name}"] = _finite(np.max, np.abs(np.asarray(v, dtype=float)))
    out = Recording(
        rec.t, cols, metadata={**rec.metadata, "forces_model": model}, source=rec.source
    )
    return out, values

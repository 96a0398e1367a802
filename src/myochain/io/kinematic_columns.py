"""Velocity and acceleration columns of a recording: exact, or estimated by a smoother.

A recording may carry the derivatives of its markers as columns ``v0..v4`` (m/s) and
``a0..a4`` (m/s^2). They are *exact* when they come from a simulation (``myochain
simulate`` writes them), and *estimated* when a smoother computed them from the markers
(``myochain smooth``). The two are told apart by the standard deviations: estimated
derivatives come with ``sd_v0..sd_v4`` and ``sd_a0..sd_a4`` columns (and the sidecar of
``myochain smooth`` says ``"derivatives": "estimated"``). The algebraic force models use
exact derivatives as they are, and estimated ones with their uncertainty.

A smoothed recording (:func:`smoothed_recording`) keeps every column of the input as it
was, the raw markers ``x0..x4`` included, and adds the smoothed positions ``xs0..xs4``
(m), ``v0..v4``, ``a0..a4`` and the ``sd_`` column of each. An input column that has the
name of one of these (e.g. the exact ``v0`` of a simulation) is kept as ``input_<name>``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ..signals import ACCELERATIONS, POSITIONS, VELOCITIES, derivative_names, smoothed_name
from .recording import Recording

__all__ = [
    "SMOOTHED_POSITIONS",
    "EstimatedKinematics",
    "derivatives_kind",
    "estimated_kinematics",
    "kinematic_units",
    "smoothed_recording",
]

#: Columns of the smoothed marker positions (m).
SMOOTHED_POSITIONS = tuple(smoothed_name(n) for n in POSITIONS)
_SD_DERIVATIVES = tuple(f"sd_{n}" for n in VELOCITIES + ACCELERATIONS)


@dataclass(frozen=True)
class EstimatedKinematics:
    """Smoothed positions and derivatives read from a recording's columns (5 x N each).

    Attributes
    ----------
    position, velocity, acceleration : numpy.ndarray
        In m, m/s and m/s^2; the position is ``xs0..xs4`` when present, else the markers.
    sd_position, sd_velocity, sd_acceleration : numpy.ndarray
        Their standard deviations (``sd_position`` is zero for raw markers).
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    sd_position: np.ndarray
    sd_velocity: np.ndarray
    sd_acceleration: np.ndarray


def derivatives_kind(rec: Recording) -> Literal["exact", "estimated"] | None:
    """Whether the recording has the velocity and acceleration columns, and of which kind.

    Parameters
    ----------
    rec : Recording
        The recording.

    Returns
    -------
    {"exact", "estimated"} or None
        None unless every one of ``v0..v4`` and ``a0..a4`` is present; ``"estimated"``
        when any ``sd_v<k>``/``sd_a<k>`` column is present or the metadata say
        ``"derivatives": "estimated"``; else ``"exact"`` (a simulation's).
    """
    if not all(n in rec for n in (*VELOCITIES, *ACCELERATIONS)):
        return None
    if rec.metadata.get("derivatives") == "estimated" or any(n in rec for n in _SD_DERIVATIVES):
        return "estimated"
    return "exact"


def _stack(rec: Recording, names: tuple[str, ...]) -> np.ndarray:
    return np.vstack([rec[n] for n in names])


def estimated_kinematics(rec: Recording) -> EstimatedKinematics | None:
    """The smoothed kinematics stored in a recording's columns, if it has them.

    Parameters
    ----------
    rec : Recording
        A recording written by ``myochain smooth`` (or :func:`smoothed_recording`).

    Returns
    -------
    EstimatedKinematics or None
        None unless the derivatives are estimated (:func:`derivatives_kind`) and every
        ``sd_v`` and ``sd_a`` column is present.
    """
    if derivatives_kind(rec) != "estimated" or not all(n in rec for n in _SD_DERIVATIVES):
        return None
    smoothed = all(n in rec for n in SMOOTHED_POSITIONS)
    position = _stack(rec, SMOOTHED_POSITIONS if smoothed else POSITIONS)
    sd_names = tuple(f"sd_{n}" for n in SMOOTHED_POSITIONS)
    sd_position = (
        _stack(rec, sd_names)
        if smoothed and all(n in rec for n in sd_names)
        else np.zeros_like(position)
    )
    return EstimatedKinematics(
        position,
        _stack(rec, VELOCITIES),
        _stack(rec, ACCELERATIONS),
        sd_position,
        _stack(rec, tuple(f"sd_{n}" for n in VELOCITIES)),
        _stack(rec, tuple(f"sd_{n}" for n in ACCELERATIONS)),
    )


def kinematic_units(markers: Sequence[str]) -> dict[str, str]:
    """SI units of the columns :func:`smoothed_recording` writes for markers of any name.

    Parameters
    ----------
    markers : sequence of str
        The markers' names (positions in m).

    Returns
    -------
    dict of str to str
        The unit of each marker, of its smoothed position, velocity and acceleration
        and of their ``sd_`` columns, e.g. ``{"disp": "m", "a_disp": "m/s^2", ...}``.
    """
    out: dict[str, str] = {}
    for m in markers:
        v, a = derivative_names(m)
        for name, unit in ((m, "m"), (smoothed_name(m), "m"), (v, "m/s"), (a, "m/s^2")):
            out[name] = out[f"sd_{name}"] = unit
    return out


def smoothed_recording(
    rec: Recording, kinematics: Any, metadata: dict[str, Any] | None = None
) -> Recording:
    """The recording with the smoothed kinematics of its markers added as columns.

    Parameters
    ----------
    rec : Recording
        The input, with the markers that were smoothed (``x0..x4``, or any others).
    kinematics : KinematicsResult
        From :func:`myochain.kinematics.estimate_kinematics` on ``rec`` (anything with
        ``position``, ``velocity``, ``acceleration`` and their ``sd_`` arrays, n x N, and
        the marker ``names``; without ``names`` the markers are ``x0..x4``).
    metadata : dict, optional
        Added to the recording's metadata (with ``"derivatives": "estimated"``).

    Returns
    -------
    Recording
        Every input column unchanged; then, for markers ``x0..x4``, ``xs0..xs4``,
        ``v0..v4``, ``a0..a4`` and ``sd_xs0..sd_xs4``, ``sd_v0..sd_v4``, ``sd_a0..sd_a4``
        (SI); for a marker of another name ``m``, ``xs_m``, ``v_m``, ``a_m`` and their
        ``sd_`` columns (:func:`myochain.signals.smoothed_name`,
        :func:`myochain.signals.derivative_names`). Input columns with those names are
        kept as ``input_<name>``.
    """
    markers = tuple(getattr(kinematics, "names", POSITIONS))
    named = [(smoothed_name(m), *derivative_names(m)) for m in markers]
    groups = [
        (tuple(n[j] for n in named), attr)
        for j, attr in enumerate(("position", "velocity", "acceleration"))
    ]
    added: dict[str, np.ndarray] = {}
    for names, attr in groups:
        arr = np.asarray(getattr(kinematics, attr), dtype=float)
        added.update({n: arr[i] for i, n in enumerate(names)})
    for names, attr in groups:
        arr = np.asarray(getattr(kinematics, f"sd_{attr}"), dtype=float)
        added.update({f"sd_{n}": np.broadcast_to(arr[i], rec.t.shape) for i, n in enumerate(names)})
    columns = {(f"input_{k}" if k in added else k): v for k, v in rec.columns.items()}
    columns.update(added)
    meta = {**rec.metadata, **(metadata or {}), "derivatives": "estimated"}
    return Recording(rec.t, columns, metadata=meta, source=rec.source)

"""Signal names of the muscle model, as in the paper (the documentation's conventions page)."""

from __future__ import annotations

import re

__all__ = [
    "INPUTS",
    "BALANCED_INPUTS",
    "UNBALANCED_INPUTS",
    "NODAL_INPUTS",
    "STATES",
    "POSITIONS",
    "VELOCITIES",
    "ACCELERATIONS",
    "FORCE_OUTPUTS",
    "OUTPUTS",
    "ELEMENT_FORCES",
    "NODAL_FORCES",
    "UNITS",
    "unit_of",
    "derivative_names",
    "smoothed_name",
    "is_indexed_marker",
]

#: Inputs of the full model (eq. 6): external force and the six element forces, N.
INPUTS = ("P_ext", "P11", "P12", "P21", "P22", "P31", "P32")
#: The six internal element forces of eq. 6.
ELEMENT_FORCES = INPUTS[1:]
#: Inputs of the balanced model (eq. 5): P_j1 = P_j2 = P_j.
BALANCED_INPUTS = ("P_ext", "P1", "P2", "P3")
#: Inputs of the unbalanced model (eq. 7): P21 = P22 = P2.
UNBALANCED_INPUTS = ("P_ext", "P11", "P12", "P2", "P31", "P32")
#: Net internal forces on masses 1..4 (the documentation's numerical notes, what the motion determines).
NODAL_FORCES = ("f1", "f2", "f3", "f4")
#: Inputs of the nodal-force model: external force and the four nodal forces.
NODAL_INPUTS = ("P_ext", *NODAL_FORCES)

POSITIONS = tuple(f"x{k}" for k in range(5))
VELOCITIES = tuple(f"v{k}" for k in range(5))
ACCELERATIONS = tuple(f"a{k}" for k in range(5))
#: States of the model: displacements (m) and velocities (m/s) of the five masses.
STATES = POSITIONS + VELOCITIES
#: Force outputs: eqs. 1, 2, 10 and 11.
FORCE_OUTPUTS = ("F_ins", "F_or", "P_ten_in", "P_ten_or")
#: All outputs of the full model.
OUTPUTS = POSITIONS + VELOCITIES + ACCELERATIONS + FORCE_OUTPUTS

UNITS: dict[str, str] = {"t": "s"}
UNITS.update({n: "m" for n in POSITIONS})
UNITS.update({n: "m/s" for n in VELOCITIES})
UNITS.update({n: "m/s^2" for n in ACCELERATIONS})
UNITS.update(
    {n: "N" for n in FORCE_OUTPUTS + INPUTS + BALANCED_INPUTS + UNBALANCED_INPUTS + NODAL_FORCES}
)


def unit_of(name: str) -> str:
    """SI unit of a named signal (``""`` when unknown, e.g. EMG).

    Parameters
    ----------
    name : str
        Signal name; an ``sd_`` prefix (standard deviation) has the unit of the signal.

    Returns
    -------
    str
        The unit, e.g. ``"m/s"``.
    """
    base = name[3:] if name.startswith("sd_") else name
    return UNITS.get(base, "")


_INDEXED = re.compile(r"x(\d+)")


def is_indexed_marker(name: str) -> bool:
    """Whether ``name`` is a marker of the chain's naming, ``x<k>`` (``x0``, ``x12``, ...).

    Parameters
    ----------
    name : str
        Column name.

    Returns
    -------
    bool
    """
    return _INDEXED.fullmatch(name) is not None


def derivative_names(name: str) -> tuple[str, str]:
    """Velocity and acceleration names of a marker: ``x<k>`` gives ``v<k>``, ``a<k>``.

    Parameters
    ----------
    name : str
        Marker (position) name; any name ``m`` other than ``x<k>`` gives ``v_m``, ``a_m``.

    Returns
    -------
    tuple of str
        The velocity and the acceleration names.
    """
    match = _INDEXED.fullmatch(name)
    if match:
        return f"v{match.group(1)}", f"a{match.group(1)}"
    return f"v_{name}", f"a_{name}"


def smoothed_name(name: str) -> str:
    """Name of a marker's smoothed position: ``x<k>`` gives ``xs<k>``, any other ``m``
    gives ``xs_m`` (the raw marker keeps its name).

    Parameters
    ----------
    name : str
        Marker (position) name.

    Returns
    -------
    str
    """
    match = _INDEXED.fullmatch(name)
    return f"xs{match.group(1)}" if match else f"xs_{name}"


UNITS.update({smoothed_name(n): "m" for n in POSITIONS})  # smoothed positions xs0..xs4

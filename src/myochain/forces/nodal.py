"""Algebra of eqs. 5 and 7: nodal forces from kinematics, and what they determine.

Lines 2-5 of eq. 7 (and the four lines of eq. 5) are the equations of motion of masses
1..4 (eq. 6); their right-hand sides are the nodal forces (DESIGN.md section 5)

    f1 = P11,  f2 = P21 - P12,  f3 = P31 - P22,  f4 = -P32,
    f_k = [M a + Lmat v + Kmat x]_k,  k = 1..4.

The balanced model (eq. 5, P_j1 = P_j2 = P_j) maps three unknowns onto the four nodal
forces (``f = E p``); the unbalanced model (eq. 7, P21 = P22 = P2) maps five unknowns
``(P11, P12, P2, P31, P32)`` onto them with rank 4, null direction (0, 1, 1, 1, 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_signals
from ..errors import ParameterError
from ..model import Muscle, as_muscle
from ..parameters import N_PARTS, MuscleParameters

__all__ = [
    "BALANCED_MAP",
    "UNBALANCED_MAP",
    "UNBALANCED_NAMES",
    "BALANCED_NAMES",
    "RankDiagnosis",
    "nodal_forces_from_kinematics",
    "balanced_least_squares",
    "unbalanced_rank",
    "line1_transfer",
]

#: Balanced element forces ``(P1, P2, P3)`` to nodal forces (eq. 5).
BALANCED_MAP = np.array([[1.0, 0, 0], [-1, 1, 0], [0, -1, 1], [0, 0, -1]])
BALANCED_MAP.setflags(write=False)
#: Unknowns of the balanced model.
BALANCED_NAMES = ("P1", "P2", "P3")
#: Unbalanced element forces ``(P11, P12, P2, P31, P32)`` to nodal forces (eq. 7).
UNBALANCED_MAP = np.array([[1.0, 0, 0, 0, 0], [0, -1, 1, 0, 0], [0, 0, -1, 1, 0], [0, 0, 0, 0, -1]])
UNBALANCED_MAP.setflags(write=False)
#: Unknowns of the unbalanced model.
UNBALANCED_NAMES = ("P11", "P12", "P2", "P31", "P32")


def nodal_forces_from_kinematics(
    muscle: Muscle | MuscleParameters,
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    *,
    sd: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Nodal forces from displacements, velocities and accelerations (eqs. 5, 7, lines 2-5).

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    x, v, a : numpy.ndarray, shape (5, N)
        Displacements (m), velocities (m/s) and accelerations (m/s^2) of the markers; NaN
        marks a missing sample (its forces are NaN).
    sd : tuple of three numpy.ndarray, shape (5, N), optional
        Their standard deviations; propagated to the forces as if independent (the
        kinematic smoother's cross-covariances are not used).

    Returns
    -------
    f : numpy.ndarray, shape (4, N)
        ``f1..f4`` in N.
    sd_f : numpy.ndarray, shape (4, N) or None
        Standard deviations in N.

    Raises
    ------
    ParameterError
        If an array is infinite or not of shape (5, N).
    """
    muscle = as_muscle(muscle)
    x = as_signals(x, "x", rows=N_PARTS, allow_nan=True)
    N = x.shape[1]
    v = as_signals(v, "v", rows=N_PARTS, samples=N, allow_nan=True)
    a = as_signals(a, "a", rows=N_PARTS, samples=N, allow_nan=True)
    M, Lm, Km = muscle.mass_matrix, muscle.damping_matrix, muscle.stiffness_matrix
    f = (M @ a + Lm @ v + Km @ x)[1:]  # eq. 7, lines 2-5 (eq. 5 after P_j1 = P_j2)
    if sd is None:
        return f, None
    if not (isinstance(sd, (tuple, list)) and len(sd) == 3):
        raise ParameterError("sd must be three (5, N) arrays: sd of x, v and a")
    sx, sv, sa = (
        as_signals(s, f"sd[{i}]", rows=N_PARTS, samples=N, allow_nan=True) for i, s in enumerate(sd)
    )
    var = (M**2) @ sa**2 + (Lm**2) @ sv**2 + (Km**2) @ sx**2
    return f, np.sqrt(var[1:])


def balanced_least_squares(
    f: np.ndarray, sd_f: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Least-squares ``P1, P2, P3`` of eq. 5 from the four nodal forces.

    The residual of ``f = E p`` lies along (1, 1, 1, 1): it is a quarter of the imbalance
    ``r = f1 + f2 + f3 + f4`` in each line (DESIGN.md section 5).

    Parameters
    ----------
    f : numpy.ndarray, shape (4, N)
        Nodal forces ``f1..f4`` in N.
    sd_f : numpy.ndarray, shape (4, N), optional
        Their standard deviations (N), taken as independent.

    Returns
    -------
    p : numpy.ndarray, shape (3, N)
        ``P1, P2, P3`` in N.
    imbalance : numpy.ndarray, shape (N,)
        ``f1 + f2 + f3 + f4`` in N (zero for balanced forces).
    sd_p : numpy.ndarray, shape (3, N) or None
        Standard deviations (N), from independent ``sd_f``.

    Raises
    ------
    ParameterError
        If ``f`` or ``sd_f`` is infinite or not of shape (4, N).
    """
    f = as_signals(f, "f", rows=4, allow_nan=True)
    if sd_f is not None:
        sd_f = as_signals(sd_f, "sd_f", rows=4, samples=f.shape[1], allow_nan=True)
    pinv = np.linalg.pinv(BALANCED_MAP)
    p = pinv @ f
    imbalance = f.sum(axis=0)
    sd_p = None if sd_f is None else np.sqrt((pinv**2) @ sd_f**2)
    return p, imbalance, sd_p


@dataclass(frozen=True)
class RankDiagnosis:
    """Rank of the five equations of eq. 7 in the five unknowns ``P11, P12, P2, P31, P32``.

    Attributes
    ----------
    rank : int
        Numerical rank (4 for the model: line 1 adds nothing to lines 2-5).
    null_direction : numpy.ndarray, shape (5,)
        Unit vector of unknowns that changes no equation, sign fixed so that its largest
        entry is positive; ``(0, 1, 1, 1, 0)/sqrt(3)`` for the model.
    singular_values : numpy.ndarray
        Of the stacked (real) system over the test frequencies.
    names : tuple of str
        Order of the unknowns.
    """

    rank: int
    null_direction: np.ndarray
    singular_values: np.ndarray
    names: tuple[str, ...] = UNBALANCED_NAMES

    def __str__(self) -> str:
        nd = ", ".join(
            # round first so that rounding noise of an exact zero does not print as -0.000
            f"{n}: {round(float(v), 3) + 0.0:+.3f}"
            for n, v in zip(self.names, self.null_direction, strict=True)
        )
        return (
            f"eq. 7 has rank {self.rank} in ({', '.join(self.names)}); "
            f"null direction ({nd}): P2 is fixed only by a closure"
        )


def line1_transfer(muscle: Muscle | MuscleParameters, s: complex) -> np.ndarray:
    """Transfer of each unbalanced unknown to ``P_a`` (line 1 of eq. 7) at ``s`` (1/s).

    With ``x0`` clamped, masses 1..4 obey ``Z(s) X = f`` with ``Z = M s^2 + Lmat s +
    Kmat`` (rows and columns 1..4), and ``P_a = -(L0 s + K0) X1`` (DESIGN.md section 4).

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    s : complex
        Laplace variable in 1/s.

    Returns
    -------
    numpy.ndarray, shape (5,)
        Transfers (N/N) of ``P11, P12, P2, P31, P32``.
    """
    muscle = as_muscle(muscle)
    M, Lm, Km = muscle.mass_matrix, muscle.damping_matrix, muscle.stiffness_matrix
    Z = (M * s**2 + Lm * s + Km)[1:, 1:]
    G1 = np.linalg.solve(Z.T, np.eye(4)[0])  # row 0 of Z^-1: G_1k
    K0, L0 = muscle.params.K[0], muscle.params.L[0]
    return -(L0 * s + K0) * (G1 @ UNBALANCED_MAP)


def unbalanced_rank(
    muscle: Muscle | MuscleParameters, omegas: np.ndarray | None = None
) -> RankDiagnosis:
    """Rank and null direction of the 5x5 system of eq. 7 (kernels of line 1 included).

    Line 1 (``P_a = P_p - P_ext``) is evaluated as transfer functions of the unknowns at
    ``s = 0`` and ``s = i omega``; lines 2-5 are :data:`UNBALANCED_MAP`.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    omegas : array_like, optional
        Angular frequencies in rad/s (default: 0 and 1..1e4 rad/s, log-spaced).

    Returns
    -------
    RankDiagnosis
    """
    muscle = as_muscle(muscle)
    if omegas is None:
        omegas = np.concatenate([[0.0], np.logspace(0, 4, 9)])
    rows = [UNBALANCED_MAP.astype(complex)]
    for w in np.asarray(omegas, dtype=float):
        k = line1_transfer(muscle, 1j * w)
        rows.append((k / max(np.abs(k).max(), 1e-300))[None])
    Mx = np.vstack(rows)
    Mr = np.vstack([Mx.real, Mx.imag])
    _, sv, vt = np.linalg.svd(Mr)
    tol = max(Mr.shape) * np.finfo(float).eps * sv[0] * 1e3
    rank = int(np.sum(sv > tol))
    null = vt[-1]
    null = null * np.sign(null[np.argmax(np.abs(null))])
    return RankDiagnosis(rank, null, sv)

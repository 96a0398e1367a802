"""The clamped subsystem: x0 as a prescribed motion, masses 1..4 (8 states).

Masses 1..4 of eq. 6 with the insertion x0 given: x0 drives mass 1 through the tendon
force ``L0 v0 + K0 x0`` (the documentation's numerical notes, kernels of eqs. 8-9). Its eight poles are the ``s_i`` of
eqs. 8-9. The force the motion needs is the first line of eq. 6,
``P_ext = -(m0 a0 + L0 (v0 - v1) + K0 (x0 - x1))``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import control
import numpy as np

from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters
from ..signals import ELEMENT_FORCES

__all__ = ["ClampedMatrices", "clamped_system", "CLAMPED_STATES", "CLAMPED_INPUTS"]

#: States of the clamped subsystem: displacements (m) and velocities (m/s) of masses 1..4.
CLAMPED_STATES = ("x1", "x2", "x3", "x4", "v1", "v2", "v3", "v4")
#: Inputs of the clamped subsystem: the motion of the insertion and the element forces.
CLAMPED_INPUTS = ("x0", "v0", "a0", *ELEMENT_FORCES)
#: Outputs: the states and the force ``P_ext`` that the prescribed motion requires.
CLAMPED_OUTPUTS = (*CLAMPED_STATES, "P_ext")

_IDX = [1, 2, 3, 4, 6, 7, 8, 9]  # rows/columns of the full state for masses 1..4


@dataclass(frozen=True)
class ClampedMatrices:
    """State-space pieces of the clamped subsystem (states ``x1..x4, v1..v4``).

    Attributes
    ----------
    A : numpy.ndarray, shape (8, 8)
        State matrix in 1/s; its eigenvalues are the ``s_i`` of eqs. 8-9.
    b_motion : numpy.ndarray, shape (8, 2)
        Input columns of ``x0`` (m) and ``v0`` (m/s): the force ``K0 x0 + L0 v0`` on mass 1.
    B_nodal : numpy.ndarray, shape (8, 4)
        Input columns of the nodal forces ``f1..f4`` (N) on masses 1..4.
    c_tendon : numpy.ndarray, shape (8,)
        Output row of ``L0 v1 + K0 x1`` (N), the pull of the insertion tendon on mass 1's side.
    m0, K0, L0, m1 : float
        Coefficients that enter eqs. 8-9 directly (kg, N/m, N s/m, kg).
    """

    A: np.ndarray
    b_motion: np.ndarray
    B_nodal: np.ndarray
    c_tendon: np.ndarray
    m0: float
    K0: float
    L0: float
    m1: float

    @classmethod
    def from_muscle(cls, muscle: Muscle | MuscleParameters) -> ClampedMatrices:
        """Cut the clamped subsystem out of the full model of eq. 6.

        Parameters
        ----------
        muscle : Muscle or MuscleParameters
            The muscle; its origin node x0 becomes a prescribed input.

        Returns
        -------
        ClampedMatrices
        """
        muscle = as_muscle(muscle)
        p = muscle.params
        K0, L0, m0, m1 = float(p.K[0]), float(p.L[0]), float(p.m[0]), float(p.m[1])
        A = muscle.A[np.ix_(_IDX, _IDX)].copy()
        b = np.zeros((8, 2))
        b[4] = [K0 / m1, L0 / m1]
        Bn = np.zeros((8, 4))
        Bn[4:] = np.diag(1.0 / p.m[1:])
        c = np.zeros(8)
        c[0], c[4] = K0, L0
        for arr in (A, b, Bn, c):
            arr.setflags(write=False)
        return cls(A, b, Bn, c, m0, K0, L0, m1)

    @cached_property
    def x0_realization(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Proper realisation of ``(L0 s + K0) X1`` driven by ``x0`` alone: ``(b, c, d)``.

        With ``z1 = v1 - (L0/m1) x0`` in place of ``v1`` the state matrix is unchanged,
        the input column is ``b = (L0/m1) A e_v1 + (K0/m1) e_v1`` and the output is
        ``c z + d x0`` with ``c = c_tendon`` and ``d = L0^2/m1``: the biproper transfer
        ``(L0 s + K0)^2 G11(s)`` of the documentation's numerical notes, kernels of eqs. 8-9.
        """
        e = np.zeros(8)
        e[4] = 1.0
        b = (self.L0 / self.m1) * self.A[:, 4] + (self.K0 / self.m1) * e
        b.setflags(write=False)
        return b, self.c_tendon, self.L0**2 / self.m1


def clamped_system(muscle: Muscle | MuscleParameters) -> control.StateSpace:
    """The clamped subsystem as a named :class:`control.StateSpace` (8 states).

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The muscle whose origin x0 is prescribed (clamped or moved by the caller).

    Returns
    -------
    control.StateSpace
        Inputs ``x0`` (m), ``v0`` (m/s), ``a0`` (m/s^2) (the prescribed motion of the
        insertion; ``v0`` and ``a0`` must be its derivatives) and the element forces
        ``P11..P32`` (N); states ``x1..x4, v1..v4``; outputs the states and ``P_ext``
        (N), the external force that produces the motion (eq. 6, first line).
        With the forces zero, ``P_ext`` is the passive component ``P_p`` of eq. 8; with the
        motion zero it is ``-P_a`` of eq. 9.
    """
    muscle = as_muscle(muscle)
    cm = ClampedMatrices.from_muscle(muscle)
    Tn = muscle.nodal_force_matrix[:, 1:]  # 4 x 6, element forces -> f1..f4
    B = np.hstack([cm.b_motion, np.zeros((8, 1)), cm.B_nodal @ Tn])
    C = np.vstack([np.eye(8), cm.c_tendon])
    D = np.zeros((9, len(CLAMPED_INPUTS)))
    D[8, :3] = [-cm.K0, -cm.L0, -cm.m0]
    return control.ss(
        cm.A,
        B,
        C,
        D,
        inputs=list(CLAMPED_INPUTS),
        states=list(CLAMPED_STATES),
        outputs=list(CLAMPED_OUTPUTS),
        name="muscle_clamped",
    )

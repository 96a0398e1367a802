"""The five-mass muscle of eq. 6 as a named linear state-space system.

``M xdd + Lmat xd + Kmat x = F u`` with ``u = [P_ext, P11, P12, P21, P22, P31, P32]``.
Positive x points towards the origin; the force elements of a part pull its two ends
together.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any, Literal

import control
import numpy as np

from .errors import ParameterTypeError, SignalNameError
from .parameters import N_PARTS, MuscleParameters
from .signals import (
    BALANCED_INPUTS,
    INPUTS,
    NODAL_INPUTS,
    OUTPUTS,
    STATES,
    UNBALANCED_INPUTS,
)

__all__ = ["Muscle", "InputSet", "INPUT_MAPS", "as_muscle", "is_piecewise"]

InputSet = Literal["full", "balanced", "unbalanced", "nodal"]


def _input_maps() -> dict[str, np.ndarray]:
    """Matrices T with u_full = T u_reduced for the paper's reduced input sets."""
    full = {n: i for i, n in enumerate(INPUTS)}

    def build(names: tuple[str, ...], expand: dict[str, tuple[str, ...]]) -> np.ndarray:
        T = np.zeros((len(INPUTS), len(names)))
        for j, name in enumerate(names):
            for target in expand.get(name, (name,)):
                T[full[target], j] = 1.0
        return T

    return {
        "full": np.eye(len(INPUTS)),
        "balanced": build(
            BALANCED_INPUTS, {"P1": ("P11", "P12"), "P2": ("P21", "P22"), "P3": ("P31", "P32")}
        ),
        "unbalanced": build(UNBALANCED_INPUTS, {"P2": ("P21", "P22")}),
    }


#: Maps from reduced input vectors to the full seven inputs (``u = T @ u_reduced``).
INPUT_MAPS: dict[str, np.ndarray] = _input_maps()
for _T in INPUT_MAPS.values():
    _T.setflags(write=False)

_INPUT_NAMES: dict[str, tuple[str, ...]] = {
    "full": INPUTS,
    "balanced": BALANCED_INPUTS,
    "unbalanced": UNBALANCED_INPUTS,
    "nodal": NODAL_INPUTS,
}


def _position(names: tuple[str, ...], name: str, what: str) -> int:
    """Where ``name`` stands in ``names``, or a SignalNameError naming ``what`` it is not."""
    try:
        return names.index(name)
    except ValueError:
        raise SignalNameError(f"unknown {what} {name!r}; expected one of {list(names)}") from None


def _system_property(kind: InputSet, doc: str) -> cached_property:
    """A :class:`Muscle` attribute: ``muscle.system(kind)``, made on first use and kept."""

    def named_system(self: Muscle) -> control.StateSpace:
        return self.system(kind)

    named_system.__doc__ = doc
    return cached_property(named_system)


class Muscle:
    """Wojnicz & Wittbrodt's five-part rheological muscle (eq. 6) as a state-space system.

    Parameters
    ----------
    params : MuscleParameters, optional
        Stiffness (N/m), damping (N s/m) and mass (kg) coefficients; the paper's values
        (:meth:`MuscleParameters.paper`) by default.

    Attributes
    ----------
    params : MuscleParameters
        The coefficients.
    A, B, C, D : numpy.ndarray
        State-space matrices of the full model: 10 states ``x0..x4, v0..v4`` (m, m/s),
        7 inputs ``P_ext, P11..P32`` (N) and 19 outputs ``x0..x4, v0..v4, a0..a4, F_ins,
        F_or, P_ten_in, P_ten_or`` (m, m/s, m/s^2, N).

    Examples
    --------
    >>> from myochain import Muscle
    >>> muscle = Muscle()
    >>> muscle.ss.ninputs, muscle.ss.nstates, muscle.ss.noutputs
    (7, 10, 19)
    """

    def __init__(self, params: MuscleParameters | None = None) -> None:
        if params is None:
            params = MuscleParameters.paper()
        if not isinstance(params, MuscleParameters):
            raise ParameterTypeError(
                f"params must be MuscleParameters, got {type(params).__name__}"
            )
        self.params = params
        self._build()

    def __repr__(self) -> str:
        return f"Muscle({self.params!r})"

    # -- matrices of eq. 6 ------------------------------------------------------------
    def _build(self) -> None:
        K, L, m = self.params.K, self.params.L, self.params.m
        n = N_PARTS
        Kmat = np.zeros((n, n))
        Lmat = np.zeros((n, n))
        for k in range(n - 1):  # spring k joins masses k and k+1
            for mat, c in ((Kmat, K[k]), (Lmat, L[k])):
                mat[k, k] += c
                mat[k + 1, k + 1] += c
                mat[k, k + 1] -= c
                mat[k + 1, k] -= c
        Kmat[n - 1, n - 1] += K[n - 1]  # spring 4 joins mass 4 to the ground
        Lmat[n - 1, n - 1] += L[n - 1]
        # Net force on each mass from u = [P_ext, P11, P12, P21, P22, P31, P32].
        F = np.zeros((n, len(INPUTS)))
        F[0, 0] = -1.0  # -P_ext
        F[1, 1] = 1.0  # +P11
        F[2, 3], F[2, 2] = 1.0, -1.0  # P21 - P12
        F[3, 5], F[3, 4] = 1.0, -1.0  # P31 - P22
        F[4, 6] = -1.0  # -P32
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            Minv = np.diag(1.0 / m)
            A = np.zeros((2 * n, 2 * n))
            A[:n, n:] = np.eye(n)
            A[n:, :n] = -Minv @ Kmat
            A[n:, n:] = -Minv @ Lmat
            B = np.zeros((2 * n, len(INPUTS)))
            B[n:, :] = Minv @ F
        if not (np.isfinite(A).all() and np.isfinite(B).all()):
            from .errors import ParameterError

            raise ParameterError(
                "params: K/m, L/m or 1/m overflow the floating-point range (largest K "
                f"{np.max(K):.3g} N/m, largest L {np.max(L):.3g} N s/m, smallest m "
                f"{np.min(m):.3g} kg)"
            )

        nout = len(OUTPUTS)
        C = np.zeros((nout, 2 * n))
        D = np.zeros((nout, len(INPUTS)))
        C[: 2 * n] = np.eye(2 * n)  # x0..x4, v0..v4
        C[2 * n : 3 * n] = A[n:]  # a0..a4
        D[2 * n : 3 * n] = B[n:]
        row = {name: i for i, name in enumerate(OUTPUTS)}
        # eq. 1: -F_ins = L0 (v0 - v1) + K0 (x0 - x1)
        r = row["F_ins"]
        C[r, [0, 1, n, n + 1]] = [-K[0], K[0], -L[0], L[0]]
        # eq. 2: F_or = L3 (v4 - v3) + K3 (x4 - x3) + P32
        r = row["F_or"]
        C[r, [3, 4, n + 3, n + 4]] = [-K[3], K[3], -L[3], L[3]]
        D[r, INPUTS.index("P32")] = 1.0
        # eq. 10: P_ten_in = P_ext
        D[row["P_ten_in"], INPUTS.index("P_ext")] = 1.0
        # eq. 11: P_ten_or = -L4 v4 - K4 x4
        r = row["P_ten_or"]
        C[r, [4, 2 * n - 1]] = [-K[4], -L[4]]

        for arr in (Kmat, Lmat, F, A, B, C, D):
            arr.setflags(write=False)
        self.mass_matrix = np.diag(m)
        self.mass_matrix.setflags(write=False)
        self.stiffness_matrix, self.damping_matrix, self.force_matrix = Kmat, Lmat, F
        self.A, self.B, self.C, self.D = A, B, C, D

    # -- named systems: :meth:`system` of each input set, made once --------------------
    ss = _system_property(
        "full", "Full model: inputs ``P_ext, P11..P32``, states ``x0..v4``, 19 named outputs."
    )
    balanced_ss = _system_property(
        "balanced", "Balanced model of eq. 5: inputs ``P_ext, P1, P2, P3`` (P_j1 = P_j2 = P_j)."
    )
    unbalanced_ss = _system_property(
        "unbalanced", "Unbalanced model of eq. 7: inputs ``P_ext, P11, P12, P2, P31, P32``."
    )
    nodal_ss = _system_property(
        "nodal",
        "Model driven by the nodal forces: inputs ``P_ext, f1..f4`` (the documentation's "
        "numerical notes, what the motion determines).",
    )

    def input_map(self, kind: InputSet) -> np.ndarray:
        """Matrix mapping the inputs of ``kind`` onto the seven full inputs.

        For ``"nodal"`` the map is onto the net forces of the five masses instead, since
        nodal forces have no unique element-force preimage.
        """
        if kind == "nodal":
            return self.nodal_input_matrix
        try:
            return INPUT_MAPS[kind]
        except (KeyError, TypeError):
            raise SignalNameError(
                f"kind must be one of {list(_INPUT_NAMES)}, got {kind!r}"
            ) from None

    @cached_property
    def nodal_input_matrix(self) -> np.ndarray:
        """5x5 map from ``[P_ext, f1..f4]`` to the net forces on masses 0..4 (N)."""
        G = np.zeros((N_PARTS, N_PARTS))
        G[0, 0] = -1.0
        G[1:, 1:] = np.eye(N_PARTS - 1)
        G.setflags(write=False)
        return G

    @cached_property
    def nodal_force_matrix(self) -> np.ndarray:
        """4x7 map from the full inputs to the nodal forces ``f1..f4`` (N)."""
        Nf = self.force_matrix[1:].copy()
        Nf.setflags(write=False)
        return Nf

    def system(self, kind: InputSet = "full") -> control.StateSpace:
        """The model as a named :class:`control.StateSpace` for one of the input sets.

        Parameters
        ----------
        kind : {"full", "balanced", "unbalanced", "nodal"}
            Which inputs: the seven of eq. 6, the balanced set of eq. 5, the unbalanced set
            of eq. 7, or ``P_ext`` with the four nodal forces ``f1..f4``.
        """
        if not isinstance(kind, str) or kind not in _INPUT_NAMES:
            raise SignalNameError(f"kind must be one of {list(_INPUT_NAMES)}, got {kind!r}")
        if kind == "nodal":
            n = N_PARTS
            G = self.nodal_input_matrix
            Minv = np.diag(1.0 / self.params.m)
            B = np.zeros((2 * n, n))
            B[n:] = Minv @ G
            D = np.zeros((len(OUTPUTS), n))
            D[2 * n : 3 * n] = B[n:]
            D[OUTPUTS.index("P_ten_in"), 0] = 1.0
            # F_or contains P32 = -f4.
            D[OUTPUTS.index("F_or"), 4] = -1.0
        else:
            T = INPUT_MAPS[kind]
            B, D = self.B @ T, self.D @ T
        return control.ss(
            self.A,
            B,
            self.C,
            D,
            inputs=list(_INPUT_NAMES[kind]),
            states=list(STATES),
            outputs=list(OUTPUTS),
            name=f"muscle_{kind}",
        )

    # -- convenience ------------------------------------------------------------------
    def input_names(self, kind: InputSet = "full") -> tuple[str, ...]:
        """Names of the inputs of an input set."""
        if not isinstance(kind, str) or kind not in _INPUT_NAMES:
            raise SignalNameError(f"kind must be one of {list(_INPUT_NAMES)}, got {kind!r}")
        return _INPUT_NAMES[kind]

    @property
    def state_names(self) -> tuple[str, ...]:
        """``x0..x4, v0..v4``."""
        return STATES

    @property
    def output_names(self) -> tuple[str, ...]:
        """The 19 named outputs."""
        return OUTPUTS

    def output_index(self, name: str) -> int:
        """Row of a named output in ``C`` and ``D``."""
        return _position(OUTPUTS, name, "output")

    def input_index(self, name: str) -> int:
        """Column of a named full input in ``B`` and ``D``."""
        return _position(INPUTS, name, "input")

    def static_state(self, u: object) -> np.ndarray:
        """Equilibrium state for constant full inputs ``u`` (7 values in N).

        Solves ``Kmat x = F u`` (velocities zero). Returns the 10-vector of states.
        """
        from ._validation import as_finite_array

        u = as_finite_array(u, "u", shape=(len(INPUTS),))
        x = np.linalg.solve(self.stiffness_matrix, self.force_matrix @ u)
        return np.concatenate([x, np.zeros(N_PARTS)])

    @cached_property
    def poles(self) -> np.ndarray:
        """Eigenvalues of A in 1/s, sorted by real part (fastest first)."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.lexsort((ev.imag, ev.real))]


def is_piecewise(model: object) -> bool:
    """Tell whether ``model`` is a work-dependent piecewise muscle.

    Parameters
    ----------
    model : object
        Any model.

    Returns
    -------
    bool
        True for a :class:`~myochain.identification.PiecewiseMuscle` (or an object with
        its interface: ``coefficients``, ``tables``, ``boundaries``, ``rate_band``).
    """
    return all(hasattr(model, a) for a in ("coefficients", "tables", "boundaries", "rate_band"))


def as_muscle(model: object, name: str = "muscle", *, piecewise: bool = False) -> Any:
    """The model of any form a function of myochain takes: one convention for the API.

    Parameters
    ----------
    model : Muscle, MuscleParameters or PiecewiseMuscle
        A :class:`Muscle` is returned as it is; :class:`~myochain.parameters.MuscleParameters`
        are built into one. A work-dependent
        :class:`~myochain.identification.PiecewiseMuscle` is returned as it is where the
        caller handles it (``piecewise=True``).
    name : str
        The caller's parameter name, for the error message.
    piecewise : bool
        Whether the caller accepts a piecewise muscle.

    Returns
    -------
    Muscle or PiecewiseMuscle

    Raises
    ------
    TypeError
        If ``model`` is of none of these types (or piecewise where it is not accepted).
    """
    if isinstance(model, Muscle):
        return model
    if isinstance(model, MuscleParameters):
        return Muscle(model)
    work_dependent = is_piecewise(model)
    if work_dependent and piecewise:
        return model
    expected = "a Muscle, MuscleParameters" + (" or PiecewiseMuscle" if piecewise else "")
    extra = (
        " (a PiecewiseMuscle is not accepted here: give one coefficient set)"
        if work_dependent
        else ""
    )
    raise ParameterTypeError(f"{name} must be {expected}, got {type(model).__name__}{extra}")

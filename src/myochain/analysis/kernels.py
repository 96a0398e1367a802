"""Convolution kernels of eqs. 8-9 from a modal decomposition of the clamped subsystem.

``P_p(t) = A2 x0'' + A1 x0' + A0 x0 + int_0^t sum_i B_i exp(s_i (t - tau)) x0(tau) dtau``
(eq. 8) and ``P_a(t) = sum_j int_0^t sum_i D_ij exp(s_i (t - tau)) P_j(tau) dtau`` (eq. 9),
where ``s_i`` are the eight poles of the clamped subsystem (masses 1..4, x0 prescribed).
With ``G1k`` the transfer from a force on mass k to x1 (the documentation's numerical notes, kernels of eqs. 8-9):
``A2 = -m0``, ``A1 = -L0``, ``A0 = L0^2/m1 - K0``, ``B_i`` are the residues of
``(L0 s + K0)^2 G11(s)`` and ``D_ij`` those of ``-(L0 s + K0) G1k(s)`` for the mass that
force j acts on, with its sign.

The residues come from left and right eigenvectors of the clamped state matrix, never from
transfer-function polynomials (which lose the digits of the poles clustered at -K/L).
Every kernel is checked against ``c expm(A t) b`` when the object is built; a kernel whose
modal form disagrees, or whose eigenvector matrix is ill-conditioned, is evaluated in
state space instead, with a :class:`KernelAccuracyWarning`.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from .._plotting import plot_doc
from .._validation import as_finite_array
from ..errors import MyochainWarning, ParameterError, ParameterTypeError, SignalNameError
from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters
from ..signals import ELEMENT_FORCES, INPUTS, NODAL_FORCES, UNBALANCED_INPUTS
from .clamped import ClampedMatrices

__all__ = [
    "ConvolutionKernels",
    "Kernel",
    "KernelAccuracyWarning",
    "KERNEL_FORCES",
    "PASSIVE_KERNEL",
    "UNBALANCED_FORCES",
    "check_times",
]

#: Name of the passive kernel of eq. 8 (its input is x0).
PASSIVE_KERNEL = "x0"
#: Forces with a kernel of eq. 9: the six element forces of eq. 6, P2 of the unbalanced
#: model (eq. 7, P21 = P22), P1 and P3 of the balanced model (eq. 5) and the nodal
#: forces f1..f4.
KERNEL_FORCES: tuple[str, ...] = (*ELEMENT_FORCES, "P1", "P2", "P3", *NODAL_FORCES)
#: The forces of the unbalanced model, in the order of eq. 9.
UNBALANCED_FORCES: tuple[str, ...] = UNBALANCED_INPUTS[1:]


class KernelAccuracyWarning(MyochainWarning):
    """A kernel's modal form failed its state-space check; it is evaluated in state space."""


def check_times(t: object, name: str = "t") -> np.ndarray:
    """Finite times in s as a float array (kernels vanish for negative times).

    Parameters
    ----------
    t : array_like
        Times in s.
    name : str
        Parameter name for error messages.

    Returns
    -------
    numpy.ndarray
        The times as floats.
    """
    return as_finite_array(t, name)


def _nodal_column(muscle_nodal_matrix: np.ndarray, name: str) -> np.ndarray:
    """Nodal forces ``f1..f4`` produced by a unit value of the named force (4-vector)."""
    if name in NODAL_FORCES:
        col = np.zeros(4)
        col[NODAL_FORCES.index(name)] = 1.0
        return col
    if name in ("P1", "P2", "P3"):
        a, b = INPUTS.index(f"{name}1"), INPUTS.index(f"{name}2")
        return muscle_nodal_matrix[:, a] + muscle_nodal_matrix[:, b]
    if name in ELEMENT_FORCES:
        return muscle_nodal_matrix[:, INPUTS.index(name)].copy()
    raise SignalNameError(
        f"no kernel for force {name!r}; expected {PASSIVE_KERNEL!r} or one of {list(KERNEL_FORCES)}"
    )


def _state_space_kernel(A: np.ndarray, b: np.ndarray, c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``c expm(A t) b`` for t >= 0 and 0 for t < 0 (any shape of t)."""
    tf = t.ravel()
    out = np.zeros(tf.size)
    pos = tf >= 0
    if pos.any():
        E = scipy.linalg.expm(A[None] * tf[pos, None, None])
        out[pos] = np.einsum("j,tjk,k->t", c, E, b)
    return out.reshape(t.shape)


@dataclass(frozen=True)
class Kernel:
    """One kernel ``k(t) = sum_i r_i exp(s_i t)`` (t >= 0, zero before), callable on t in s.

    Attributes
    ----------
    name : str
        ``"x0"`` for eq. 8 (unit N/(m s)), else the force of eq. 9 (unit 1/s).
    poles : numpy.ndarray of complex, shape (8,)
        ``s_i`` in 1/s.
    residues : numpy.ndarray of complex, shape (8,)
        ``B_i`` or ``D_ij``.
    method : {"modal", "state-space"}
        How ``k(t)`` is evaluated.
    check_error : float
        Sup-norm relative error of the modal form against ``c expm(A t) b`` on the check grid.
    realization : tuple of numpy.ndarray
        ``(A, b, c)`` with ``k(t) = c expm(A t) b``.
    """

    name: str
    poles: np.ndarray
    residues: np.ndarray
    method: str
    check_error: float
    realization: tuple[np.ndarray, np.ndarray, np.ndarray] = field(repr=False)

    def __call__(self, t: object) -> np.ndarray:
        """Kernel values at times ``t`` (s); zero for ``t < 0``."""
        tt = check_times(t)
        if self.method == "state-space":
            return _state_space_kernel(*self.realization, tt)
        tp = np.maximum(tt, 0.0)
        vals = np.exp(np.multiply.outer(tp, self.poles)) @ self.residues
        return np.where(tt >= 0, vals.real, 0.0)

    def state_space(self, t: object) -> np.ndarray:
        """``c expm(A t) b`` at times ``t`` (s), the reference the modal form is checked against."""
        return _state_space_kernel(*self.realization, check_times(t))


def _check_grid(n: int = 301) -> np.ndarray:
    """Times of the construction check: 0 and log-spaced from 1e-9 s to 1 s."""
    return np.concatenate([[0.0], np.logspace(-9, 0, n)])


def _cjson(z: Iterable[complex]) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in z]


class ConvolutionKernels:
    """The coefficients ``A0, A1, A2, s_i, B_i, D_ij`` of eqs. 8-9 for one muscle.

    Build with :meth:`from_muscle`.

    Attributes
    ----------
    poles : numpy.ndarray of complex, shape (8,)
        ``s_i`` in 1/s (eigenvalues of the clamped subsystem), fastest first.
    A : numpy.ndarray, shape (3,)
        ``[A0, A1, A2]``: N/m, N s/m, N s^2/m.
    B : numpy.ndarray of complex, shape (8,)
        Residues of the passive kernel of eq. 8, N/(m s).
    D : dict of str to numpy.ndarray of complex
        Residues of the kernel of each force of eq. 9 (:data:`KERNEL_FORCES`), 1/s.
    eigenvector_condition : float
        2-norm condition number of the (unit-column) right eigenvector matrix.
    matrices : ClampedMatrices
        The clamped subsystem the kernels come from.
    nodal_force_matrix : numpy.ndarray, shape (4, 7)
        Map from the seven inputs of eq. 6 to the nodal forces ``f1..f4``.
    """

    def __init__(
        self,
        matrices: ClampedMatrices,
        nodal_force_matrix: np.ndarray,
        *,
        rtol: float = 1e-9,
        cond_limit: float = 1e10,
    ) -> None:
        for name, value in (("rtol", rtol), ("cond_limit", cond_limit)):
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)
            ):
                raise ParameterTypeError(
                    f"{name} must be a real number, got {type(value).__name__}"
                )
        if not (np.isfinite(rtol) and rtol > 0):
            raise ParameterError(f"rtol must be finite and positive, got {rtol!r}")
        if not (np.isfinite(cond_limit) and cond_limit >= 1):
            raise ParameterError(f"cond_limit must be finite and >= 1, got {cond_limit!r}")
        self.matrices = cm = matrices
        self.nodal_force_matrix = np.array(nodal_force_matrix, dtype=float)
        self.nodal_force_matrix.setflags(write=False)
        self.rtol, self.cond_limit = float(rtol), float(cond_limit)
        w, vl, vr = scipy.linalg.eig(cm.A, left=True, right=True)
        order = np.lexsort((w.imag, w.real))
        w, vl, vr = w[order], vl[:, order], vr[:, order]
        self.eigenvector_condition = float(np.linalg.cond(vr))
        proj = vl.conj().T / np.einsum("ij,ij->j", vl.conj(), vr)[:, None]  # rows w_i^H/(w_i^H v_i)
        self.poles = w
        b0, c0, d0 = cm.x0_realization
        self.A = np.array([d0 - cm.K0, -cm.L0, -cm.m0])
        self._kernels: dict[str, Kernel] = {}
        tc = _check_grid()
        Et = scipy.linalg.expm(cm.A[None] * tc[:, None, None])
        expw = np.exp(np.multiply.outer(tc, w))
        specs = [(PASSIVE_KERNEL, b0, c0)]
        c_act = -cm.c_tendon
        for name in KERNEL_FORCES:
            specs.append((name, cm.B_nodal @ _nodal_column(nodal_force_matrix, name), c_act))
        bad = []
        for name, b, c in specs:
            res = (c @ vr) * (proj @ b)
            ref = np.einsum("j,tjk,k->t", c, Et, b)
            scale = np.max(np.abs(ref))
            err = float(np.max(np.abs((expw @ res).real - ref)) / scale) if scale > 0 else 0.0
            ok = err <= self.rtol and self.eigenvector_condition <= self.cond_limit
            if not ok:
                bad.append(f"{name} ({err:.2g})")
            for arr in (b, c, res):
                arr.setflags(write=False)
            self._kernels[name] = Kernel(
                name, w, res, "modal" if ok else "state-space", err, (cm.A, b, c)
            )
        w.setflags(write=False)
        self.A.setflags(write=False)
        self.B = self._kernels[PASSIVE_KERNEL].residues
        self.D = {n: self._kernels[n].residues for n in KERNEL_FORCES}
        if bad:
            warnings.warn(
                f"modal kernels failed the state-space check (rtol {self.rtol:g}; eigenvector "
                f"condition {self.eigenvector_condition:.3g}, limit {self.cond_limit:.3g}): "
                f"{', '.join(bad)}; these kernels are evaluated in state space",
                KernelAccuracyWarning,
                stacklevel=3,
            )

    @classmethod
    def from_muscle(
        cls,
        muscle: Muscle | MuscleParameters,
        *,
        rtol: float = 1e-9,
        cond_limit: float = 1e10,
    ) -> ConvolutionKernels:
        """Kernels of eqs. 8-9 for a muscle.

        Parameters
        ----------
        muscle : Muscle or MuscleParameters
            The model.
        rtol : float
            Largest accepted sup-norm relative error of a modal kernel against
            ``c expm(A t) b`` on ``t = 0`` and 301 log-spaced times from 1e-9 s to 1 s.
        cond_limit : float
            Largest accepted condition number of the eigenvector matrix.

        Warns
        -----
        KernelAccuracyWarning
            If a kernel fails the check; it is then evaluated in state space.
        """
        muscle = as_muscle(muscle)
        return cls(
            ClampedMatrices.from_muscle(muscle),
            muscle.nodal_force_matrix,
            rtol=rtol,
            cond_limit=cond_limit,
        )

    # -- access -------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """Kernel names: ``"x0"`` and :data:`KERNEL_FORCES`."""
        return tuple(self._kernels)

    def kernel(self, name: str) -> Kernel:
        """The callable kernel of ``"x0"`` (eq. 8) or of a force (eq. 9)."""
        if not isinstance(name, str) or name not in self._kernels:
            raise SignalNameError(
                f"no kernel for {name!r}; expected {PASSIVE_KERNEL!r} or one of "
                f"{list(KERNEL_FORCES)}"
            )
        return self._kernels[name]

    def __getitem__(self, name: str) -> Kernel:
        return self.kernel(name)

    def __call__(self, name: str, t: object) -> np.ndarray:
        """Values of kernel ``name`` at times ``t`` (s)."""
        return self.kernel(name)(t)

    @property
    def methods(self) -> dict[str, str]:
        """Evaluation method of each kernel (``"modal"`` or ``"state-space"``)."""
        return {n: k.method for n, k in self._kernels.items()}

    @property
    def check_errors(self) -> dict[str, float]:
        """Sup-norm relative error of each modal kernel against the state space."""
        return {n: k.check_error for n, k in self._kernels.items()}

    # -- output -------------------------------------------------------------------------
    def table(self, forces: Iterable[str] = UNBALANCED_FORCES) -> str:
        """Printable table: A0..A2, then s_i, B_i and D_ij for the chosen forces."""
        forces = list(forces)
        for f in forces:
            self.kernel(f)
        A0, A1, A2 = self.A
        lines = [
            "Convolution kernels of eqs. 8-9",
            f"A0 = {A0:.10g} N/m, A1 = {A1:.10g} N s/m, A2 = {A2:.10g} N s^2/m",
            f"eigenvector condition {self.eigenvector_condition:.3g}",
        ]

        def fmt(z: complex) -> str:
            return f"{z.real:.6e}" if z.imag == 0 else f"{z.real:.4e}{z.imag:+.4e}j"

        # Units: eq. 8 integrates B_i x0 (m) over time into N, eq. 9 integrates D_ij P_j
        # (N) into N.
        head = ["i", "s_i [1/s]", "B_i [N/(m s)]"] + [f"D_i,{f} [1/s]" for f in forces]
        rows = [head]
        for i, s in enumerate(self.poles):
            rows.append([str(i), fmt(s), fmt(self.B[i])] + [fmt(self.D[f][i]) for f in forces])
        widths = [max(len(r[k]) for r in rows) for k in range(len(head))]
        for r in rows:
            lines.append("  ".join(c.rjust(wd) for c, wd in zip(r, widths, strict=True)))
        methods = {m for m in self.methods.values()}
        lines.append(
            f"evaluation: {', '.join(sorted(methods))}; max check error "
            f"{max(self.check_errors.values()):.2g}"
        )
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()

    def __repr__(self) -> str:
        return f"<ConvolutionKernels: 8 poles from {self.poles.real.min():.3g} to {self.poles.real.max():.3g} 1/s>"

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dictionary; complex numbers as ``[re, im]``, SI units."""
        return {
            "s": _cjson(self.poles),
            "A": [float(a) for a in self.A],
            "B": _cjson(self.B),
            "D": {n: _cjson(d) for n, d in self.D.items()},
            "method": self.methods,
            "check_error": self.check_errors,
            "eigenvector_condition": self.eigenvector_condition,
            "units": {"s": "1/s", "A": ["N/m", "N s/m", "N s^2/m"], "B": "N/(m s)", "D": "1/s"},
        }

    def to_json(self, path: str | None = None) -> str:
        """The :meth:`to_dict` content as JSON text; also written atomically to ``path``."""
        text = json.dumps(self.to_dict(), indent=2)
        if path is not None:
            from ..io.atomic import atomic_write_text

            atomic_write_text(path, text + "\n")
        return text

    def to_pandas(self):  # noqa: ANN201 - pandas is imported lazily
        """Table with one row per pole: ``s``, ``B`` and one ``D_<force>`` column per force."""
        import pandas as pd

        data: dict[str, np.ndarray] = {"s": self.poles, "B": self.B}
        for n, d in self.D.items():
            data[f"D_{n}"] = d
        return pd.DataFrame(data)

    @plot_doc(panels="one", layout="shape (1, 1)")
    def plot(
        self,
        names: Iterable[str] = (PASSIVE_KERNEL, *UNBALANCED_FORCES),
        *,
        title: str | None = None,
        ax: Any = None,
        fig: Any = None,
    ):  # noqa: ANN201
        """Kernels against time (log axis from 1e-9 s), each scaled by its peak.

        Parameters
        ----------
        names : iterable of str
            Kernels to draw (``"x0"`` and forces).
        """
        from .plots import kernel_plot

        return kernel_plot(self, names, title=title, ax=ax, fig=fig)

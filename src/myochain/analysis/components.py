"""Passive and active components ``P_p`` and ``P_a`` of eqs. 8-9 from sampled signals.

Each convolution of eqs. 8-9 is the output of a linear system: the clamped subsystem
(masses 1..4) driven by x0 or by the nodal forces. It is discretised exactly for the hold
of the samples (:func:`myochain.discretization.discretize`) and run in O(N) by
:class:`myochain.recursion.BlockPropagator`; no kernel is sampled, since a pole at
-3.3e7 1/s is far beyond any sampling rate.

Both integrals start at ``t[0]`` with the clamped subsystem at rest (eqs. 8-9 have no
initial-condition terms): start the record at rest, with ``x0``, its derivatives and the
internal forces zero, or measure them from their rest values.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np

from .._validation import as_finite_array, check_choice, check_time_grid
from ..discretization import Hold, discretize
from ..errors import ParameterError, SignalNameError
from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters
from ..recursion import BlockPropagator
from ..signals import NODAL_FORCES
from ..simulation import collect_inputs
from .hermite import hermite_discretization
from .kernels import ConvolutionKernels

__all__ = ["passive_component", "active_component", "as_kernels"]


def as_kernels(muscle_or_kernels: object) -> ConvolutionKernels:
    """The kernels of a model (built once per :class:`~myochain.Muscle`) or the kernels given.

    Parameters
    ----------
    muscle_or_kernels : Muscle, MuscleParameters or ConvolutionKernels
        The model or its kernels.

    Returns
    -------
    ConvolutionKernels

    Raises
    ------
    TypeError
        If ``muscle_or_kernels`` is none of these.
    """
    if isinstance(muscle_or_kernels, ConvolutionKernels):
        return muscle_or_kernels
    try:
        muscle = as_muscle(muscle_or_kernels, "muscle_or_kernels")
    except TypeError:
        raise TypeError(
            "muscle_or_kernels must be a Muscle, MuscleParameters or ConvolutionKernels, got "
            f"{type(muscle_or_kernels).__name__}"
        ) from None
    cache = muscle.__dict__
    if "_convolution_kernels" not in cache:
        cache["_convolution_kernels"] = ConvolutionKernels.from_muscle(muscle)
    return cache["_convolution_kernels"]


def _propagator(
    kernels: ConvolutionKernels, which: str, B: np.ndarray, dt: float, hold: str
) -> BlockPropagator:
    cache = kernels.__dict__.setdefault("_propagators", {})
    key = (which, float(dt), hold)
    if key not in cache:
        cm = kernels.matrices
        A = cm.A
        if hold == "hermite":
            # Tendon force u = K0 x0 + L0 v0 on mass 1, cubic Hermite from u, u'.
            disc = hermite_discretization(A, cm.b_motion[:, 0] / cm.K0, dt, order=1)
        else:
            disc = discretize(A, B, dt, hold)
        cache[key] = BlockPropagator(disc)
    return cache[key]


def _samples(value: object, name: str, n: int) -> np.ndarray:
    arr = as_finite_array(value, name, ndim=1)
    if arr.shape != (n,):
        raise ParameterError(f"{name} must have {n} samples (one per t), got {arr.shape[0]}")
    return arr


def passive_component(
    muscle_or_kernels: Muscle | MuscleParameters | ConvolutionKernels,
    t: object,
    x0: object,
    v0: object,
    a0: object,
    *,
    hold: Literal["hermite", "foh", "zoh"] = "hermite",
) -> np.ndarray:
    """Passive component ``P_p`` of eq. 8 from the sampled motion of the insertion.

    ``P_p = A2 a0 + A1 v0 + A0 x0 + int_0^t k_x0(t - tau) x0(tau) dtau``: the terms in
    ``a0``, ``v0`` and ``x0`` are taken sample by sample; the convolution is the output of
    the clamped subsystem driven by the motion, exact for the hold of the samples. With
    the Hermite hold it is driven by the tendon force ``u = K0 x0 + L0 v0``, joined
    between samples by the cubic matching ``u`` and ``u' = K0 v0 + L0 a0`` at both ends,
    and the terms are regrouped as ``-m0 a0 - L0 v0 - K0 x0 + L0 v1 + K0 x1`` (the same
    sum, without cancelling ``A0 x0`` against the convolution). With ``"foh"``/``"zoh"``
    it is driven by ``x0`` alone, through the biproper part ``(L0 s + K0)^2 G11`` of
    DESIGN.md section 4.

    Parameters
    ----------
    muscle_or_kernels : Muscle, MuscleParameters or ConvolutionKernels
        The model or its kernels (:func:`as_kernels`).
    t : array_like, shape (N,)
        Uniform, increasing sample times in s.
    x0, v0, a0 : array_like, shape (N,)
        Displacement (m), velocity (m/s) and acceleration (m/s^2) of the insertion,
        e.g. from a kinematic smoother; ``v0`` and ``a0`` must be the derivatives of ``x0``.
    hold : {"hermite", "foh", "zoh"}
        How the motion is joined between samples. ``"hermite"`` (default): the tendon
        force ``K0 x0 + L0 v0`` is cubic between samples, matching its value and
        derivative at both ends. ``"foh"``/``"zoh"``: piecewise linear/constant ``x0`` (v0 and
        a0 then enter only through ``A1 v0 + A2 a0``); the kernel amplifies the
        interpolation error by up to ``L0^2/m1`` (8e8 N/m for the paper's values), so
        these are accurate only for very fine sampling.

    Returns
    -------
    numpy.ndarray, shape (N,)
        ``P_p`` in N.

    Raises
    ------
    ParameterError
        If a signal is not finite or has the wrong length.
    TimeGridError
        If ``t`` is not uniform and increasing.
    """
    kern = as_kernels(muscle_or_kernels)
    check_choice(hold, "hold", ("hermite", "foh", "zoh"))
    t, dt = check_time_grid(t)
    x0 = _samples(x0, "x0", t.size)
    v0 = _samples(v0, "v0", t.size)
    a0 = _samples(a0, "a0", t.size)
    cm = kern.matrices
    A0, A1, A2 = kern.A
    if hold == "hermite":
        # Same sum regrouped to avoid the cancellation of A0 x0 (A0 = L0^2/m1 - K0 is
        # 8e8 N/m for the paper) against the convolution: with q the clamped state driven
        # by u = K0 x0 + L0 v0, P_p = -m0 a0 - L0 v0 - K0 x0 + (L0 v1 + K0 x1) (eq. 6, line 1).
        prop = _propagator(kern, "x0", cm.b_motion[:, :1], dt, hold)
        W = np.vstack([cm.K0 * x0 + cm.L0 * v0, cm.K0 * v0 + cm.L0 * a0])
        y1 = prop.run(np.zeros(8), W, C=cm.c_tendon[None], D=np.zeros((1, 2)))[0]
        return A2 * a0 + A1 * v0 - cm.K0 * x0 + y1
    b, c, _ = cm.x0_realization
    prop = _propagator(kern, "x0", b[:, None], dt, hold)
    conv = prop.run(np.zeros(8), x0[None], C=c[None], D=np.zeros((1, 1)))[0]
    return A2 * a0 + A1 * v0 + A0 * x0 + conv  # eq. 8


def _nodal_forces(t: np.ndarray, forces: Mapping[str, object], nodal: np.ndarray) -> np.ndarray:
    """Nodal forces ``f1..f4`` (4 x N, N) from named element or nodal forces."""
    if not hasattr(forces, "keys"):
        raise TypeError(
            f"forces must be a mapping of force names to samples, got {type(forces).__name__}"
        )
    names = list(forces.keys())
    if not names:
        raise SignalNameError("forces must name at least one internal force")
    if any(n in NODAL_FORCES for n in names):
        if not all(n in NODAL_FORCES for n in names):
            raise SignalNameError(
                f"give either nodal forces {list(NODAL_FORCES)} or element forces, not both; got {names}"
            )
        F = np.zeros((4, t.size))
        for n in names:
            F[NODAL_FORCES.index(n)] = _samples(forces[n], f"forces[{n!r}]", t.size)
        return F
    if "P_ext" in names:
        raise SignalNameError(
            "P_ext is not an internal force; P_a depends on the internal forces only"
        )
    U = collect_inputs(t, forces)  # checks names, duplicates (P2 with P21), finiteness, length
    return nodal @ U


def active_component(
    muscle_or_kernels: Muscle | MuscleParameters | ConvolutionKernels,
    t: object,
    forces: Mapping[str, object],
    *,
    hold: Hold = "zoh",
) -> np.ndarray:
    """Active component ``P_a`` of eq. 9 from sampled internal forces.

    ``P_a = sum_j int_0^t k_j(t - tau) P_j(tau) dtau``; the sum is the output
    ``-(L0 v1 + K0 x1)`` of the clamped subsystem driven by the nodal forces, exact for
    the hold of the samples.

    Parameters
    ----------
    muscle_or_kernels : Muscle, MuscleParameters or ConvolutionKernels
        The model or its kernels (:func:`as_kernels`).
    t : array_like, shape (N,)
        Uniform, increasing sample times in s.
    forces : mapping of str to array_like
        Internal forces in N: element forces ``P11, P12, P21, P22, P31, P32`` or the
        reduced ``P1, P2, P3`` (both forces of a part; ``P2`` is the unbalanced model's),
        each N samples, a scalar or a callable of t; or the nodal forces ``f1..f4`` as N
        samples each (not mixed with element forces). Missing forces are zero.
    hold : {"zoh", "foh"}
        Zero-order (default, exact for steps on the grid, like :func:`myochain.simulation.simulate`)
        or first-order hold.

    Returns
    -------
    numpy.ndarray, shape (N,)
        ``P_a`` in N.

    Raises
    ------
    SignalNameError
        If a force name is unknown, set twice, or ``P_ext``.
    ParameterError
        If samples are not finite or have the wrong length.
    """
    kern = as_kernels(muscle_or_kernels)
    check_choice(hold, "hold", ("zoh", "foh"))
    t, dt = check_time_grid(t)
    F = _nodal_forces(t, forces, kern.nodal_force_matrix)
    prop = _propagator(kern, "nodal", kern.matrices.B_nodal, dt, hold)
    c = -kern.matrices.c_tendon
    return prop.run(np.zeros(8), F, C=c[None], D=np.zeros((1, 4)))[0]  # eq. 9

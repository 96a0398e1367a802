"""Exact discretisation for a Hermite hold of a signal sampled with its derivatives.

When a signal is sampled with its first ``r`` derivatives, the polynomial of degree
``2 r + 1`` matching them at both ends of each interval is the natural hold: it is C^r
across samples and its error for a smooth signal is O(dt^(2r+2)). A linear system driven
by the signal is then exactly ``xi[k+1] = Ad xi[k] + G0 w[k] + G1 w[k+1]`` with
``w = (u, u', .., u^(r))``, the two-point form of a first-order hold, so that
:class:`myochain.recursion.BlockPropagator` runs it unchanged.
"""

from __future__ import annotations

from math import factorial

import numpy as np
import scipy.linalg

from ..discretization import Discretization
from ..errors import ParameterError

__all__ = ["hermite_discretization", "hermite_matrix"]


def hermite_matrix(order: int) -> np.ndarray:
    """Map from end values ``[u(0), .., u^(r)(0), u(1), .., u^(r)(1)]`` to coefficients.

    Parameters
    ----------
    order : int
        Number ``r`` of derivatives matched at each end.

    Returns
    -------
    numpy.ndarray, shape (2r + 2, 2r + 2)
        Coefficients ``c_j`` of ``p(s) = sum_j c_j s^j`` on ``s`` in [0, 1].
    """
    q = 2 * order + 2
    V = np.zeros((q, q))
    for d in range(order + 1):
        V[d, d] = factorial(d)  # p^(d)(0)
        for j in range(d, q):  # p^(d)(1)
            V[order + 1 + d, j] = factorial(j) / factorial(j - d)
    return np.linalg.inv(V)


def hermite_discretization(
    A: np.ndarray, b: np.ndarray, dt: float, order: int = 1
) -> Discretization:
    """Discretise ``xi' = A xi + b u(t)`` exactly for the Hermite hold of ``u``.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        State matrix in 1/s.
    b : numpy.ndarray, shape (n,)
        Input column of ``u``.
    dt : float
        Sampling interval in s.
    order : int
        Number ``r`` of derivatives sampled with ``u`` (1: cubic hold from ``u, u'``).

    Returns
    -------
    Discretization
        In two-point form (``hold="foh"``): ``Bd0`` and ``Bd1`` (n x (r+1)) act on
        ``w[k] = (u, u', .., u^(r))[k]`` and ``w[k+1]``.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt must be finite and positive (s), got {dt!r}")
    n = A.shape[0]
    q = 2 * order + 2
    # expm of [[A dt, b dt, 0..], [0, chain of integrators]]: block (0, j+1) holds
    # int_0^1 expm(A dt (1 - s)) b dt s^j / j! ds.
    M = np.zeros((n + q, n + q))
    M[:n, :n] = A * dt
    M[:n, n] = b * dt
    for j in range(q - 1):
        M[n + j, n + j + 1] = 1.0
    E = scipy.linalg.expm(M)
    G = E[:n, n:] * np.array([factorial(j) for j in range(q)])  # int expm(..) b s^j ds
    H = G @ hermite_matrix(order)  # acts on [u_a, dt u'_a, .., u_b, dt u'_b, ..]
    scale = dt ** np.arange(order + 1)
    Bd0 = H[:, : order + 1] * scale
    Bd1 = H[:, order + 1 :] * scale
    return Discretization(float(dt), "foh", E[:n, :n].copy(), Bd0, Bd1)

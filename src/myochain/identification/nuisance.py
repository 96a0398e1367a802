"""Nuisance terms of the marker model, projected out by linear least squares.

For fixed K, L and hold, the markers are linear in everything else a recording adds:

* one **offset** per marker (its unknown zero), always;
* one **linear drift** per marker (``drift="linear"``), slope in m/s;
* the **initial state**: ``"rest"`` (zero state at the first sample, the load applied
  from then on), ``"equilibrium"`` (at rest under the first load sample, long after a
  step), both fixed, or ``"free"``: any ``x(0), v(0)``, ten coefficients of the free
  responses ``C Ad^k`` (a recording that starts during a transient).

The fit minimises over K, L the residual left after the best nuisance coefficients
(variable projection, Golub & Pereyra 1973): for each marker the offset and drift are
solved in closed form, and the free initial state, shared by the markers, from the
Schur complement of the normal equations. The free responses of a stiff muscle are
nearly collinear (modes that vanish within one sample, slow modes with close time
constants), so that part is solved by a truncated eigendecomposition of its scaled
normal matrix; the number of directions kept is its count in the information criteria.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = ["Nuisance", "Projection", "Projector", "project", "NUISANCE_CHOICES"]

InitialState = Literal["rest", "equilibrium", "free"]
Drift = Literal["none", "linear"]

#: The choices of each nuisance term.
NUISANCE_CHOICES = {
    "initial_state": ("rest", "equilibrium", "free"),
    "drift": ("none", "linear"),
}
#: Eigenvalues of the scaled normal matrix of the free initial state below this fraction
#: of the largest are dropped (singular values below 1e-6 of the largest).
_RCOND = 1e-12


@dataclass(frozen=True)
class Nuisance:
    """Which nuisance terms the marker model includes.

    Attributes
    ----------
    initial_state : {"rest", "equilibrium", "free"}
        Initial state of the muscle (see the module docstring).
    drift : {"none", "linear"}
        Marker drift model (offsets are always included).
    """

    initial_state: InitialState = "free"
    drift: Drift = "linear"

    @property
    def label(self) -> str:
        """Short description, e.g. ``"free initial state, linear drift"``."""
        drift = "no drift" if self.drift == "none" else "linear drift"
        return f"{self.initial_state} initial state, {drift}"


@dataclass
class Projection:
    """Residual of the weighted markers after the nuisance terms.

    Attributes
    ----------
    residual : numpy.ndarray, shape (5, n)
        Weighted residual (measured - model) / sigma, zero where a sample is missing.
    n_params : int
        Nuisance coefficients fitted (offsets, drifts, kept free-state directions).
    offsets : numpy.ndarray, shape (5,)
        Offsets in m.
    drift : numpy.ndarray, shape (5,)
        Drift slopes in m/s (zero without drift).
    x0 : numpy.ndarray or None
        Estimated free initial state (m, m/s), if fitted.
    projector : Projector
        The projection, to apply to other vectors (Jacobian columns).
    """

    residual: np.ndarray
    n_params: int
    offsets: np.ndarray
    drift: np.ndarray
    x0: np.ndarray | None
    projector: Projector


class Projector:
    """Orthogonal projection of weighted marker arrays off the nuisance regressors.

    Parameters
    ----------
    mask : numpy.ndarray of bool, shape (5, n)
        Observed samples.
    sigma : numpy.ndarray, shape (5,)
        Noise level of each marker, m (the weights).
    t : numpy.ndarray, shape (n,)
        Sample times, s.
    drift : bool
        Include a linear drift per marker.
    free : numpy.ndarray, shape (n_f, 5, s), optional
        Free responses of ``s`` unit initial states over the first ``n_f`` samples (m per
        unit state); zero beyond.
    """

    def __init__(
        self,
        mask: np.ndarray,
        sigma: np.ndarray,
        t: np.ndarray,
        drift: bool,
        free: np.ndarray | None = None,
    ) -> None:
        self.mask = mask
        self.w = mask / sigma[:, None]
        self.tc = 0.5 * (t[0] + t[-1])
        self.half = max(0.5 * (t[-1] - t[0]), np.finfo(float).tiny)
        self.drift = drift
        T = np.empty((mask.shape[0], 2 if drift else 1, mask.shape[1]))  # weighted regressors
        T[:, 0] = self.w
        if drift:
            np.multiply(self.w, (t - self.tc) / self.half, out=T[:, 1])
        self.T = T
        self.TtT = np.matmul(T, T.transpose(0, 2, 1))  # (5, p, p)
        self.n_params = int(np.sum(np.any(mask, axis=1))) * T.shape[1]
        self.F = None
        if free is not None and free.shape[2]:
            nf = free.shape[0]
            F = free.transpose(1, 0, 2) * self.w[:, :nf, None]  # (5, nf, s) weighted
            TtF = np.matmul(T[:, :, :nf], F)  # (5, p, s)
            self.CF = _solve_small(self.TtT, TtF)  # (5, p, s)
            G = np.sum(
                np.matmul(F.transpose(0, 2, 1), F) - np.matmul(TtF.transpose(0, 2, 1), self.CF),
                axis=0,
            )
            self.solve, rank = _truncated_solver(G)
            self.F = F
            self.n_params += rank

    def apply(
        self, R: np.ndarray, *, weighted: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Project ``R`` (m, or weighted if ``weighted``): residual, coefficients, free state.

        Returns
        -------
        residual : numpy.ndarray, shape (5, n)
            Weighted projected array (zero where not observed).
        coef : numpy.ndarray, shape (5, p)
            Offset (and drift per half-span) coefficients, m.
        x0 : numpy.ndarray or None
            Coefficients of the free initial state.
        """
        r = np.where(self.mask, R, 0.0)
        if not weighted:
            r = r * self.w
        T = self.T
        coef = _solve_small(self.TtT, np.matmul(T, r[:, :, None])[..., 0])  # (5, p)
        r -= np.matmul(coef[:, None, :], T)[:, 0]
        x0 = None
        if self.F is not None:
            F = self.F
            nf = F.shape[1]
            b = np.matmul(F.transpose(0, 2, 1), r[:, :nf, None])[..., 0].sum(axis=0)
            x0 = self.solve(b)
            r[:, :nf] -= F @ x0
            cb = self.CF @ x0  # (5, p)
            r += np.matmul(cb[:, None, :], T)[:, 0]
            coef = coef - cb
        return np.where(self.mask, r, 0.0), coef, x0

    def projection(self, R: np.ndarray) -> Projection:
        """The :class:`Projection` of a raw residual ``R`` (measured - model, m)."""
        r, coef, x0 = self.apply(R)
        drift = self.drift
        offsets = coef[:, 0] - (coef[:, 1] * self.tc / self.half if drift else 0.0)
        slope = coef[:, 1] / self.half if drift else np.zeros(coef.shape[0])
        return Projection(r, self.n_params, offsets, slope, x0, self)


def project(
    R: np.ndarray,
    mask: np.ndarray,
    sigma: np.ndarray,
    t: np.ndarray,
    drift: bool,
    free: np.ndarray | None = None,
) -> Projection:
    """Project the offsets, drifts and (optionally) a free initial state out of ``R``.

    Parameters
    ----------
    R : numpy.ndarray, shape (5, n)
        Raw residual, measured minus model, m (any value where ``mask`` is False).
    mask, sigma, t, drift, free : see :class:`Projector`
        The observed samples, the marker noise in m (the weights), the sample times in s,
        whether a linear drift is included, and the free responses.

    Returns
    -------
    Projection
        ``Projector(mask, sigma, t, drift, free).projection(R)``.
    """
    return Projector(mask, sigma, t, drift, free).projection(R)


def _solve_small(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve the batched small systems ``M[j] x = b[j]`` (``b`` of shape (5, p) or (5, p, s))."""
    if b.ndim == 2:
        return np.linalg.solve(M, b[..., None])[..., 0]
    return np.linalg.solve(M, b)


def _truncated_solver(G: np.ndarray):  # noqa: ANN202
    """Minimum-norm solver of ``G x = b`` over the well-determined directions of ``G``,
    and their number."""
    d = np.sqrt(np.maximum(np.diag(G), 0.0))
    ok = d > 0
    if not ok.any():
        return (lambda b: np.zeros(b.shape)), 0
    Gs = G[np.ix_(ok, ok)] / np.outer(d[ok], d[ok])
    lam, V = np.linalg.eigh(Gs)
    keep = lam > _RCOND * lam.max()
    W = V[:, keep] / lam[keep]
    Vk = V[:, keep]
    dk = d[ok]

    def solve(b: np.ndarray) -> np.ndarray:
        x = np.zeros(b.shape)
        x[ok] = (W @ (Vk.T @ (b[ok] / dk))) / dk
        return x

    return solve, int(keep.sum())

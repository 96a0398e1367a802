"""The linear-Gaussian state-space model handed to the estimation core.

``x[k+1] = F x[k] + G u[k] + w[k]``, ``w ~ N(0, Q)``; ``y[k] = H x[k] + v[k]``,
``v ~ N(0, R)``, with known inputs ``u`` and measurements ``y`` (NaN = missing). The
optional ``scale`` gives each state a characteristic size (``x = scale * x_b``): the core
solves its equations in the balanced coordinates ``x_b``, where an integrator chain
sampled at 1 kHz has covariance entries of one order instead of twelve.

:func:`van_loan` discretises a continuous model driven by white noise exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..errors import ParameterError

__all__ = ["LinearGaussianModel", "van_loan"]


def _matrix(value: object, name: str, shape: tuple[int, int]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ParameterError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite")
    return arr


@dataclass(frozen=True)
class LinearGaussianModel:
    """Discrete-time linear-Gaussian model of one sampling interval.

    Parameters
    ----------
    F : array_like, shape (n, n)
        State transition.
    H : array_like, shape (p, n)
        Measurement matrix.
    Q : array_like, shape (n, n)
        Process-noise covariance over one interval (units of the states squared).
    R : array_like, shape (p, p)
        Measurement-noise covariance (units of the measurements squared).
    G : array_like, shape (n, m), optional
        Input matrix of the known inputs ``u`` (none when omitted).
    scale : array_like, shape (n,), optional
        Characteristic size of each state (positive, in the state's unit); the core works
        in the balanced coordinates ``x / scale``. Ones when omitted.
    """

    F: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    G: np.ndarray | None = None
    scale: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        F = np.asarray(self.F, dtype=float)
        if F.ndim != 2 or F.shape[0] != F.shape[1]:
            raise ParameterError(f"F must be a square matrix (n, n), got shape {F.shape}")
        n = F.shape[0]
        H = np.asarray(self.H, dtype=float)
        if H.ndim != 2 or H.shape[1] != n:
            raise ParameterError(f"H must have shape (p, {n}), got {H.shape}")
        p = H.shape[0]
        object.__setattr__(self, "F", _matrix(F, "F", (n, n)))
        object.__setattr__(self, "H", _matrix(H, "H", (p, n)))
        object.__setattr__(self, "Q", _matrix(self.Q, "Q", (n, n)))
        object.__setattr__(self, "R", _matrix(self.R, "R", (p, p)))
        if self.G is not None:
            G = np.asarray(self.G, dtype=float)
            if G.ndim != 2 or G.shape[0] != n:
                raise ParameterError(f"G must have shape ({n}, m), got {G.shape}")
            object.__setattr__(self, "G", _matrix(G, "G", G.shape))
        if self.scale is not None:
            s = _matrix(np.reshape(self.scale, (1, -1)), "scale", (1, n))[0]
            if np.any(s <= 0):
                raise ParameterError(f"scale must be positive, got {s.tolist()}")
            object.__setattr__(self, "scale", s)

    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return int(self.F.shape[0])

    @property
    def n_outputs(self) -> int:
        """Number of measurement rows ``p``."""
        return int(self.H.shape[0])

    @property
    def n_inputs(self) -> int:
        """Number of known inputs ``m`` (0 without ``G``)."""
        return 0 if self.G is None else int(self.G.shape[1])

    def balanced(self) -> LinearGaussianModel:
        """The same model in the balanced coordinates ``x / scale`` (``scale`` None).

        Returns
        -------
        LinearGaussianModel
        """
        if self.scale is None:
            return self
        s = self.scale
        return LinearGaussianModel(
            self.F * (1.0 / s)[:, None] * s[None, :],
            self.H * s[None, :],
            self.Q / np.outer(s, s),
            self.R,
            None if self.G is None else self.G / s[:, None],
        )

    def with_noise(self, Q: object = None, R: object = None) -> LinearGaussianModel:
        """A copy with another process and/or measurement covariance.

        Parameters
        ----------
        Q, R : array_like, optional
            New covariances (unchanged when omitted).

        Returns
        -------
        LinearGaussianModel
        """
        return LinearGaussianModel(
            self.F,
            self.H,
            self.Q if Q is None else Q,
            self.R if R is None else R,
            self.G,
            self.scale,
        )


def van_loan(
    A: np.ndarray,
    L: np.ndarray,
    Qc: np.ndarray,
    dt: float,
    scale: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact transition and process covariance of ``xd = A x + L w``, ``w`` white.

    ``F = expm(A dt)`` and ``Q = integral_0^dt expm(A s) L Qc L' expm(A' s) ds`` from one
    matrix exponential (Van Loan 1978): ``expm([[-A, L Qc L'], [0, A']] dt)`` holds
    ``F'`` in its lower right block and ``F^-1 Q`` in its upper right one. That block is
    linear in ``L Qc L'``, which is therefore normalised to O(1) first (left tiny, the
    scaling and squaring of ``expm`` costs its digits: the position variance of the
    white-snap chain at 1 kHz came out 0.25 % wrong), and the exponential is taken in the
    coordinates ``x / scale`` so that entries of very different size keep theirs.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        State matrix in 1/s.
    L : numpy.ndarray, shape (n, r)
        Noise input matrix.
    Qc : numpy.ndarray, shape (r, r)
        Power spectral density of ``w`` (unit of ``w`` squared times s).
    dt : float
        Sampling interval in s, positive.
    scale : numpy.ndarray, shape (n,), optional
        Characteristic size of each state (ones by default).

    Returns
    -------
    F : numpy.ndarray, shape (n, n)
    Q : numpy.ndarray, shape (n, n)
        Symmetric.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt must be finite and positive (s), got {dt!r}")
    A = np.asarray(A, dtype=float)
    L = np.asarray(L, dtype=float)
    n = A.shape[0]
    s = np.ones(n) if scale is None else np.asarray(scale, dtype=float)
    A = A / s[:, None] * s[None, :]
    L = L / s[:, None]
    W = (L @ np.asarray(Qc, dtype=float) @ L.T) * dt
    c = float(np.abs(W).max()) or 1.0  # the block enters linearly: exponentiate it at O(1)
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A * dt
    M[:n, n:] = W / c
    M[n:, n:] = A.T * dt
    E = scipy.linalg.expm(M)
    F = E[n:, n:].T.copy()
    Q = c * (F @ E[:n, n:])
    Q = 0.5 * (Q + Q.T) * np.outer(s, s)
    return F * s[:, None] / s[None, :], Q

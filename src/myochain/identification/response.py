"""Exact marker response of the muscle for one parameter set, by impulse response and FFT.

The output-error fit evaluates the model hundreds of times on the same input record, so
it computes each response as a convolution: the exact discrete impulse response of the
markers (zero- or first-order hold, :func:`myochain.discretization.discretize`) is

* ``g[0] = D + C Bd1``, ``g[j] = C Ad^(j-1) Bd0 + C Ad^j Bd1`` (``j >= 1``)

and the response to the sampled inputs ``U`` from the state ``Bd1 u[0]`` is
``y[k] = sum_j g[j] u[k - j]`` (a product of spectra, :mod:`scipy.fft`). The exact
response from any initial state ``x_init`` adds the free response
``C Ad^k (x_init - Bd1 u[0])``. Both need the powers ``C Ad^k`` only while they matter:
the slowest mode of the muscle has decayed below ``e^-37`` (1e-16) after ``n_f`` samples,
and the block products ``C Ad^k = [C (Ad^B)^b] Ad^j`` (``k = bB + j``, ``B ~ sqrt(n_f)``)
cost about ``2 sqrt(n_f)`` small matrix products. No eigenvector of ``Ad`` is used (they
are singular for this stiff model, the documentation's numerical notes); only products of
powers of ``Ad``, as in the plain recursion.

A response costs a few FFTs of the record's length, about ten times less than a run of
the block recursion (:class:`myochain.recursion.BlockPropagator`) for a 10^4-sample
record, and the exact agreement of the two is tested.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft

from ..discretization import Discretization, discretize
from ..model import Muscle

__all__ = [
    "InputRecord",
    "MarkerResponse",
    "marker_response",
    "free_response_powers",
    "static_state",
]

#: The slowest mode has decayed by e^-_DECAY when the impulse response is cut.
_DECAY = 37.0
#: Relative size of the last block of powers below which the cut is accepted.
_CUT_TOL = 1e-15


@dataclass
class InputRecord:
    """Sampled inputs of a record with their spectra cached.

    Attributes
    ----------
    U : numpy.ndarray, shape (m, N)
        Input samples (N): ``P_ext`` and any internal force acting.
    T : numpy.ndarray, shape (7, m)
        How the rows of ``U`` map onto the model's inputs ``P_ext, P11..P32`` (``u = T U``;
        one row may drive several equal inputs).
    dt : float
        Sampling interval, s.
    """

    U: np.ndarray
    T: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        self._spectra: dict[int, np.ndarray] = {}

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.U.shape[1])

    def spectrum(self, nfft: int) -> np.ndarray:
        """``rfft`` of the inputs zero-padded to ``nfft`` samples (cached), (m, nfft//2+1)."""
        if nfft not in self._spectra:
            self._spectra[nfft] = scipy.fft.rfft(self.U, nfft, axis=1)
        return self._spectra[nfft]


def free_response_powers(Ad: np.ndarray, C: np.ndarray, V: np.ndarray, n: int) -> np.ndarray:
    """``C Ad^k V`` for ``k = 0..n-1`` by block products, shape (n, p, q).

    Parameters
    ----------
    Ad : numpy.ndarray, shape (s, s)
        Discrete state matrix.
    C : numpy.ndarray, shape (p, s)
        Output matrix.
    V : numpy.ndarray, shape (s, q)
        Initial states (columns).
    n : int
        Number of samples.

    Returns
    -------
    numpy.ndarray, shape (n, p, q)
        The free responses of the initial states ``V``.
    """
    s, q = V.shape
    p = C.shape[0]
    B = max(1, int(np.ceil(np.sqrt(n))))
    nb = -(-n // B)
    P = np.empty((B, s, q))  # Ad^j V
    P[0] = V
    for j in range(1, B):
        np.matmul(Ad, P[j - 1], out=P[j])
    AB = np.linalg.matrix_power(Ad, B)
    G = np.empty((nb, p, s))  # C (Ad^B)^b
    G[0] = C
    for b in range(1, nb):
        np.matmul(G[b - 1], AB, out=G[b])
    # out[b, j] = G[b] @ P[j]
    out = np.matmul(G, P.transpose(1, 0, 2).reshape(s, B * q))  # (nb, p, B q)
    out = out.reshape(nb, p, B, q).transpose(0, 2, 1, 3).reshape(nb * B, p, q)
    return out[:n]


def _slow_rate(A: np.ndarray) -> float:
    """Decay rate of the slowest mode, 1/s (positive)."""
    lam = np.linalg.eigvals(A)
    return float(-np.max(lam.real))


@dataclass
class MarkerResponse:
    """Responses of the five markers for one parameter set on one input record.

    Attributes
    ----------
    forced : numpy.ndarray, shape (5, N)
        Exact response from rest (zero state at the first sample), m.
    initial : numpy.ndarray, shape (n_f, 5, q)
        Free responses ``C Ad^k x`` of the requested initial states ``x`` for ``k < n_f``
        (below 1e-16 of their start beyond), m.
    free : numpy.ndarray or None, shape (n_f, 5, 10)
        ``C Ad^k`` for ``k < n_f``, the free responses of the ten unit initial states, if
        requested.
    disc : Discretization
        The discretisation used.
    """

    forced: np.ndarray
    initial: np.ndarray
    free: np.ndarray | None
    disc: Discretization

    @property
    def n_free(self) -> int:
        """Samples over which free responses are non-negligible."""
        return int(self.initial.shape[0])


def marker_response(
    muscle: Muscle,
    record: InputRecord,
    hold: str,
    *,
    initial_states: np.ndarray | None = None,
    free: bool = False,
    outputs: slice = slice(0, 5),
) -> MarkerResponse:
    """Exact marker responses of ``muscle`` to ``record`` for the given hold.

    Parameters
    ----------
    muscle : Muscle
        The model.
    record : InputRecord
        The inputs (N) and the model inputs they drive.
    hold : {"zoh", "foh"}
        Inter-sample behaviour of the inputs.
    initial_states : numpy.ndarray, shape (10, q), optional
        Initial states (m, m/s) whose free responses are wanted.
    free : bool
        Also return the free responses of the ten unit initial states.
    outputs : slice
        Rows of the model's outputs (the positions ``x0..x4`` by default).

    Returns
    -------
    MarkerResponse
    """
    Tm = record.T
    A = muscle.A
    C = muscle.C[outputs]
    D = muscle.D[outputs] @ Tm
    dt = record.dt
    N = record.n
    disc = discretize(A, muscle.B @ Tm, dt, hold)
    s = disc.Ad.shape[0]
    m = Tm.shape[1]
    foh = hold == "foh"
    X0 = np.zeros((s, 0)) if initial_states is None else np.asarray(initial_states, float)
    q = X0.shape[1]
    # columns: Bd0 (m), Bd1 (m, foh), Bd1 u[0] (foh), initial states (q), unit states (free)
    parts = [disc.Bd0]
    if foh:
        parts += [disc.Bd1, (disc.Bd1 @ record.U[:, 0])[:, None]]
    parts.append(X0)
    if free:
        parts.append(np.eye(s))
    V = np.concatenate(parts, axis=1)
    rate = _slow_rate(A)
    n_f = N if rate <= 0 else min(N, int(np.ceil(_DECAY / (rate * dt))) + 2)
    while True:
        Phi = free_response_powers(disc.Ad, C, V, n_f + 1)
        if n_f >= N:
            break
        scale = np.max(np.abs(Phi[0]), axis=0)
        tail = np.max(np.abs(Phi[-1]), axis=0)
        if np.all(tail <= _CUT_TOL * np.where(scale > 0, scale, 1.0)):
            break
        n_f = min(N, 2 * n_f)
    g = np.empty((n_f, C.shape[0], m))
    g[0] = D
    g[1:] = Phi[: n_f - 1, :, :m]  # C Ad^(j-1) Bd0
    c = m
    if foh:
        g[0] += Phi[0, :, m : 2 * m]  # C Ad^j Bd1
        g[1:] += Phi[1:n_f, :, m : 2 * m]
        c = 2 * m + 1
    forced = _convolve(g, record, n_f)  # response from the state Bd1 u[0]
    if foh:  # from rest: remove the free response of Bd1 u[0]
        forced[:, :n_f] -= Phi[:n_f, :, 2 * m].T
    initial = Phi[:n_f, :, c : c + q]
    basis = Phi[:n_f, :, c + q :] if free else None
    return MarkerResponse(forced, initial, basis, disc)


def _convolve(g: np.ndarray, record: InputRecord, n_f: int) -> np.ndarray:
    """``y[k] = sum_j g[j] u[k - j]`` over the record, (p, N).

    By superposition of step responses where the input changes at few samples (a
    stepwise load: about ``n_changes * n_f`` operations), else by FFT.
    """
    U = record.U
    m, N = U.shape
    p = g.shape[1]
    dU = np.diff(U, axis=1)
    changes = [np.flatnonzero(dU[i]) + 1 for i in range(m)]
    n_changes = sum(c.size for c in changes) + m
    nfft = scipy.fft.next_fast_len(N + n_f - 1, real=True)
    if n_changes * n_f > 4.0 * nfft * np.log2(nfft):
        Gf = scipy.fft.rfft(g, nfft, axis=0)  # (nf, p, m)
        Uf = record.spectrum(nfft)  # (m, nf)
        Yf = Gf[:, :, 0].T * Uf[0] if m == 1 else np.einsum("fpm,mf->pf", Gf, Uf)
        return scipy.fft.irfft(Yf, nfft, axis=1)[:, :N]
    step = np.cumsum(g, axis=0)  # (n_f, p, m): responses to unit steps at sample 0
    y = np.zeros((p, N))
    level = np.zeros((p, N + 1))  # settled part of the step responses, accumulated
    for i in range(m):
        s = np.ascontiguousarray(step[:, :, i].T)  # (p, n_f)
        final = s[:, -1]
        for k, c in zip(
            np.concatenate([[0], changes[i]]),
            np.concatenate([[U[i, 0]], dU[i, changes[i] - 1]]),
            strict=True,
        ):
            n = min(n_f, N - k)
            y[:, k : k + n] += c * s[:, :n]
            if k + n_f < N:
                level[:, k + n_f] += c * final
    y += np.cumsum(level[:, :N], axis=1)
    return y


def static_state(muscle: Muscle, T: np.ndarray) -> np.ndarray:
    """Equilibrium state per unit of each input row, shape (10, m).

    Parameters
    ----------
    muscle : Muscle
        The model.
    T : numpy.ndarray, shape (7, m)
        Map of the input rows onto ``P_ext, P11..P32``.

    Returns
    -------
    numpy.ndarray, shape (10, m)
        Positions (m/N) and zero velocities of the equilibrium per newton of each input.
    """
    n = muscle.stiffness_matrix.shape[0]
    pos = np.linalg.solve(muscle.stiffness_matrix, muscle.force_matrix @ T)
    return np.concatenate([pos, np.zeros((n, T.shape[1]))])

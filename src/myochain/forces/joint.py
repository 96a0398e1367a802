"""Joint input-state estimation: the muscle augmented with its nodal forces (the documentation's numerical notes, estimation from noisy markers).

The four nodal forces ``f = T theta`` are held constant over each sample interval (zero-
order hold, as in :func:`myochain.simulation.simulate`) and follow a random walk between samples,
``theta[k+1] = theta[k] + w[k]``, ``w ~ N(0, diag(q) dt)``, with one intensity ``q_i``
(N^2/s) per component, found by maximum likelihood. Marker noise is white with one
standard deviation ``sigma`` (m), concentrated out of the likelihood.

Two choices make the estimator follow the step-shaped forces of real activations:

* Basis (``basis="element"``, default). ``theta = (P1, P2, P3, r)``: the three balanced
  element forces of eq. 5 plus the imbalance ``r = f1 + f2 + f3 + f4``, with ``f = E p +
  r/4``. ``T`` is invertible, so every nodal force history is representable; only the
  prior changes: each element drives the two masses it joins, and the likelihood decides
  how much the imbalance may move (on balanced data its intensity collapses and the
  estimator uses the balance of section 5). ``basis="nodal"`` uses ``theta = f``.
* Jumps (``jumps=True``, default). A random walk with one intensity must trade the
  noise of the flat parts against the lag at steps. Steps are detected by the generalised
  likelihood ratio of Willsky & Jones (1976): the innovation signature of a unit step in
  each force component is computed from the steady-state filter, matched against the
  innovations by FFT correlation (O(N log N)), and every local maximum above the chi^2(4)
  threshold (Bonferroni over the samples) is taken as a step whose size is estimated by
  least squares. The steps then enter the filter as known inputs, and the intensities are
  fitted again by maximum likelihood, so the random walk only has to carry what is not a
  step. Detection and fit are repeated once.

Filter and smoother are those of :mod:`myochain.estimation`: steady-state gains in O(N)
on the block recursion, and the exact time-varying recursion only in short windows at
gaps (a missing marker sample, NaN), so that records with gaps cost about what records
without them cost, step detection included. The detector reads the filter's whitened
innovations (the missing rows count as zero) with the signatures of the steady filter;
inside the windows after a gap, where the filter's gain still differs from the steady one,
this is an approximation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.fft
import scipy.optimize
import scipy.stats

from .._validation import as_finite_array, check_choice, check_time_grid
from ..discretization import discretize
from ..errors import IdentificationError, ParameterError
from ..estimation import (
    LinearGaussianModel,
    StateEstimate,
    SteadyState,
    kalman_filter,
    perturbation_response,
    smooth,
    steady_state,
)
from ..model import Muscle
from ..signals import NODAL_FORCES
from .nodal import BALANCED_MAP

__all__ = [
    "Basis",
    "BASIS_NAMES",
    "basis_matrix",
    "AugmentedModel",
    "augmented_model",
    "JointEstimate",
    "JointOptions",
    "joint_estimate",
    "detect_jumps",
]

Basis = Literal["element", "nodal"]

#: Names of the random-walk components ``theta`` for each basis.
BASIS_NAMES: dict[str, tuple[str, ...]] = {
    "element": ("P1", "P2", "P3", "imbalance"),
    "nodal": NODAL_FORCES,
}


_N_MUSCLE = 10
_N_F = 4
#: Longest step signature used by the detector, samples (bounds its cost per step).
_MAX_SIGNATURE = 2000


def basis_matrix(basis: Basis) -> np.ndarray:
    """Matrix from the random-walk components to the nodal forces.

    Parameters
    ----------
    basis : {"element", "nodal"}
        The basis.

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        ``T`` with ``f = T theta``.
    """
    check_choice(basis, "basis", tuple(BASIS_NAMES))
    if basis == "nodal":
        return np.eye(_N_F)
    return np.hstack([BALANCED_MAP, np.full((_N_F, 1), 0.25)])


@dataclass(frozen=True)
class AugmentedModel:
    """Exact ZOH discretisation of the muscle augmented with the force components.

    Attributes
    ----------
    dt : float
        Sampling interval in s.
    T : numpy.ndarray
        ``f = T theta``.
    F : numpy.ndarray
        14x14 transition of ``z = [x0..x4, v0..v4, theta]``.
    G : numpy.ndarray
        14x1 input matrix of ``P_ext`` (N).
    H : numpy.ndarray
        5x14 marker selection.
    Ej : numpy.ndarray
        14x4 selection of ``theta`` (where steps enter).
    """

    dt: float
    T: np.ndarray
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Ej: np.ndarray

    def Q(self, q: np.ndarray) -> np.ndarray:
        """Process covariance for intensities ``q`` (per component, N^2/s)."""
        nz = _N_MUSCLE + _N_F
        Q = np.zeros((nz, nz))
        Q[_N_MUSCLE:, _N_MUSCLE:] = np.diag(np.asarray(q, dtype=float) * self.dt)
        return Q

    def inputs(self, P_ext: np.ndarray, jumps: list[tuple[int, np.ndarray]]) -> np.ndarray:
        """Known inputs ``[P_ext; step sizes]`` (5 x N); a step at sample k enters at k-1."""
        N = P_ext.size
        U = np.zeros((1 + _N_F, N))
        U[0] = P_ext
        for k, nu in jumps:
            U[1:, k - 1] += nu
        return U

    @property
    def Gu(self) -> np.ndarray:
        """Input matrix of :meth:`inputs`."""
        return np.hstack([self.G, self.Ej])

    def state_space(self, q: np.ndarray, r: float) -> LinearGaussianModel:
        """The model for the estimation core: intensities ``q`` (N^2/s), noise ``r`` (m^2).

        Parameters
        ----------
        q : numpy.ndarray, shape (4,)
            Random-walk intensities of ``theta`` in N^2/s.
        r : float
            Marker noise variance in m^2.

        Returns
        -------
        LinearGaussianModel
            States ``z``, inputs :meth:`inputs`, measurements ``x0..x4``, in SI units.
            The smoother's pseudo-inverse of the predicted covariance (singular along
            the flushed fast modes) separates the structural null directions from the
            smallest real variances in these units (1e-17 against 1e-15 and above,
            relative); balanced by the marker noise, the two overlap when an intensity
            collapses, and the smoother gain becomes unstable.
        """
        return LinearGaussianModel(self.F, self.H, self.Q(q), float(r) * np.eye(5), self.Gu)


def augmented_model(muscle: Muscle, dt: float, basis: Basis = "element") -> AugmentedModel:
    """Build the force-augmented model.

    Parameters
    ----------
    muscle : Muscle
        The model (eq. 6).
    dt : float
        Sampling interval in s.
    basis : {"element", "nodal"}
        Random-walk components.

    Returns
    -------
    AugmentedModel
    """
    T = basis_matrix(basis)
    B = np.asarray(muscle.nodal_ss.B)  # columns P_ext, f1..f4
    nz = _N_MUSCLE + _N_F
    Aa = np.zeros((nz, nz))
    Aa[:_N_MUSCLE, :_N_MUSCLE] = muscle.A
    Aa[:_N_MUSCLE, _N_MUSCLE:] = B[:, 1:] @ T
    Ba = np.zeros((nz, 1))
    Ba[:_N_MUSCLE, 0] = B[:, 0]
    d = discretize(Aa, Ba, dt, "zoh")
    H = np.zeros((5, nz))
    H[:, :5] = np.eye(5)
    Ej = np.zeros((nz, _N_F))
    Ej[_N_MUSCLE:] = np.eye(_N_F)
    return AugmentedModel(float(dt), T, d.Ad, d.Bd0, H, Ej)


@dataclass
class JointEstimate:
    """Result of :func:`joint_estimate`.

    Attributes
    ----------
    forces : numpy.ndarray, shape (4, N)
        Smoothed nodal forces ``f1..f4`` in N.
    cov : numpy.ndarray, shape (4, 4)
        Steady-state smoothed covariance of the nodal forces (N^2), interior of the record,
        conditional on the detected steps.
    states : numpy.ndarray, shape (10, N)
        Smoothed ``x0..x4`` (m) and ``v0..v4`` (m/s).
    theta : numpy.ndarray, shape (4, N)
        Smoothed random-walk components (names :data:`BASIS_NAMES`).
    basis : str
        The basis.
    intensity : numpy.ndarray, shape (4,)
        Random-walk intensities of ``theta`` in N^2/s.
    noise_sd : float
        Marker noise standard deviation in m.
    loglik : float
        Log-likelihood of the markers at the estimate.
    jumps : list of (float, numpy.ndarray)
        Detected steps: time (s) and size of each ``theta`` component (N).
    route : str
        ``"steady-state"`` (O(N)), or ``"steady-state, exact at gaps"`` when the record has
        missing markers (the time-varying recursion in windows around them).
    """

    forces: np.ndarray
    cov: np.ndarray
    states: np.ndarray
    theta: np.ndarray
    basis: str
    intensity: np.ndarray
    noise_sd: float
    loglik: float
    jumps: list[tuple[float, np.ndarray]] = field(default_factory=list)
    route: str = "steady-state"

    @property
    def sd(self) -> np.ndarray:
        """Standard deviations of ``f1..f4`` (N)."""
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))


@dataclass(frozen=True)
class JointOptions:
    """Options of the joint estimator (:func:`joint_estimate`) for :func:`~myochain.forces.invert`.

    Attributes
    ----------
    basis : {"element", "nodal"}
        Random-walk components (see the module notes).
    intensity : array_like of 4, optional
        Random-walk intensities in N^2/s; maximum likelihood when None.
    jumps : bool
        Detect steps and treat them as known inputs.
    ml_max_samples : int
        Leading samples on which the likelihood is maximised.
    """

    basis: Basis = "element"
    intensity: tuple[float, ...] | None = None
    jumps: bool = True
    ml_max_samples: int = 5000

    def __post_init__(self) -> None:
        check_choice(self.basis, "basis", tuple(BASIS_NAMES))
        if self.intensity is not None:
            q = np.asarray(self.intensity, dtype=float).reshape(-1)
            object.__setattr__(self, "intensity", tuple(float(v) for v in q))

    def keywords(self) -> dict:
        """The keyword arguments of :func:`joint_estimate`.

        Returns
        -------
        dict
        """
        return {
            "basis": self.basis,
            "intensity": self.intensity,
            "jumps": self.jumps,
            "ml_max_samples": self.ml_max_samples,
        }


def _noise_guess(Y: np.ndarray) -> float:
    """Robust marker-noise sd from second differences (MAD, first 2e5 samples), m."""
    d2 = np.diff(Y[:, :200_000], 2, axis=1)
    d2 = d2[np.isfinite(d2)]
    if d2.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def _initial_state(muscle: Muscle, model: AugmentedModel, Y: np.ndarray) -> np.ndarray:
    """Prior mean: static equilibrium fitted to the first markers."""
    first = Y[:, : min(5, Y.shape[1])]
    xbar = np.array([np.nanmean(r) if np.isfinite(r).any() else 0.0 for r in first])
    f0 = (muscle.stiffness_matrix @ xbar)[1:]
    z0 = np.zeros(_N_MUSCLE + _N_F)
    z0[:5] = xbar
    z0[_N_MUSCLE:] = np.linalg.solve(model.T, f0)
    return z0


class _Problem:
    """One record: model, data and the likelihood as a function of the intensities."""

    def __init__(
        self, muscle: Muscle, model: AugmentedModel, Y: np.ndarray, P_ext: np.ndarray
    ) -> None:
        self.model = model
        self.Y = Y
        self.P_ext = P_ext
        self.gaps = bool(np.isnan(Y).any())
        self.z0 = _initial_state(muscle, model, Y)
        self.r_guess = max(_noise_guess(Y), 1e-9) ** 2

    def run(
        self,
        q: np.ndarray,
        r: float,
        jumps: list[tuple[int, np.ndarray]],
        *,
        mode: str,
        n: int | None = None,
    ) -> tuple[StateEstimate, SteadyState]:
        """Filter the first ``n`` samples: ``mode`` "likelihood", "detect" (whitened
        innovations) or "smooth" (smoothed states). The prior covariance is the steady
        one."""
        m = self.model
        N = self.Y.shape[1] if n is None else n
        U = m.inputs(self.P_ext[:N], [j for j in jumps if j[0] < N])
        ssm = m.state_space(q, r)
        ss = steady_state(ssm, smoother=mode == "smooth")
        Y = self.Y[:, :N]
        if mode == "smooth":
            return smooth(ssm, Y, U, x0=self.z0, steady=ss), ss
        out = kalman_filter(
            ssm,
            Y,
            U,
            x0=self.z0,
            steady=ss,
            keep=(),
            whiten=mode == "detect",
            likelihood_only=mode == "likelihood",
        )
        return out, ss

    def fit(
        self,
        q0: np.ndarray,
        jumps: list[tuple[int, np.ndarray]],
        r_fixed: float | None,
        n: int,
    ) -> tuple[np.ndarray, float]:
        """Maximum-likelihood intensities (and noise variance unless fixed): ``(q, r)``.

        With the noise free, ``Q = r Q~`` and ``R = r I``; the likelihood is profiled over
        ``r`` and maximised over ``log q~`` (Nelder-Mead).
        """
        # Runs use R = scale I, Q = scale q~; with the noise free, the likelihood is
        # profiled over a common factor of both, so the fitted r is scale * rho_hat.
        scale = self.r_guess if r_fixed is None else r_fixed

        def objective(th: np.ndarray) -> float:
            qt = np.exp(np.clip(th, -80.0, 80.0))
            try:
                out, _ = self.run(qt * scale, scale, jumps, mode="likelihood", n=n)
            except (IdentificationError, np.linalg.LinAlgError, ValueError):
                return 1e300
            ll = out.loglik if r_fixed is not None else out.profile_loglik()[0]
            return -ll if np.isfinite(ll) else 1e300

        opt = scipy.optimize.minimize(
            objective,
            np.log(np.asarray(q0, dtype=float) / scale),
            method="Nelder-Mead",
            options={"xatol": 0.05, "fatol": 0.05, "maxiter": 1000},
        )
        qt = np.exp(np.clip(opt.x, -80.0, 80.0))
        if r_fixed is not None:
            return qt * r_fixed, r_fixed
        out, _ = self.run(qt * scale, scale, jumps, mode="likelihood", n=n)
        r = scale * out.profile_loglik()[1]
        return qt * r, r


def _signatures(model: AugmentedModel, ss: SteadyState, n_max: int) -> np.ndarray:
    """Innovation signatures ``Gamma_j = H (F (I - K H))^j Ej`` of a unit step (L, 5, 4),
    cut where the rest carries less than 1e-4 of the information ``sum Gamma^T S^-1 Gamma``."""
    Phi = model.F @ (np.eye(model.F.shape[0]) - ss.K @ model.H)
    M = model.Ej.copy()
    out = []
    first = None
    for _ in range(n_max):
        g = model.H @ M
        out.append(g)
        size = np.abs(g).max()
        first = size if first is None else max(first, size)
        if len(out) > 4 and size < 1e-6 * first:
            break
        M = Phi @ M
    Gam = np.array(out)
    # keep the part that carries all but 1e-4 of the signature's information
    energy = np.einsum("jci,cd,jdi->j", Gam, np.linalg.inv(ss.S), Gam)
    tail = np.cumsum(energy[::-1])[::-1]
    L = int(np.searchsorted(-tail, -1e-4 * tail[0], side="right"))
    return Gam[: min(max(L, 5), _MAX_SIGNATURE)]


def _correlate(W: np.ndarray, Gam: np.ndarray) -> np.ndarray:
    """``d[i, k] = sum_j sum_c Gam[j, c, i] W[c, k + j]`` with W zero beyond its end (FFT)."""
    p, N = W.shape
    L = Gam.shape[0]
    nfft = scipy.fft.next_fast_len(N + L - 1, real=True)
    Wf = scipy.fft.rfft(W, nfft, axis=1)
    Gf = scipy.fft.rfft(Gam[::-1].transpose(1, 2, 0), nfft, axis=2)  # (p, 4, nfft)
    return scipy.fft.irfft(np.einsum("cf,cif->if", Wf, Gf), nfft, axis=1)[:, L - 1 : L - 1 + N]


def detect_jumps(
    model: AugmentedModel,
    ss: SteadyState,
    whitened: np.ndarray,
    alpha: float,
    observed: np.ndarray | None = None,
) -> list[tuple[int, np.ndarray]]:
    """Generalised-likelihood-ratio detection of steps in the force components.

    For a step ``nu`` completed at sample ``k`` the innovations gain ``Gamma_j nu`` at
    ``k + j``; ``d(k) = sum_j Gamma_j^T S^-1 e[k + j]`` and ``C(k) = sum_j Gamma_j^T S^-1
    Gamma_j`` give the estimate ``nu = C^-1 d`` and the statistic ``d^T C^-1 d`` (chi^2
    with 4 degrees of freedom without a step). Steps are taken greedily, largest
    statistic first; each one is removed from the innovations and the statistic updated
    around it (through the signature's autocorrelation ``R(m)``, or exactly near the end
    of the record), until no statistic exceeds the threshold.

    Parameters
    ----------
    model, ss : AugmentedModel, SteadyState
        The filter whose innovations are given.
    whitened : numpy.ndarray, shape (5, N)
        The filter's whitened innovations ``S_k^-1 e_k`` (1/m; zero where a marker is
        missing), e.g. :attr:`myochain.estimation.StateEstimate.whitened`.
    alpha : float
        Family-wise false-alarm probability over the record (Bonferroni over samples).
    observed : numpy.ndarray of bool, shape (5, N), optional
        Which marker samples were measured (all when omitted). A missing one carries no
        innovation: it is left out of the statistic's information ``C(k)`` (with the
        steady innovation covariance of the rows observed there) and of the removal of a
        step's signature.

    Returns
    -------
    list of (int, numpy.ndarray)
        Sample index at which each step is complete and its size per component (N),
        in time order.
    """
    p, N = whitened.shape
    Gam = _signatures(model, ss, N)
    L = Gam.shape[0]
    Si = np.linalg.inv(ss.S)
    W = np.array(whitened, dtype=float)
    d = _correlate(W, Gam)
    GS = np.einsum("cd,jdk->jck", Si, Gam)  # S^-1 Gamma_j
    Ccum = np.concatenate(
        [np.zeros((1, _N_F, _N_F)), np.cumsum(np.einsum("jci,jck->jik", Gam, GS), axis=0)]
    )
    # R[m] = sum_{j < L - m} Gamma_j^T S^-1 Gamma_{j+m}, by FFT over j
    nfft = scipy.fft.next_fast_len(2 * L, real=True)
    Ga = scipy.fft.rfft(Gam, nfft, axis=0)
    Gb = scipy.fft.rfft(GS, nfft, axis=0)
    R = scipy.fft.irfft(np.einsum("fci,fck->fik", Ga.conj(), Gb), nfft, axis=0)[:L]
    Cinv_full = np.linalg.pinv(Ccum[L], hermitian=True)
    # samples whose signature is cut by the end of the record or meets a missing marker
    # get their own information C(k)
    special = np.zeros(N, dtype=bool)
    special[max(0, N - L) :] = True
    gap_t = np.empty(0, dtype=np.intp)
    if observed is not None and not np.all(observed):
        gap_t = np.flatnonzero(~np.all(observed, axis=0))
        for tau in gap_t:
            special[max(0, tau - L + 1) : tau + 1] = True
    sp = np.flatnonzero(special)
    pos = np.full(N, -1, dtype=np.intp)
    pos[sp] = np.arange(sp.size)
    C_sp = Ccum[np.minimum(L, N - sp)].copy()
    psi: dict[bytes, np.ndarray] = {}
    for tau in gap_t:
        ok = observed[:, tau]
        key = ok.tobytes()
        if key not in psi:  # information the missing rows would have given, per lag
            M = np.zeros((p, p))
            if ok.any():
                M[np.ix_(ok, ok)] = np.linalg.inv(ss.S[np.ix_(ok, ok)])
            psi[key] = np.einsum("jci,cd,jdk->jik", Gam, Si - M, Gam)
        ks = np.arange(max(0, tau - L + 1), tau + 1)
        C_sp[pos[ks]] -= psi[key][tau - ks]
    Cinv_sp = np.linalg.pinv(C_sp, hermitian=True)
    missing = None if observed is None else ~np.asarray(observed, dtype=bool)
    gap_mark = np.zeros(N + 1, dtype=np.intp)
    gap_mark[gap_t + 1] = 1
    gap_count = np.cumsum(gap_mark)  # gap samples before each index

    def statistic(lo: int, hi: int) -> np.ndarray:
        dd = d[:, lo:hi]
        out = np.sum(dd * (Cinv_full @ dd), axis=0)
        ks = lo + np.flatnonzero(special[lo:hi])
        if ks.size:
            out[ks - lo] = np.einsum("ik,kij,jk->k", d[:, ks], Cinv_sp[pos[ks]], d[:, ks])
        return out

    stat = statistic(0, N)
    stat[0] = 0.0  # the first sample belongs to the prior
    threshold = scipy.stats.chi2.isf(alpha / max(N - 1, 1), df=_N_F)
    B = 1024
    nblocks = -(-N // B)
    padded = np.full(nblocks * B, -np.inf)
    padded[:N] = stat
    bmax = padded.reshape(nblocks, B).max(axis=1)
    found: dict[int, np.ndarray] = {}
    for _ in range(max(1, N // 20)):  # at most one step per 20 samples
        b = int(np.argmax(bmax))
        if bmax[b] <= threshold:
            break
        k = b * B + int(np.argmax(stat[b * B : (b + 1) * B]))
        n = min(L, N - k)
        nu = (Cinv_sp[pos[k]] if special[k] else Cinv_full) @ d[:, k]
        found[k] = found.get(k, 0.0) + nu
        lo, hi = max(1, k - L + 1), min(N, k + L)
        W[:, k : k + n] -= (GS[:n] @ nu).T  # remove the step's signature
        if missing is not None:
            W[:, k : k + n][missing[:, k : k + n]] = 0.0
        top = min(N, k + 2 * L - 1)
        if k + 2 * L - 2 < N and gap_count[top] == gap_count[lo]:
            # signature and every affected sum inside the record, no missing marker
            d[:, k:hi] -= (R[: hi - k] @ nu).T
            if k > lo:
                d[:, lo:k] -= (nu @ R[1 : k - lo + 1]).T[:, ::-1]
        else:  # near the end: correlate the corrected innovations again
            seg = _correlate(W[:, lo : min(N, hi + L - 1)], Gam)
            d[:, lo:hi] = seg[:, : hi - lo]
        stat[lo:hi] = statistic(lo, hi)
        stat[k] = 0.0
        close = gap_t[np.abs(gap_t - k) <= 50]
        if close.size:  # one step per gap: the rest of its signature is not a new step
            stat[max(0, int(close[0]) - 50) : int(close[-1]) + 51] = 0.0
        for bb in range(lo // B, (hi - 1) // B + 1):
            bmax[bb] = stat[bb * B : (bb + 1) * B].max()
    return sorted(found.items())


def _refine_near_gaps(
    prob: _Problem,
    q: np.ndarray,
    r: float,
    found: list[tuple[int, np.ndarray]],
    n: int | None = None,
) -> list[tuple[int, np.ndarray]]:
    """Step sizes near gaps by exact least squares on the time-varying filter.

    The detector's sizes use the steady filter's signatures, which differ inside the
    windows around a gap (the detector takes one step per gap for that reason: the rest
    of a mismatched signature is not a new step). For the steps in or next to a gap, the
    innovations of the exact filter are linear in their sizes: the signature of each size is the
    innovation response of the exact filter (its gains at the gaps) to a unit step, from one
    run's covariances for all of them (:func:`~myochain.estimation.perturbation_response`),
    and the correction is the weighted least-squares fit of those signatures to the
    innovations left with the detected sizes.
    """
    m = prob.model
    N = prob.Y.shape[1] if n is None else n
    Y = prob.Y[:, :N]
    found = [j for j in found if j[0] < N]
    # the steps in a gap or within 50 samples of one (where the steady signature is
    # furthest from the filter's)
    gap_t = np.flatnonzero(np.isnan(Y).any(axis=0))
    near = [i for i, (k, _) in enumerate(found) if np.any(np.abs(gap_t - k) <= 50)]
    if not near:
        return found
    out, _ = prob.run(q, r, found, mode="detect", n=N)
    dX = m.state_space(q, r).G[:, 1 : 1 + _N_F]  # a unit step of each force at k
    cols = []  # (start, innovations -X, whitened -S^-1 X) of a unit step of each force
    for i in near:
        k = found[i][0]
        sig, wsig = perturbation_response(out, k, dX)
        cols += [(k, sig[c], wsig[c]) for c in range(_N_F)]
    A = np.empty((len(cols), len(cols)))
    for a, (ka, Xa, _) in enumerate(cols):
        for c, (kc, _, Wc) in enumerate(cols):
            lo, hi = max(ka, kc), min(ka + Xa.shape[1], kc + Wc.shape[1])
            A[a, c] = np.sum(Xa[:, lo - ka : hi - ka] * Wc[:, lo - kc : hi - kc]) if hi > lo else 0
    b = np.array([np.sum(Xa * out.whitened[:, ka : ka + Xa.shape[1]]) for ka, Xa, _ in cols])
    delta = -np.linalg.lstsq(A, b, rcond=None)[0]  # e = e0 + sum X delta, fitted away
    found = list(found)
    for j, i in enumerate(near):
        k, nu = found[i]
        found[i] = (k, nu + delta[_N_F * j : _N_F * (j + 1)])
    return found


def _check_record(
    t: object, markers: object, P_ext: object
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    t, dt = check_time_grid(t, "t", min_samples=10)
    N = t.size
    Y = as_finite_array(markers, "markers", allow_nan=True)
    if Y.shape != (5, N):
        raise ParameterError(
            f"markers must have shape (5, {N}) (x0..x4 by the {N} samples of t), got {Y.shape}"
        )
    for i, row in enumerate(Y):
        if not np.isfinite(row).any():
            raise ParameterError(f"markers row x{i} has no finite sample")
    P = as_finite_array(P_ext, "P_ext")
    if P.shape != (N,):
        raise ParameterError(f"P_ext must have shape ({N},) to match t, got {P.shape}")
    return t, dt, Y, P


def joint_estimate(
    muscle: Muscle,
    t: np.ndarray,
    markers: np.ndarray,
    P_ext: np.ndarray,
    *,
    basis: Basis = "element",
    intensity: object = None,
    noise_sd: float | None = None,
    jumps: bool = True,
    alpha: float = 0.01,
    ml_max_samples: int = 5000,
) -> JointEstimate:
    """Estimate the nodal forces and the state from markers by Kalman filter and smoother.

    Parameters
    ----------
    muscle : Muscle
        The model (eq. 6).
    t : numpy.ndarray, shape (N,)
        Uniform sample times in s.
    markers : numpy.ndarray, shape (5, N)
        Marker displacements ``x0..x4`` in m; NaN marks a missing sample.
    P_ext : numpy.ndarray, shape (N,)
        External force in N (no NaN), held over each interval.
    basis : {"element", "nodal"}
        Random-walk components (see the module notes).
    intensity : array_like of 4, optional
        Random-walk intensities of the components in N^2/s; maximum likelihood when
        omitted.
    noise_sd : float, optional
        Marker noise sd in m; maximum likelihood when omitted.
    jumps : bool
        Detect steps (generalised likelihood ratio) and treat them as known inputs.
    alpha : float
        False-alarm probability of the step detector over the whole record.
    ml_max_samples : int
        The likelihood is maximised on at most this many leading samples (the smoother
        then runs on all of them), which keeps long records O(N).

    Returns
    -------
    JointEstimate

    Raises
    ------
    ParameterError
        If an array has the wrong shape (``markers`` (5, N), ``P_ext`` (N,)), ``P_ext``
        is not finite, or an option is out of range.
    TimeGridError
        If ``t`` is not uniform and increasing.
    """
    check_choice(basis, "basis", tuple(BASIS_NAMES))
    if not (0 < alpha < 1):
        raise ParameterError(f"alpha must lie in (0, 1), got {alpha!r}")
    if int(ml_max_samples) < 50:
        raise ParameterError(f"ml_max_samples must be at least 50, got {ml_max_samples!r}")
    t, dt, Y, P = _check_record(t, markers, P_ext)
    model = augmented_model(muscle, dt, basis)
    prob = _Problem(muscle, model, Y, P)
    N = t.size
    n_ml = min(N, int(ml_max_samples))
    r_fixed = None
    if noise_sd is not None:
        if not (np.isfinite(noise_sd) and noise_sd > 0):
            raise ParameterError(f"noise_sd must be finite and positive (m), got {noise_sd!r}")
        r_fixed = float(noise_sd) ** 2
    found: list[tuple[int, np.ndarray]] = []

    def detect(q: np.ndarray, r: float, n: int | None = None) -> list[tuple[int, np.ndarray]]:
        out, ss = prob.run(q, r, [], mode="detect", n=n)
        steps = detect_jumps(model, ss, out.whitened, alpha, ~np.isnan(out.innovations))
        if steps and prob.gaps:  # exact sizes for the steps next to a gap
            steps = _refine_near_gaps(prob, q, r, steps, n)
        return steps

    if intensity is not None:
        q = np.asarray(intensity, dtype=float)
        if q.shape != (_N_F,) or not np.all(np.isfinite(q)) or np.any(q <= 0):
            raise ParameterError(
                f"intensity must be 4 finite positive values (N^2/s), got {intensity!r}"
            )
        r = r_fixed if r_fixed is not None else prob.r_guess
        if jumps:
            found = detect(q, r)
    else:
        # intensities and steps on the likelihood window, two rounds
        q, r = prob.fit(np.full(_N_F, 1e2), [], r_fixed, n_ml)
        q_det, r_det = q, r
        for _ in range(2 if jumps else 0):
            q_det, r_det = q, r
            found = detect(q, r, n_ml)
            q, r = prob.fit(q, found, r_fixed, n_ml)
        if jumps and N > n_ml:  # the steps of the whole record, with the same detector
            found = detect(q_det, r_det)
    out, ss = prob.run(q, r, found, mode="smooth")
    Tz = np.zeros((_N_F, _N_MUSCLE + _N_F))
    Tz[:, _N_MUSCLE:] = model.T
    theta = out.smoothed[_N_MUSCLE:]
    return JointEstimate(
        forces=model.T @ theta,
        cov=Tz @ out.steady.Ps @ Tz.T,
        states=out.smoothed[:_N_MUSCLE],
        theta=theta,
        basis=basis,
        intensity=np.asarray(q, dtype=float),
        noise_sd=float(np.sqrt(r)),
        loglik=out.loglik,
        jumps=[(float(t[k]), nu) for k, nu in found],
        route="steady-state, exact at gaps" if prob.gaps else "steady-state",
    )

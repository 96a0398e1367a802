"""The muscle augmented with its nodal forces: the model of the joint estimator.

The four nodal forces are ``f = T theta`` with components ``theta`` in one of two bases
(:data:`BASIS_NAMES`), held constant over each sample interval in the muscle's equations
(zero-order hold, as in :func:`myochain.simulation.simulate`) for the random walk, and
linear over it for the integrated random walk. The components follow a prior process
between samples, one intensity ``q_i`` per component:

``"random-walk"``
    ``theta[k+1] = theta[k] + w[k]``, ``w ~ N(0, q dt)``: spectrum ``q / omega^2``
    (``q`` in N^2/s). Steps and rough forces.
``"integrated-random-walk"``
    ``theta'' = w`` with white ``w`` of intensity ``q`` (N^2/s^3), states ``theta`` and
    ``theta'``: spectrum ``q / omega^4``, smooth forces (bursts, ramps, oscillations).

The external force ``P_ext`` is known at the samples; between them it is either held
(``hold="zoh"``, a staircase: what a simulation with held inputs or a force that steps at
the samples gives) or linear (``hold="foh"``, a first-order hold: a dynamometer's smoothly
changing force). The joint estimator chooses between the two by likelihood.

The element basis ``theta = (P1, P2, P3, r)`` holds the three balanced element forces of
eq. 5 and the imbalance ``r = f1 + f2 + f3 + f4``, with ``f = E p + r/4``; ``T`` is
invertible, so every nodal force history is representable and only the prior changes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .._validation import check_choice
from ..discretization import discretize
from ..estimation import LinearGaussianModel
from ..model import Muscle
from ..signals import NODAL_FORCES
from .nodal import BALANCED_MAP

__all__ = [
    "Basis",
    "BASIS_NAMES",
    "HOLDS",
    "Prior",
    "PRIORS",
    "INTENSITY_UNITS",
    "basis_matrix",
    "AugmentedModel",
    "augmented_model",
]

Basis = Literal["element", "nodal"]
#: Prior processes of the force components (see the module notes).
Prior = Literal["random-walk", "integrated-random-walk"]
#: Order of each prior: states per force component.
PRIORS: dict[str, int] = {"random-walk": 1, "integrated-random-walk": 2}
#: Unit of each prior's intensity.
INTENSITY_UNITS: dict[str, str] = {"random-walk": "N^2/s", "integrated-random-walk": "N^2/s^3"}

#: How ``P_ext`` is taken between samples: held, or linear (see the module notes).
HOLDS = ("zoh", "foh")

#: Names of the components ``theta`` for each basis.
BASIS_NAMES: dict[str, tuple[str, ...]] = {
    "element": ("P1", "P2", "P3", "imbalance"),
    "nodal": NODAL_FORCES,
}

N_MUSCLE = 10
N_F = 4


def basis_matrix(basis: Basis) -> np.ndarray:
    """Matrix from the force components to the nodal forces.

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
        return np.eye(N_F)
    return np.hstack([BALANCED_MAP, np.full((N_F, 1), 0.25)])


@dataclass(frozen=True)
class AugmentedModel:
    """Exact discretisation of the muscle augmented with the force components.

    Attributes
    ----------
    dt : float
        Sampling interval in s.
    T : numpy.ndarray
        ``f = T theta``.
    F : numpy.ndarray
        Transition of ``z = [x0..x4, v0..v4, theta (, theta')]`` (14 or 18 states).
    G : numpy.ndarray
        Input matrix of ``P_ext`` (N): one column (its value at the interval's start) for
        ``"zoh"``, two (its values at the interval's start and end) for ``"foh"``.
    H : numpy.ndarray
        5 x n marker selection.
    Ej : numpy.ndarray
        n x 4 selection of ``theta`` (where steps enter).
    order : int
        1 for the random walk, 2 for the integrated random walk.
    hold : {"zoh", "foh"}
        ``P_ext`` held or linear between samples.
    """

    dt: float
    T: np.ndarray
    F: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Ej: np.ndarray
    order: int = 1
    hold: str = "zoh"

    @property
    def n_states(self) -> int:
        """Number of states (10 + 4 per prior order)."""
        return int(self.F.shape[0])

    @property
    def prior(self) -> str:
        """Name of the prior process."""
        return next(k for k, v in PRIORS.items() if v == self.order)

    @property
    def chain(self) -> np.ndarray:
        """n x (4 order) selection of the force states (``theta`` and ``theta'``)."""
        E = np.zeros((self.n_states, N_F * self.order))
        E[N_MUSCLE:] = np.eye(N_F * self.order)
        return E

    @property
    def forces(self) -> np.ndarray:
        """4 x n map from the state to the nodal forces."""
        Tz = np.zeros((N_F, self.n_states))
        Tz[:, N_MUSCLE : N_MUSCLE + N_F] = self.T
        return Tz

    def Q(self, q: np.ndarray) -> np.ndarray:
        """Process covariance over one interval for intensities ``q`` (per component).

        Parameters
        ----------
        q : numpy.ndarray, shape (4,)
            Intensities: N^2/s (random walk) or N^2/s^3 (integrated random walk).

        Returns
        -------
        numpy.ndarray, shape (n, n)
            Nonzero on the force states only: the noise that enters inside an interval
            moves the muscle by a fifth-order term in ``dt``, far below the marker noise.
        """
        nz = self.n_states
        Q = np.zeros((nz, nz))
        q = np.asarray(q, dtype=float)
        dt = self.dt
        i0, i1 = N_MUSCLE, N_MUSCLE + N_F
        if self.order == 1:
            Q[i0:i1, i0:i1] = np.diag(q * dt)
        else:
            Q[i0:i1, i0:i1] = np.diag(q * dt**3 / 3)
            Q[i0:i1, i1:] = Q[i1:, i0:i1] = np.diag(q * dt**2 / 2)
            Q[i1:, i1:] = np.diag(q * dt)
        return Q

    def inputs(self, P_ext: np.ndarray, jumps: list[tuple[int, np.ndarray]]) -> np.ndarray:
        """Known inputs ``[P_ext (, P_ext at the next sample); step sizes]`` per interval;
        a step at sample k enters at k-1.

        Parameters
        ----------
        P_ext : numpy.ndarray, shape (N,)
            External force in N.
        jumps : list of (int, numpy.ndarray)
            First sample with the new value and the size per component (N).

        Returns
        -------
        numpy.ndarray, shape (5, N) or (6, N) for ``"foh"``
            For ``"foh"`` the second row is ``P_ext`` one sample on (its last value
            repeated: the interval after the record is never used).
        """
        N = P_ext.size
        m = self.G.shape[1]
        U = np.zeros((m + N_F, N))
        U[0] = P_ext
        if m == 2:
            U[1, :-1] = P_ext[1:]
            U[1, -1] = P_ext[-1]
        for k, nu in jumps:
            U[m:, k - 1] += nu
        return U

    @property
    def Gu(self) -> np.ndarray:
        """Input matrix of :meth:`inputs`."""
        return np.hstack([self.G, self.Ej])

    def state_space(self, q: np.ndarray, r: float) -> LinearGaussianModel:
        """The model for the estimation core: intensities ``q``, marker noise ``r`` (m^2).

        Parameters
        ----------
        q : numpy.ndarray, shape (4,)
            Intensities of ``theta`` (see :meth:`Q`).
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


def augmented_model(
    muscle: Muscle,
    dt: float,
    basis: Basis = "element",
    prior: Prior = "random-walk",
    hold: str = "zoh",
) -> AugmentedModel:
    """Build the force-augmented model.

    Parameters
    ----------
    muscle : Muscle
        The model (eq. 6).
    dt : float
        Sampling interval in s.
    basis : {"element", "nodal"}
        Force components.
    prior : {"random-walk", "integrated-random-walk"}
        Their prior process.
    hold : {"zoh", "foh"}
        ``P_ext`` held or linear between samples.

    Returns
    -------
    AugmentedModel
    """
    check_choice(prior, "prior", tuple(PRIORS))
    check_choice(hold, "hold", HOLDS)
    order = PRIORS[prior]
    T = basis_matrix(basis)
    B = np.asarray(muscle.nodal_ss.B)  # columns P_ext, f1..f4
    nz = N_MUSCLE + N_F * order
    Aa = np.zeros((nz, nz))
    Aa[:N_MUSCLE, :N_MUSCLE] = muscle.A
    Aa[:N_MUSCLE, N_MUSCLE : N_MUSCLE + N_F] = B[:, 1:] @ T
    if order == 2:  # theta' constant over an interval: theta linear, integrated exactly
        Aa[N_MUSCLE : N_MUSCLE + N_F, N_MUSCLE + N_F :] = np.eye(N_F)
    Ba = np.zeros((nz, 1))
    Ba[:N_MUSCLE, 0] = B[:, 0]
    # the force components are states (their own prior), so only P_ext's input matrix
    # depends on the hold; the transition is the held discretisation's for both holds
    held = discretize(Aa, Ba, dt, "zoh")
    if hold == "zoh":
        G = held.Bd0
    else:
        d = discretize(Aa, Ba, dt, hold)
        G = np.hstack([d.Bd0, d.Bd1])
    Ad = held.Ad
    H = np.zeros((5, nz))
    H[:, :5] = np.eye(5)
    Ej = np.zeros((nz, N_F))
    Ej[N_MUSCLE : N_MUSCLE + N_F] = np.eye(N_F)
    return AugmentedModel(float(dt), T, Ad, G, H, Ej, order, hold)

"""The output-error problem: weighted marker residuals as a function of log K, log L.

A problem is a set of *windows* of one recording, each fitted by the same coefficients
with its own nuisance terms (:mod:`myochain.identification.nuisance`): the whole record
for the pooled fit; the steps of one kind of work, or one step, for the fits per work and
per step. For ``theta = [log K0..K4, log L0..L4]`` (and optionally the log of a common
scale of the given masses) each window's markers are simulated exactly
(:func:`myochain.identification.response.marker_response`), the nuisance terms are
projected out, and the weighted residuals ``(measured - model) / sigma_j`` of all windows
form the residual vector of :func:`scipy.optimize.least_squares` (trust-region
reflective, the Jacobian by forward differences of ``theta``: one simulation per
coefficient, all sharing the exact discretisation route).

The initial state of a window is one of the choices of :class:`Nuisance`, or, for the
windows of one step, the equilibrium under the load before the step plus a given
deviation (what the pooled fit says is left of earlier transients), so that a step that
starts before the previous one has settled is still described.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model import Muscle
from ..parameters import N_PARTS, MuscleParameters
from .nuisance import Nuisance, Projection, Projector
from .response import InputRecord, MarkerResponse, marker_response, static_state

__all__ = ["Window", "OutputErrorProblem", "Evaluation", "FitOutcome", "theta_of", "params_of"]

#: Forward-difference step in log K, log L (relative change 1e-6).
_FD_STEP = 1e-6
#: Search range of each coefficient: a factor e^_SPAN (1000) either side of its start.
_SPAN = float(np.log(1000.0))


def theta_of(params: MuscleParameters) -> np.ndarray:
    """``[log K0..K4, log L0..L4]`` of a parameter set.

    Parameters
    ----------
    params : MuscleParameters
        The coefficients.

    Returns
    -------
    numpy.ndarray, shape (10,)
    """
    return np.log(np.concatenate([params.K, params.L]))


def params_of(theta: np.ndarray, masses: np.ndarray) -> MuscleParameters:
    """Parameter set of ``theta`` (10 values, or 11 with a log mass scale) and the masses.

    Parameters
    ----------
    theta : numpy.ndarray
        ``log K``, ``log L`` and optionally the log of a common mass scale.
    masses : numpy.ndarray, shape (5,)
        Masses in kg (before the scale).

    Returns
    -------
    MuscleParameters
    """
    scale = np.exp(theta[2 * N_PARTS]) if theta.size > 2 * N_PARTS else 1.0
    with np.errstate(over="ignore"):
        return MuscleParameters(
            np.exp(theta[:N_PARTS]), np.exp(theta[N_PARTS : 2 * N_PARTS]), masses * scale
        )


@dataclass
class Window:
    """A stretch of the recording fitted with its own nuisance terms.

    Attributes
    ----------
    start, stop : int
        Sample range.
    nuisance : Nuisance
        Initial state and drift model of the window (offsets always).
    deviation : numpy.ndarray or None
        For ``nuisance.initial_state == "equilibrium"``: a state added to the equilibrium
        under the first load sample of the window (m, m/s).
    """

    start: int
    stop: int
    nuisance: Nuisance
    deviation: np.ndarray | None = None


@dataclass
class Evaluation:
    """Residuals of one parameter set.

    Attributes
    ----------
    theta : numpy.ndarray
        The parameters.
    vector : numpy.ndarray
        Weighted residuals of the observed samples, all windows (dimensionless).
    projections : list of Projection
        Per window, with the weighted residual array and the nuisance coefficients.
    models : list of numpy.ndarray
        Per window, the simulated markers without offsets and drift, (5, n) in m.
    """

    theta: np.ndarray
    vector: np.ndarray
    projections: list[Projection]
    models: list[np.ndarray]

    @property
    def cost(self) -> float:
        """Sum of squared weighted residuals."""
        return float(self.vector @ self.vector)

    @property
    def n_nuisance(self) -> int:
        """Nuisance coefficients fitted, all windows."""
        return int(sum(p.n_params for p in self.projections))


@dataclass
class FitOutcome:
    """Result of one least-squares fit.

    Attributes
    ----------
    theta : numpy.ndarray
        Optimum.
    evaluation : Evaluation
        Residuals at the optimum.
    jacobian : numpy.ndarray
        Jacobian of ``evaluation.vector`` at the optimum.
    nfev : int
        Model simulations used (including the Jacobians).
    success : bool
        Whether the optimiser reported convergence.
    message : str
        The optimiser's message.
    at_bound : list of int
        Indices of coefficients that stopped at their search bound.
    """

    theta: np.ndarray
    evaluation: Evaluation
    jacobian: np.ndarray
    nfev: int
    success: bool
    message: str
    at_bound: list[int] = field(default_factory=list)


class OutputErrorProblem:
    """Weighted marker residuals of one recording as a function of ``theta``.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times, s.
    Y : numpy.ndarray, shape (5, N)
        Markers, m (NaN = missing).
    inputs : InputRecord
        Inputs acting on the muscle (N) and their map onto the model's inputs.
    masses : numpy.ndarray, shape (5,)
        Masses, kg.
    sigma : numpy.ndarray, shape (5,)
        Noise level of each marker, m (the weights).
    windows : list of Window
        The stretches fitted.
    hold : {"zoh", "foh"}
        Inter-sample behaviour of the inputs.
    """

    def __init__(
        self,
        t: np.ndarray,
        Y: np.ndarray,
        inputs: InputRecord,
        masses: np.ndarray,
        sigma: np.ndarray,
        windows: list[Window],
        hold: str,
    ) -> None:
        self.t = t
        self.Y = Y
        self.mask = np.isfinite(Y)
        self.masses = np.asarray(masses, dtype=float)
        self.sigma = np.asarray(sigma, dtype=float)
        self.windows = windows
        self.hold = hold
        self.inputs = inputs
        self._records = [
            InputRecord(inputs.U[:, w.start : w.stop], inputs.T, inputs.dt) for w in windows
        ]
        self.nfev = 0

    # -- evaluation -----------------------------------------------------------------------
    def responses(
        self,
        theta: np.ndarray,
        free: bool,
        states: list[np.ndarray | None] | None = None,
    ) -> list[MarkerResponse]:
        """Marker responses of every window for ``theta``.

        Each response's first initial state is the window's equilibrium (plus its
        deviation); ``states`` adds one more per window (a fitted free initial state);
        ``free`` asks for the free responses of the ten unit states (always for windows
        with a free initial state unless ``states`` gives theirs).
        """
        muscle = Muscle(params_of(theta, self.masses))
        out = []
        for i, (w, rec) in enumerate(zip(self.windows, self._records, strict=True)):
            x_eq = static_state(muscle, rec.T) @ rec.U[:, 0]
            if w.deviation is not None:
                x_eq = x_eq + w.deviation
            X0 = [x_eq]
            extra = None if states is None else states[i]
            if extra is not None:
                X0.append(extra)
            need_free = free or (w.nuisance.initial_state == "free" and states is None)
            with np.errstate(over="ignore", invalid="ignore"):
                out.append(
                    marker_response(
                        muscle,
                        rec,
                        self.hold,
                        initial_states=np.column_stack(X0),
                        free=need_free,
                    )
                )
        self.nfev += 1
        return out

    @staticmethod
    def _model(resp: MarkerResponse, nu: Nuisance, extra: bool) -> np.ndarray:
        """Simulated markers of a window without the projected terms (the free state's
        response is added when ``extra``: the second initial state of ``resp``)."""
        model = resp.forced.copy()
        nf = resp.n_free
        if nu.initial_state == "equilibrium":
            model[:, :nf] += resp.initial[:, :, 0].T
        if extra:
            model[:, :nf] += resp.initial[:, :, 1].T
        return model

    def evaluate(
        self,
        theta: np.ndarray,
        responses: list[MarkerResponse],
        nuisances: list[Nuisance] | None = None,
    ) -> Evaluation:
        """Residuals from the responses, with each window's nuisance terms (or ``nuisances``)."""
        projections, parts, models = [], [], []
        for i, (w, resp) in enumerate(zip(self.windows, responses, strict=True)):
            nu = w.nuisance if nuisances is None else nuisances[i]
            a, b = w.start, w.stop
            model = self._model(resp, nu, extra=False)
            mask = self.mask[:, a:b]
            free = nu.initial_state == "free"
            projector = Projector(
                mask, self.sigma, self.t[a:b], nu.drift == "linear", resp.free if free else None
            )
            pr = projector.projection(self.Y[:, a:b] - model)
            if pr.x0 is not None:
                model[:, : resp.n_free] += (resp.free @ pr.x0).T
            projections.append(pr)
            models.append(model)
            parts.append(pr.residual[mask])
        vec = np.concatenate(parts)
        if not np.all(np.isfinite(vec)):  # far outside the physical range: a large penalty
            vec = np.full(vec.size, 1e6)
        return Evaluation(theta, vec, projections, models)

    def residual(self, theta: np.ndarray) -> Evaluation:
        """Residuals of ``theta`` with the windows' own nuisance terms."""
        return self.evaluate(theta, self.responses(theta, free=False))

    def jacobian(
        self,
        theta: np.ndarray,
        base: Evaluation,
        nuisances: list[Nuisance] | None = None,
        perturbed: list[list[MarkerResponse]] | None = None,
        columns: list[int] | None = None,
    ) -> np.ndarray:
        """Jacobian of the projected residuals in ``theta`` (Kaufman's form).

        Each column is minus the projection of the forward difference of the model with
        the nuisance coefficients held at their values in ``base``: the exact gradient of
        the projected cost, and at the optimum the Schur complement of the full
        information matrix (the covariance of ``theta`` with the nuisance terms
        estimated). ``perturbed`` gives the responses at the shifted parameters (with the
        free responses of the unit states), to share them between nuisance models.
        ``columns`` selects the parameters differentiated (all by default; one simulation
        each).
        """
        states = [pr.x0 for pr in base.projections]
        columns = list(range(theta.size)) if columns is None else list(columns)
        J = np.empty((base.vector.size, len(columns)), order="F")  # columns contiguous
        for c, i in enumerate(columns):
            if perturbed is None:
                th = theta.copy()
                th[i] += _FD_STEP
                resp = self.responses(th, free=False, states=states)
            else:
                resp = perturbed[i]
            parts = []
            for k, (w, r) in enumerate(zip(self.windows, resp, strict=True)):
                nu = w.nuisance if nuisances is None else nuisances[k]
                if perturbed is None:
                    model = self._model(r, nu, extra=states[k] is not None)
                else:
                    model = self._model(r, nu, extra=False)
                    if states[k] is not None:
                        model[:, : r.n_free] += (r.free @ states[k]).T
                dm = (model - base.models[k]) / _FD_STEP
                col, _, _ = base.projections[k].projector.apply(dm)
                parts.append(-col[self.mask[:, w.start : w.stop]])
            J[:, c] = np.concatenate(parts)
        if not np.all(np.isfinite(J)):
            J = np.nan_to_num(J, nan=0.0, posinf=0.0, neginf=0.0)
        return J

    def screen(
        self, theta: np.ndarray, candidates: list[Nuisance]
    ) -> list[tuple[Evaluation, np.ndarray]]:
        """Residuals and Jacobians at ``theta`` for each candidate nuisance model.

        The simulations (the base and one per coefficient, with the free responses of
        the unit states) are shared by the candidates; only their projections differ.
        Each window takes the candidate's terms.

        Returns
        -------
        list of (Evaluation, numpy.ndarray)
            Per candidate, its residuals and their Jacobian in ``theta``.
        """
        base = self.responses(theta, free=True)
        perturbed = []
        for i in range(theta.size):
            th = theta.copy()
            th[i] += _FD_STEP
            perturbed.append(self.responses(th, free=True))
        out = []
        for nu in candidates:
            nus = [nu] * len(self.windows)
            ev = self.evaluate(theta, base, nus)
            out.append((ev, self.jacobian(theta, ev, nus, perturbed)))
        return out

    # -- fitting --------------------------------------------------------------------------
    def fit(
        self,
        theta0: np.ndarray,
        *,
        max_iter: int = 30,
        bounds_around: np.ndarray | None = None,
    ) -> FitOutcome:
        """Levenberg-Marquardt fit of ``theta`` from ``theta0``.

        Steps solve ``(J^T J + lambda diag(J^T J)) d = -J^T r`` (Marquardt's scaling; the
        scaled ``J`` of these problems has a condition number of about 10, so the normal
        equations lose nothing); a step is kept when it lowers the cost, and ``lambda``
        shrinks after a kept step and grows tenfold after a refused one. The fit stops
        when the relative decrease of the cost and the largest step in ``theta`` are
        below 1e-10 and 1e-8, or the predicted decrease is below 1e-12 of the cost.

        Parameters
        ----------
        theta0 : numpy.ndarray
            Start.
        max_iter : int
            Limit of Jacobian evaluations (each costs ``theta.size`` simulations).
        bounds_around : numpy.ndarray, optional
            Centre of the search box (a factor 1000 either side); ``theta0`` by default.

        Returns
        -------
        FitOutcome
        """
        centre = theta0 if bounds_around is None else bounds_around
        lo, hi = centre - _SPAN, centre + _SPAN
        theta = np.clip(np.asarray(theta0, dtype=float), lo, hi)
        nfev0 = self.nfev
        ev = self.residual(theta)
        J = self.jacobian(theta, ev)
        lam = 1e-3
        success, message = False, "iteration limit reached"
        for _ in range(max_iter):
            g = J.T @ ev.vector
            H = J.T @ J
            d = np.sqrt(np.maximum(np.diag(H), np.finfo(float).tiny))
            Hs = H / np.outer(d, d)
            gs = g / d
            improved = False
            for _ in range(12):
                step = -np.linalg.solve(Hs + lam * np.eye(theta.size), gs) / d
                trial = np.clip(theta + step, lo, hi)
                ev_t = self.residual(trial)
                if ev_t.cost < ev.cost:
                    improved = True
                    break
                lam *= 10.0
            if not improved:
                success, message = True, "no decrease of the cost along the steepest descent"
                break
            decrease = ev.cost - ev_t.cost
            moved = float(np.max(np.abs(trial - theta)))
            theta, ev = trial, ev_t
            lam = max(lam / 10.0, 1e-9)
            J = self.jacobian(theta, ev)
            if decrease <= 1e-10 * ev.cost and moved <= 1e-8:
                success, message = True, "converged (cost and step)"
                break
            pred = gauss_newton_prediction(ev.vector, J)[0]
            if ev.cost - pred <= 1e-12 * max(ev.cost, np.finfo(float).tiny):
                success, message = True, "converged (no further decrease predicted)"
                break
        at_bound = [int(i) for i in np.flatnonzero((theta - lo < 1e-6) | (hi - theta < 1e-6))]
        return FitOutcome(theta, ev, J, self.nfev - nfev0, success, message, at_bound)


def gauss_newton_prediction(r: np.ndarray, J: np.ndarray) -> tuple[float, np.ndarray]:
    """Cost after one Gauss-Newton step and the step, ``r^T r - r^T J (J^T J)^+ J^T r``.

    Parameters
    ----------
    r : numpy.ndarray, shape (n,)
        Residuals.
    J : numpy.ndarray, shape (n, q)
        Their Jacobian.

    Returns
    -------
    cost : float
        Predicted cost at the minimum of the linearised problem.
    step : numpy.ndarray, shape (q,)
        The step (minus the least-squares solution of ``J step = -r``).
    """
    H = J.T @ J
    g = J.T @ r
    d = np.sqrt(np.maximum(np.diag(H), np.finfo(float).tiny))
    Hs = H / np.outer(d, d)
    step = -np.linalg.lstsq(Hs, g / d, rcond=1e-12)[0] / d
    # cost of r + J step, without forming it: r^T r + 2 g^T step + step^T H step
    return float(r @ r + 2.0 * g @ step + step @ H @ step), step

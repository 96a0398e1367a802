"""The quality of the parameters and of the balance, as the force estimate sees them.

Parameters written by ``myochain identify`` carry their standard errors (``K_se``,
``L_se``, optionally the 10 x 10 ``covariance`` of ``log K, log L``) and a verdict
(``diagnostics.verdict``); :class:`~myochain.parameters.MuscleParameters` keeps them in
``extra``. :func:`parameter_variance` (with
:meth:`~myochain.forces.JointEstimate.add_parameter_uncertainty`) propagates them into the joint model's force
variance, linearised: the smoother is run again (same prior, intensities, noise and
steps) with each log-parameter moved by its standard error, and the differences, divided
by the moves, are the sensitivities ``J``; the added variance is ``diag(J C J')`` per
sample. Masses are taken as known.

:func:`balance_contradiction` checks that an estimate keeps the balance ``f1 + f2 + f3 +
f4 = 0`` within its sd where the balance test accepted it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["ParameterQuality", "parameter_quality", "parameter_variance", "balance_contradiction"]

#: Share of samples outside twice the sd above which the imbalance contradicts the test.
CONTRADICTION_SHARE = 0.1
#: ... when it also reaches this share of the largest nodal force's range (smaller
#: imbalances change no conclusion drawn from the forces).
CONTRADICTION_SIZE = 0.05


@dataclass(frozen=True)
class ParameterQuality:
    """What a parameter file says about its own quality.

    Attributes
    ----------
    verdict : str or None
        ``"ok"``, ``"suspect"``, ``"failed"``, or None when not stated.
    K_se, L_se : numpy.ndarray or None
        Standard errors of K (N/m) and L (N s/m), 5 each.
    covariance : numpy.ndarray or None
        10 x 10 covariance of ``log K0..K4, log L0..L4``.
    problems : list of str
        The identification's problem messages.
    """

    verdict: str | None = None
    K_se: np.ndarray | None = None
    L_se: np.ndarray | None = None
    covariance: np.ndarray | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def has_errors(self) -> bool:
        """Whether standard errors or a covariance are known."""
        return self.covariance is not None or (self.K_se is not None and self.L_se is not None)

    @property
    def source(self) -> str:
        """Which of them is used."""
        return "covariance of log K, log L" if self.covariance is not None else "K_se, L_se"

    def tendon_covariance(self, K4: float, L4: float) -> np.ndarray | None:
        """Covariance of the origin tendon's ``K4`` (N/m) and ``L4`` (N s/m), 2 x 2, or
        None without errors (for :func:`~myochain.forces.balance.balance_test`).

        Parameters
        ----------
        K4, L4 : float
            Their values (the covariance of ``log K``, ``log L`` is scaled by them,
            linearised).

        Returns
        -------
        numpy.ndarray or None
        """
        if self.covariance is not None:
            J = np.diag([float(K4), float(L4)])
            return J @ self.covariance[np.ix_([4, 9], [4, 9])] @ J
        if self.K_se is not None and self.L_se is not None:
            return np.diag([float(self.K_se[4]) ** 2, float(self.L_se[4]) ** 2])
        return None

    def warning(self) -> str:
        """One plain line on a flagged verdict.

        Returns
        -------
        str
        """
        first = f": {self.problems[0]}" if self.problems else ""
        return (
            f"the parameters were flagged {self.verdict!r} by their identification{first}; "
            "forces from them inherit the problem (see the identification's diagnostics)"
        )


def _vector(v: object, n: int) -> np.ndarray | None:
    if v is None:
        return None
    try:
        a = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (n,) and np.all(np.isfinite(a)) and np.all(a >= 0) else None


def parameter_quality(obj: Any) -> ParameterQuality:
    """The quality fields of a parameter set (none for a plain one).

    Parameters
    ----------
    obj : MuscleParameters, Muscle or other
        Parameters as given to :func:`~myochain.forces.invert`.

    Returns
    -------
    ParameterQuality
        Fields that are absent or malformed are None.
    """
    params = getattr(obj, "params", obj)
    extra = getattr(params, "extra", None)
    if not isinstance(extra, dict):
        return ParameterQuality()
    diag = extra.get("diagnostics") if isinstance(extra.get("diagnostics"), dict) else {}
    verdict = diag.get("verdict")
    problems = [
        str(p.get("message", "")) for p in diag.get("problems", []) or [] if isinstance(p, dict)
    ]
    cov = extra.get("covariance")
    C = None
    if cov is not None:
        try:
            C = np.asarray(cov, dtype=float)
        except (TypeError, ValueError):
            C = None
        if C is not None and (C.shape != (10, 10) or not np.all(np.isfinite(C))):
            C = None
    return ParameterQuality(
        verdict=verdict if isinstance(verdict, str) else None,
        K_se=_vector(extra.get("K_se"), 5),
        L_se=_vector(extra.get("L_se"), 5),
        covariance=C,
        problems=problems,
    )


def parameter_variance(
    muscle: Any,
    quality: ParameterQuality,
    t: np.ndarray,
    markers: np.ndarray,
    P_ext: np.ndarray,
    est: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """Sensitivities of the joint model's nodal forces to the parameters, and their covariance.

    Parameters
    ----------
    muscle : Muscle
        The model the estimate was made with.
    quality : ParameterQuality
        Its standard errors (:attr:`ParameterQuality.has_errors`).
    t, markers, P_ext : numpy.ndarray
        The record.
    est : JointEstimate
        The estimate.

    Returns
    -------
    jacobian : numpy.ndarray, shape (10, 4, N)
        Sensitivities to ``log K0..K4, log L0..L4`` (N), linearised (see the module notes).
    cov : numpy.ndarray, shape (10, 10)
        Covariance of ``log K, log L``; the added variance is ``diag(J C J')``.
    """
    from ..model import Muscle
    from ..parameters import MuscleParameters
    from .joint import resmooth

    p = muscle.params
    K, L, m = (np.asarray(v, dtype=float) for v in (p.K, p.L, p.m))
    logp = np.log(np.concatenate([K, L]))
    if quality.covariance is not None:
        C = quality.covariance
    else:
        rel = np.concatenate([quality.K_se / K, quality.L_se / L])
        C = np.diag(rel**2)
    sd = np.sqrt(np.clip(np.diag(C), 0.0, None))
    N = est.forces.shape[1]
    Jac = np.zeros((10, 4, N))
    # the reference: the same smoother with the muscle as given (not est.forces, which
    # add the mean over the steps' times and, where two priors are averaged, the other's)
    base = resmooth(muscle, t, markers, P_ext, est)
    for j in np.flatnonzero(sd > 0):
        lp = logp.copy()
        lp[j] += sd[j]
        v = np.exp(lp)
        moved = Muscle(MuscleParameters(K=v[:5], L=v[5:], m=m))
        Jac[j] = (resmooth(moved, t, markers, P_ext, est) - base) / sd[j]
    return Jac, C


def balance_contradiction(est: Any) -> str | None:
    """A plain line when the estimate breaks the balance the test accepted, else None.

    Parameters
    ----------
    est : JointEstimate
        The joint estimate.

    Returns
    -------
    str or None
        When ``|f1 + f2 + f3 + f4|`` exceeds twice its sd on more than
        :data:`CONTRADICTION_SHARE` of the samples and reaches :data:`CONTRADICTION_SIZE`
        of the largest range of a nodal force.
    """
    r = est.forces.sum(axis=0)
    sd = np.sqrt(np.clip(est.variance(np.ones(4))[0], 0.0, None))
    out = np.abs(r) > 2 * sd
    span = float(np.max(np.ptp(est.forces, axis=1)))
    if out.mean() <= CONTRADICTION_SHARE or np.abs(r).max() < CONTRADICTION_SIZE * span:
        return None
    return (
        "the balance test accepts balanced forces, but the estimate's imbalance f1+f2+f3+f4 "
        f"exceeds twice its sd on {100 * out.mean():.0f} % of the samples (up to "
        f"{np.abs(r).max():.3g} N): the forces are less certain than the test suggests"
    )

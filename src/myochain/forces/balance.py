"""Consistency test of the balanced model (eq. 5; the documentation's numerical notes, what the motion determines).

Eq. 5 has a solution iff the imbalance ``r = f1 + f2 + f3 + f4`` vanishes. Summing the five
equations of eq. 6, the inner springs cancel and

    r(t) = sum_k m_k a_k + L4 v4 + K4 x4 + P_ext,

the tendon forces balanced once inertia is counted. The test averages ``r`` over spans of
the record with a Hann window ``w`` (which vanishes with its slope at both ends of a
span), and integrates by parts so that only the markers enter (weak form):

    int w r dt = sum_k m_k int w'' x_k dt - L4 int w' x4 dt + K4 int w x4 dt + int w P_ext dt.

The span statistic ``r_bar = int w r / int w`` (N) is then linear in the raw markers, so
its standard error follows exactly from the marker noise ``sigma`` (white, known or
estimated from the data): ``z = r_bar / se`` is standard normal for balanced forces.
Each span gets a verdict at level ``alpha`` (two-sided); the record as a whole is judged
by ``sum z^2 ~ chi^2(n_spans)``. ``P_ext`` is taken as exact and held over each interval.

With exact derivatives (noise-free data) ``r`` is evaluated sample by sample instead and
the spread floor is ``rtol`` times the force scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.stats

from .._validation import as_signals, check_time_grid
from ..errors import ParameterError
from ..model import Muscle, as_muscle
from ..parameters import N_PARTS, MuscleParameters

__all__ = [
    "BalanceSpan",
    "BalanceTest",
    "balance_test",
    "complete_stretch",
    "imbalance",
    "MIN_STRETCH",
]


def imbalance(
    muscle: Muscle | MuscleParameters,
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    P_ext: np.ndarray,
) -> np.ndarray:
    """Pointwise imbalance ``f1 + f2 + f3 + f4`` from kinematics.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    x, v, a : numpy.ndarray, shape (5, N)
        Displacements (m), velocities (m/s) and accelerations (m/s^2).
    P_ext : numpy.ndarray, shape (N,)
        External force in N.

    Returns
    -------
    numpy.ndarray, shape (N,)
        ``sum_k m_k a_k + L4 v4 + K4 x4 + P_ext`` in N (zero for balanced forces).

    Raises
    ------
    ParameterError
        If an array is not finite or has the wrong shape.
    """
    muscle = as_muscle(muscle)
    x = as_signals(x, "x", rows=N_PARTS)
    N = x.shape[1]
    v = as_signals(v, "v", rows=N_PARTS, samples=N)
    a = as_signals(a, "a", rows=N_PARTS, samples=N)
    P_ext = as_signals(P_ext, "P_ext", samples=N)
    m = muscle.params.m
    K4, L4 = muscle.params.K[4], muscle.params.L[4]
    return m @ a + L4 * v[4] + K4 * x[4] + P_ext


@dataclass(frozen=True)
class BalanceSpan:
    """Verdict on one span: ``t_start``, ``t_end`` (s), ``statistic`` (N), ``se`` (N), ``z``,
    ``p_value`` and ``balanced`` (True when ``|z|`` is below the threshold)."""

    t_start: float
    t_end: float
    statistic: float
    se: float
    z: float
    p_value: float
    balanced: bool


@dataclass(frozen=True)
class BalanceTest:
    """Result of :func:`balance_test`.

    Attributes
    ----------
    spans : list of BalanceSpan
        Per-span verdicts.
    alpha : float
        Significance level.
    threshold : float
        ``|z|`` threshold per span (two-sided normal quantile at ``alpha``).
    chi2 : float
        ``sum z^2`` over the spans.
    p_value : float
        Of ``chi2`` under balance (chi^2 with one degree of freedom per span).
    noise_sd : float
        Marker noise sd used (m); 0 for the pointwise route.
    method : str
        ``"weak form"`` (markers only) or ``"pointwise"`` (exact derivatives).
    detectable : float
        The reach of the test (N): the imbalance, the same in every span, that it rejects
        with probability 1/2 (the noncentral chi^2 of the spans' statistic at
        noncentrality ``delta^2 1' Sigma^-1 1``, ``Sigma`` the spans' covariance). A test
        on a short stretch accepts imbalances far larger than the noise of one span.
    """

    spans: list[BalanceSpan]
    alpha: float
    threshold: float
    chi2: float
    p_value: float
    noise_sd: float
    method: str
    detectable: float

    @property
    def balanced(self) -> bool:
        """Whether the record is consistent with balanced forces at level ``alpha``."""
        return bool(self.p_value >= self.alpha)

    def __str__(self) -> str:
        verdict = "consistent with" if self.balanced else "rejects"
        # what an accepted test cannot vouch for: the inner coefficients do not enter it
        untested = (
            f"; it would detect an imbalance of {self.detectable:.3g} N in every span half "
            "the time; it depends on K4, L4 and the masses only: errors in K0..K3, L0..L3 "
            "change the forces without a sign here"
            if self.balanced
            else ""
        )
        lines = [
            f"Balanced-model test ({self.method}, marker noise {self.noise_sd:.3g} m): "
            f"chi2 = {self.chi2:.3g} on {len(self.spans)} spans, p = {self.p_value:.3g}: "
            f"{verdict} balanced forces at alpha = {self.alpha:g}{untested}"
        ]
        for s in self.spans:
            lines.append(
                f"  {s.t_start:8.4f}-{s.t_end:8.4f} s: r = {s.statistic:+.4g} N "
                f"(se {s.se:.3g}), z = {s.z:+.2f} -> {'balanced' if s.balanced else 'UNBALANCED'}"
            )
        return "\n".join(lines)

    def to_pandas(self):  # noqa: ANN201
        """One row per span."""
        import pandas as pd

        return pd.DataFrame([s.__dict__ for s in self.spans])


#: Shortest stretch without missing markers (s) that the balance test is run on.
MIN_STRETCH = 0.2


def complete_stretch(t: np.ndarray, markers: np.ndarray) -> tuple[int, int] | None:
    """The longest stretch of samples where no marker is missing.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times in s.
    markers : numpy.ndarray, shape (5, N)
        Marker displacements; NaN marks a missing sample.

    Returns
    -------
    (int, int) or None
        ``(first, last + 1)`` of the longest stretch (the first of equal ones), or None
        when it lasts less than :data:`MIN_STRETCH`.
    """
    ok = np.all(np.isfinite(np.asarray(markers, dtype=float)), axis=0).astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok, [0]])))
    runs = list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
    if not runs:
        return None
    a, b = max(runs, key=lambda ab: ab[1] - ab[0])
    return (int(a), int(b)) if t[b - 1] - t[a] >= MIN_STRETCH else None


def _span_edges(t: np.ndarray, span: float) -> list[tuple[int, int]]:
    """Sample ranges of ``round(duration / span)`` equal spans covering the record."""
    n = max(1, int(round((t[-1] - t[0]) / span)))
    edges = np.searchsorted(t, np.linspace(t[0], t[-1], n + 1), side="left")
    edges[-1] = t.size - 1
    out = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    if min(b - a for a, b in out) < 8:
        raise ParameterError(
            f"span must hold at least 9 samples; {span} s is too short at this sampling rate"
        )
    return out


def balance_test(
    muscle: Muscle | MuscleParameters,
    t: np.ndarray,
    markers: np.ndarray,
    P_ext: np.ndarray,
    *,
    noise_sd: float | None = None,
    span: float = 0.1,
    alpha: float = 0.01,
    derivatives: tuple[np.ndarray, np.ndarray] | None = None,
    rtol: float = 1e-6,
    tendon_cov: object = None,
) -> BalanceTest:
    """Test whether the recording is consistent with balanced internal forces (eq. 5).

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model.
    t : numpy.ndarray, shape (N,)
        Uniform sample times in s.
    markers : numpy.ndarray, shape (5, N)
        Marker displacements ``x0..x4`` in m (no NaN).
    P_ext : numpy.ndarray, shape (N,)
        External force in N.
    noise_sd : float, optional
        Marker noise sd in m; estimated from the second differences of the markers (median
        absolute deviation) when omitted.
    span : float
        Span length in s (the record is cut into spans of about this length).
    alpha : float
        Significance level, in (0, 1).
    derivatives : (v, a), optional
        Exact velocities (m/s) and accelerations (m/s^2), 5 x N: then the pointwise route.
    rtol : float
        Pointwise route: spread floor relative to the force scale.
    tendon_cov : array_like, shape (2, 2), optional
        Covariance of the origin tendon's ``K4`` (N/m) and ``L4`` (N s/m), the only
        coefficients the statistic depends on besides the masses (taken as exact): from
        the identification's standard errors. An error of ``(dK4, dL4)`` shifts every
        span's statistic by ``g_i' (dK4, dL4)``, the same error in every span: the span
        statistics then have the covariance ``diag(se_i^2) + G C G'``, their sd (and each
        span's ``se``) includes it, and the record's statistic is ``z' Sigma^-1 z`` on
        the spans (chi^2 with one degree of freedom per span). Without it, parameters 2 %
        off reject balanced forces in some records and 5 % off in almost all (figure C,
        1 kHz, 0.02 mm).

    Returns
    -------
    BalanceTest

    Raises
    ------
    ParameterError
        If an array has the wrong shape or missing samples, or an option is out of range.
    TimeGridError
        If ``t`` is not uniform and increasing.
    """
    muscle = as_muscle(muscle)
    if not (0 < alpha < 1):
        raise ParameterError(f"alpha must lie in (0, 1), got {alpha!r}")
    if not (np.isfinite(span) and span > 0):
        raise ParameterError(f"span must be finite and positive (s), got {span!r}")
    t, dt = check_time_grid(t)
    N = t.size
    markers = as_signals(markers, "markers", rows=N_PARTS, samples=N, allow_nan=True)
    if np.isnan(markers).any():
        raise ParameterError(
            "markers have missing samples (NaN); the balance test needs complete markers"
        )
    P_ext = as_signals(P_ext, "P_ext", samples=N)
    if derivatives is not None:
        if not (isinstance(derivatives, (tuple, list)) and len(derivatives) == 2):
            raise ParameterError(
                "derivatives must be a pair (v, a) of (5, N) arrays in m/s and m/s^2"
            )
        derivatives = (
            as_signals(derivatives[0], "derivatives[0] (v)", rows=N_PARTS, samples=N),
            as_signals(derivatives[1], "derivatives[1] (a)", rows=N_PARTS, samples=N),
        )
    m = muscle.params.m
    K4, L4 = muscle.params.K[4], muscle.params.L[4]
    C = None
    if tendon_cov is not None:
        C = np.asarray(tendon_cov, dtype=float)
        if (
            C.shape != (2, 2)
            or not np.all(np.isfinite(C))
            or np.any(np.linalg.eigvalsh(C) < -1e-12 * np.abs(C).max())
        ):
            raise ParameterError(
                "tendon_cov must be a finite positive semi-definite 2 x 2 covariance of "
                f"(K4 in N/m, L4 in N s/m), got {np.shape(tendon_cov)}"
            )
    threshold = float(scipy.stats.norm.isf(alpha / 2))
    spans = []
    stats, ses, grads = [], [], []
    if derivatives is not None:
        method = "pointwise"
        v, a = derivatives
        r = imbalance(muscle, markers, v, a, P_ext)
        scale = max(np.abs(P_ext).max(), np.abs(muscle.stiffness_matrix @ markers).max(), 1e-300)
        sigma = 0.0
    else:
        method = "weak form"
        if noise_sd is None:
            from .joint import _noise_guess

            sigma = _noise_guess(markers)
        else:
            if not (np.isfinite(noise_sd) and noise_sd >= 0):
                raise ParameterError(f"noise_sd must be finite and >= 0 (m), got {noise_sd!r}")
            sigma = float(noise_sd)
        scale = max(np.abs(P_ext).max(), 1e-300)
    for i, j in _span_edges(t, span):
        tt = t[i : j + 1]
        T = tt[-1] - tt[0]
        u = (tt - tt[0]) / T
        w = np.sin(np.pi * u) ** 2
        trap = np.full(tt.size, dt)
        trap[[0, -1]] = dt / 2
        norm = T / 2  # int w dt
        x4 = markers[4, i : j + 1]
        if method == "pointwise":
            stat = float(np.sum(trap * w * r[i : j + 1]) / norm)
            se = rtol * scale
            # d stat / d(K4, L4): the span averages of x4 and v4
            v4 = derivatives[0][4, i : j + 1]
            grads.append([np.sum(trap * w * x4) / norm, np.sum(trap * w * v4) / norm])
        else:
            w1 = np.pi / T * np.sin(2 * np.pi * u)
            w2 = 2 * np.pi**2 / T**2 * np.cos(2 * np.pi * u)
            coef = np.outer(m, w2 * trap)  # weights of x0..x4
            coef[4] += (K4 * w - L4 * w1) * trap
            # int w P_ext under a zero-order hold: exact integrals of w over each interval.
            Wint = T * (u / 2 - np.sin(2 * np.pi * u) / (4 * np.pi))
            stat = float(
                (np.sum(coef * markers[:, i : j + 1]) + np.sum(P_ext[i:j] * np.diff(Wint))) / norm
            )
            se = max(sigma * float(np.sqrt(np.sum(coef**2))) / norm, rtol * scale)
            # d stat / d(K4, L4) (weak form: int w v4 = -int w' x4)
            grads.append([np.sum(trap * w * x4) / norm, -np.sum(trap * w1 * x4) / norm])
        stats.append(stat)
        ses.append(se)
        spans.append((float(tt[0]), float(tt[-1])))
    stat_v, se_v = np.array(stats), np.array(ses)
    Sigma = np.diag(se_v**2)
    if C is not None:
        G = np.array(grads)
        Sigma = Sigma + G @ C @ G.T
    sd = np.sqrt(np.diag(Sigma))
    z = stat_v / sd
    out = []
    for (t0, t1), st, s_i, z_i in zip(spans, stat_v, sd, z, strict=True):
        p = float(2 * scipy.stats.norm.sf(abs(z_i)))
        out.append(BalanceSpan(t0, t1, float(st), float(s_i), float(z_i), p, abs(z_i) <= threshold))
    if C is None:
        chi2 = float(np.sum(z**2))
    else:  # the spans share the parameters' error: Mahalanobis distance
        Lc = np.linalg.cholesky(Sigma)
        u = np.linalg.solve(Lc, stat_v)
        chi2 = float(u @ u)
    p_all = float(scipy.stats.chi2.sf(chi2, df=len(out)))
    return BalanceTest(out, alpha, threshold, chi2, p_all, sigma, method, _reach(Sigma, alpha))


def _reach(Sigma: np.ndarray, alpha: float) -> float:
    """:attr:`BalanceTest.detectable` for spans of covariance ``Sigma`` (N^2) at level
    ``alpha``."""
    n = Sigma.shape[0]
    ones = np.ones(n)
    info = float(ones @ np.linalg.solve(Sigma, ones))  # 1/N^2
    crit = float(scipy.stats.chi2.isf(alpha, df=n))
    if scipy.stats.chi2.sf(crit, df=n) >= 0.5:  # (alpha of 1/2 or more: any imbalance)
        return 0.0

    def half(nc: float) -> float:
        return float(scipy.stats.ncx2.sf(crit, df=n, nc=nc)) - 0.5

    top = 2.0 * crit + 10.0  # ncx2's median exceeds crit there
    lam = scipy.optimize.brentq(half, 1e-12, top, xtol=1e-10, rtol=1e-10)
    return float(np.sqrt(lam / info))

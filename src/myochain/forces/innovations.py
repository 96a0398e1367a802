"""Model/data mismatch checks on the joint filter's innovations.

With the right muscle and noise level, the innovations ``e_k`` of the steady-state filter
are white with covariance ``S``. Two checks per marker, on the innovations after the
filter's start-up (the first :data:`SKIP` samples):

* **scale**: ``mean(e_i^2) / S_ii``, whose sampling sd is ``sqrt(2 / n)``; a ratio outside
  its two-sided chi^2 interval (level ``alpha`` per marker, Bonferroni over the five)
  means the marker moves differently than the model allows (wrong K, L or m, a marker on
  the wrong node, noise unlike the others);
* **whiteness**: the Ljung-Box statistic of the standardised innovations over
  :data:`LAGS` lags (chi^2 with ``LAGS`` degrees of freedom), at the same level: a
  correlated innovation is a slow error the model does not explain (wrong parameters, a
  force the prior cannot follow, drift in the markers faster than the forces' prior
  follows: a slow drift of one marker is a slow balanced force pattern to the joint
  model, which absorbs it without a sign here).

A marker is named only when its test rejects *and* the effect is large enough to matter:
a scale ratio at least :data:`SCALE_EFFECT` away from one, or a root-mean-square
autocorrelation over the lags of at least :data:`WHITE_EFFECT`. With many samples the
tests alone find misfits too small to bear on the forces: on a clean 50 s record at 1 kHz
(the true parameters, forces within 1-2 %) one marker had a ratio of 1.08 and an
autocorrelation of 0.07, far beyond chi^2 there. The causes the line names are larger:
on 0.5 s records, K and L 5 % off give autocorrelations of 0.07-0.18 at the markers next
to the insertion, 10 % off give 0.10-0.44 and ratios of 1.29-1.54 (0.036-0.053 and
0.91-1.04 with the right parameters).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.stats

__all__ = [
    "InnovationCheck",
    "check_innovations",
    "SKIP",
    "LAGS",
    "SCALE_EFFECT",
    "WHITE_EFFECT",
]

#: Samples left out at the start (the filter's start-up).
SKIP = 50
#: Lags of the whiteness statistic.
LAGS = 20
#: Smallest departure of a scale ratio from one that is reported (see the module notes).
SCALE_EFFECT = 0.25
#: Smallest root-mean-square autocorrelation over :data:`LAGS` lags that is reported.
WHITE_EFFECT = 0.1


@dataclass(frozen=True)
class InnovationCheck:
    """Scale and whiteness of the innovations per marker.

    Attributes
    ----------
    scale_ratio : numpy.ndarray, shape (5,)
        ``mean(e^2) / S_ii`` per marker (1 when the model fits).
    scale_p : numpy.ndarray, shape (5,)
        Two-sided p-values of the scale ratios.
    whiteness : numpy.ndarray, shape (5,)
        Ljung-Box statistics.
    whiteness_p : numpy.ndarray, shape (5,)
        Their p-values.
    alpha : float
        Level per check over the five markers (Bonferroni).
    autocorrelation : numpy.ndarray, shape (5,)
        Root-mean-square autocorrelation of the standardised innovations over the lags
        (about ``1 / sqrt(n)`` when they are white).
    """

    scale_ratio: np.ndarray
    scale_p: np.ndarray
    whiteness: np.ndarray
    whiteness_p: np.ndarray
    alpha: float
    autocorrelation: np.ndarray

    def _flagged(self) -> tuple[list[int], list[int]]:
        """The markers whose scale, and whose whiteness, test rejects with an effect that
        matters (see the module notes)."""
        lim = self.alpha / self.scale_ratio.size
        rho = self.autocorrelation
        scale = [
            i
            for i in range(self.scale_ratio.size)
            if self.scale_p[i] < lim and abs(self.scale_ratio[i] - 1.0) >= SCALE_EFFECT
        ]
        white = [
            i
            for i in range(self.scale_ratio.size)
            if self.whiteness_p[i] < lim and rho[i] >= WHITE_EFFECT
        ]
        return scale, white

    @property
    def ok(self) -> bool:
        """Whether no marker is named (both checks pass, or their effect is too small to
        matter)."""
        scale, white = self._flagged()
        return not scale and not white

    def warning(self) -> str | None:
        """One plain line naming the markers and the likely cause, or None.

        Returns
        -------
        str or None
        """
        bad_scale, bad_white = self._flagged()
        if not bad_scale and not bad_white:
            return None
        if not bad_white and all(self.scale_ratio[i] < 1 for i in bad_scale):
            return (
                "innovations smaller than the filter predicts at "
                + ", ".join(f"x{i} ({self.scale_ratio[i]:.2g}x)" for i in bad_scale)
                + ": it expects more marker noise or faster forces than these markers show "
                "(a coarse sampling rate for the forces' prior, or a noise sd given too "
                "large); the bands are then wider than the errors"
            )
        parts = []
        if bad_scale:
            parts.append(
                "innovation scale off at "
                + ", ".join(f"x{i} ({self.scale_ratio[i]:.2g}x)" for i in bad_scale)
            )
        if bad_white:
            parts.append("correlated innovations at " + ", ".join(f"x{i}" for i in bad_white))
        if not bad_scale:  # white noise of the right size, a slow error left in it
            return (
                parts[0] + ": the model does not follow these markers; likely causes are "
                "forces that change in a way their prior lags behind (the bands may then miss "
                "while they change), wrong K or L (check the identification's diagnostics), "
                "or a marker on the wrong node or drifting"
            )
        return (
            "; ".join(parts) + ": the model does not explain these markers; likely causes are "
            "wrong K or L (check the identification's diagnostics), a marker on the wrong "
            "node or drifting, or forces faster than the prior follows"
        )


def check_innovations(
    innovations: np.ndarray, S: np.ndarray, alpha: float = 0.01
) -> InnovationCheck:
    """Scale and whiteness checks of a filter's innovations (see the module notes).

    Parameters
    ----------
    innovations : numpy.ndarray, shape (5, N)
        Innovations (m; NaN where a marker is missing).
    S : numpy.ndarray, shape (5, 5)
        Their steady-state covariance (m^2).
    alpha : float
        Family-wise level over the five markers, per check.

    Returns
    -------
    InnovationCheck
    """
    E = np.asarray(innovations, dtype=float)[:, SKIP:]
    p = E.shape[0]
    ratio = np.empty(p)
    sp = np.empty(p)
    Q = np.empty(p)
    qp = np.empty(p)
    rho = np.zeros(p)
    for i in range(p):
        z = E[i] / np.sqrt(S[i, i])
        z = z[np.isfinite(z)]
        n = z.size
        if n <= LAGS + 2:
            ratio[i], sp[i], Q[i], qp[i] = 1.0, 1.0, 0.0, 1.0
            continue
        ss = float(z @ z)
        ratio[i] = ss / n
        c = scipy.stats.chi2.cdf(ss, n)
        sp[i] = 2 * min(c, 1 - c)
        zc = z - z.mean()
        denom = float(zc @ zc)
        r = np.array([zc[:-k] @ zc[k:] / denom for k in range(1, LAGS + 1)])
        Q[i] = n * (n + 2) * np.sum(r**2 / (n - np.arange(1, LAGS + 1)))
        qp[i] = scipy.stats.chi2.sf(Q[i], LAGS)
        rho[i] = float(np.sqrt(np.mean(r**2)))
    return InnovationCheck(ratio, sp, Q, qp, float(alpha), rho)

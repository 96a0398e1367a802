"""The criterion of ``model="select"``: held-out prediction.

Every candidate model is fitted twice per marker: once to the even-indexed samples with
the odd ones removed (set missing), once to the odd-indexed samples with the even ones
removed. Each fit predicts the samples it did not see, as the Gaussian ``N(m_k, s_k)``
with ``m_k, v_k`` the smoothed position mean and variance at the removed sample, ``r``
the measurement variance and ``s_k = v_k + r``. The score of a model is the sum of the
log predictive densities of all removed samples over both halves and all markers (in
nats). Every model keeps the measurement variance fitted to the whole record, so that
all of them are judged against the same noise level. The adaptive model fits its
interval intensities to each half anew (they never see the samples they are judged on);
a stationary model keeps its one intensity fitted to the whole record (fitting it to the
held-out samples too gains it about a nat).

**The adaptive model unless the data say otherwise** (:func:`prefer_adaptive`). The
adaptive model contains the stationary white-snap model (every interval at one
intensity) and its fit starts there; where a record has no transient its intensities
stay close to that one, and its estimate close to the stationary ones. The two ways of
being wrong are not alike: on 104 simulated transients (impacts, load steps, releases at
200 Hz to 1 kHz, 0.05-1 % noise) the best stationary model, in hindsight, was worse than
the adaptive model by up to 19.6 points of acceleration %RMSE and better on 9 (by up to
10.4, a load step buried in 1 % noise); on smooth records (sines, Pezzack's record) the
adaptive model lost at most 0.3 points. So it is kept unless a stationary model predicts
the held-out samples better by more than :data:`PREFERENCE_SE` standard errors of the
paired difference (the sum of the pointwise differences of the log densities, its
standard error ``sqrt(n) sd(d)`` from the spread of those differences).

Otherwise the estimate is the average of the models with weights ``exp(score - max
score)`` (normalised; pseudo Bayesian model averaging): a model ahead by a few nats takes
practically all the weight, a near tie is averaged, and the spread between the models
enters the variance. A model that follows noise, or one that blurs a burst, predicts the
removed neighbours badly.

The weights are meant over *distinguishable predictions*. Two candidates can make
practically the same held-out predictions (white jerk and constant acceleration do on
most records: their means differ by a part in a million of the noise) and still differ
in acceleration; counted as two models they would double the prior weight of that one
prediction against the others. So candidates are first grouped (:func:`prediction_groups`)
by the Jeffreys divergence of their predictive Gaussians summed over all predicted
samples, ``D = sum (s_a - s_b)^2 / (2 s_a s_b) + (m_a - m_b)^2 (1/s_a + 1/s_b) / 2``:
the expected log Bayes factor for the true one of the two, were one of them true, is
``D / 2``. A pair with ``D`` below :data:`SAME_PREDICTION` (0.1 nat: whichever model
were true, such a record would hand it less than a twentieth of a nat, far below the
sampling spread of the scores, about a nat or more) is one prediction. A group takes the
weight of the best score among its members (``exp(score - max score)`` as above) and
shares it equally among them (the data give no reason to prefer one). No threshold other
than this one and no setting; the rule is fixed in advance.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from .pool import map_threads

__all__ = [
    "held_out_log_densities",
    "prefer_adaptive",
    "ahead_of_adaptive",
    "PREFERENCE_SE",
    "held_out_predictions",
    "prediction_groups",
    "selection_weights",
    "CANDIDATES",
    "SAME_PREDICTION",
]

#: The models ``model="select"`` compares.
CANDIDATES: tuple[str, ...] = ("white-jerk", "constant-acceleration", "white-snap", "adaptive")
#: Jeffreys divergence (nats, summed over the predicted samples) below which two
#: candidates make one prediction.
SAME_PREDICTION = 0.1
#: Standard errors of the paired held-out difference by which a stationary model must
#: predict better than the adaptive model to be weighed against it.
PREFERENCE_SE = 2.0


def held_out_predictions(
    z: np.ndarray, fit: Callable[[np.ndarray, int], tuple[np.ndarray, np.ndarray, float]]
) -> tuple[np.ndarray, np.ndarray]:
    """Predictive mean and variance of every sample from a fit to the other half.

    Parameters
    ----------
    z : numpy.ndarray, shape (N,)
        Marker samples in m (NaN = missing; missing samples are not predicted).
    fit : callable
        ``fit(z_half, first) -> (mean, variance, r)``: smoothed position means (m) and
        variances (m^2) at every sample, shape (N,), and the measurement variance (m^2)
        fitted to ``z_half`` (``z`` with every sample but ``first, first + 2, ...`` set to
        NaN; ``first`` is 0 or 1).

    Returns
    -------
    mean, variance : numpy.ndarray, shape (N,)
        Predictive mean (m) and variance (m^2, the smoothed variance plus ``r``) of each
        odd sample from the even ones and of each even sample from the odd ones; NaN at
        the missing samples.
    """
    idx = np.arange(z.size)

    def half(parity: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        kept = idx % 2 == parity
        mean, var, r = fit(np.where(kept, z, np.nan), parity)
        return ~kept & ~np.isnan(z), mean, var + r

    m, s = np.full(z.size, np.nan), np.full(z.size, np.nan)
    # The two halves are fitted independently.
    for test, mean, s2 in map_threads(half, 2, z.size):
        m[test], s[test] = mean[test], s2[test]
    return m, s


def held_out_log_densities(z: np.ndarray, mean: np.ndarray, variance: np.ndarray) -> np.ndarray:
    """Log predictive density (nats) of each sample from :func:`held_out_predictions`.

    Parameters
    ----------
    z : numpy.ndarray, shape (N,)
        Marker samples in m (NaN = missing).
    mean, variance : numpy.ndarray, shape (N,)
        Predictive means (m) and variances (m^2), NaN where not predicted.

    Returns
    -------
    numpy.ndarray, shape (N,)
        ``log N(z_k; mean_k, variance_k)``; NaN where a sample is missing or not predicted.
    """
    out = np.full(z.shape, np.nan)
    ok = ~np.isnan(mean) & ~np.isnan(z)
    s2 = variance[ok]
    out[ok] = -0.5 * (np.log(2 * np.pi * s2) + (z[ok] - mean[ok]) ** 2 / s2)
    return out


def prefer_adaptive(
    pointwise: Mapping[str, np.ndarray], adaptive: str = "adaptive"
) -> tuple[bool, dict[str, tuple[float, float]]]:
    """Whether the adaptive model is kept: no other candidate predicts clearly better.

    Parameters
    ----------
    pointwise : mapping of str to numpy.ndarray
        Per candidate, the :func:`held_out_log_densities` of all markers, concatenated in
        the same order for every candidate (nats; NaN where not predicted).
    adaptive : str
        The adaptive candidate's name.

    Returns
    -------
    keep : bool
        True if ``adaptive`` is a candidate and no other one predicts better by more than
        :data:`PREFERENCE_SE` standard errors; False otherwise.
    margins : dict of str to (float, float)
        For every other candidate, the sum of its pointwise log densities minus the
        adaptive model's over the samples both predict, and that sum's standard error
        ``sqrt(n) * sd`` of the pointwise differences (nats); empty without ``adaptive``.
    """
    if adaptive not in pointwise:
        return False, {}
    ref = np.asarray(pointwise[adaptive], dtype=float)
    margins: dict[str, tuple[float, float]] = {}
    for name, lp in pointwise.items():
        if name == adaptive:
            continue
        d = np.asarray(lp, dtype=float) - ref
        d = d[~np.isnan(d)]
        se = float(np.sqrt(d.size) * np.std(d)) if d.size > 1 else float("inf")
        margins[name] = (float(np.sum(d)), se)
    return not ahead_of_adaptive(margins), margins


def ahead_of_adaptive(margins: Mapping[str, tuple[float, float]]) -> list[str]:
    """The candidates that predict better than the adaptive model by more than
    :data:`PREFERENCE_SE` standard errors.

    Parameters
    ----------
    margins : mapping of str to (float, float)
        The margins of :func:`prefer_adaptive` (nats).

    Returns
    -------
    list of str
        Their names, in the order of ``margins``; empty when the adaptive model is kept.
    """
    return [name for name, (diff, se) in margins.items() if diff > PREFERENCE_SE * se]


def _jeffreys(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> float:
    """Symmetrised Kullback-Leibler divergence of two sets of Gaussians, summed (nats)."""
    (ma, sa), (mb, sb) = a, b
    ok = ~(np.isnan(ma) | np.isnan(mb))
    ma, sa, mb, sb = ma[ok], sa[ok], mb[ok], sb[ok]
    d = (sa - sb) ** 2 / (2 * sa * sb) + 0.5 * (ma - mb) ** 2 * (1 / sa + 1 / sb)
    return float(np.sum(d))


def prediction_groups(
    predictions: Mapping[str, list[tuple[np.ndarray, np.ndarray]]],
) -> list[list[str]]:
    """Candidates grouped by practically equal held-out predictions.

    Parameters
    ----------
    predictions : mapping of str to list of (mean, variance)
        Per candidate, the :func:`held_out_predictions` of every marker (m, m^2).

    Returns
    -------
    list of list of str
        The groups, in the order of their first members: two candidates whose Jeffreys
        divergence summed over all markers is below :data:`SAME_PREDICTION` are in one
        group (and so, by chaining, are their partners).
    """
    names = list(predictions)
    group = {n: i for i, n in enumerate(names)}
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            pairs = zip(predictions[a], predictions[b], strict=True)
            if sum(_jeffreys(pa, pb) for pa, pb in pairs) < SAME_PREDICTION:
                old, new = group[b], group[a]
                group = {n: (new if g == old else g) for n, g in group.items()}
    out: dict[int, list[str]] = {}
    for n in names:
        out.setdefault(group[n], []).append(n)
    return list(out.values())


def selection_weights(scores: Mapping[str, float], groups: list[list[str]]) -> dict[str, float]:
    """Weights of the candidates: ``exp(score - max)`` per group, shared in the group.

    Parameters
    ----------
    scores : mapping of str to float
        Held-out log predictive density of every candidate (nats).
    groups : list of list of str
        :func:`prediction_groups` of the candidates.

    Returns
    -------
    dict of str to float
        Weights summing to one, in the order of ``scores``.
    """
    top = max(scores.values())
    raw: dict[str, float] = {}
    for g in groups:
        w = float(np.exp(max(scores[m] for m in g) - top))
        raw.update({m: w / len(g) for m in g})
    total = sum(raw.values())
    return {m: raw[m] / total for m in scores}

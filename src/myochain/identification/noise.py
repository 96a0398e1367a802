"""Noise level, whiteness and serial-correlation-robust covariance of fit residuals.

* :func:`difference_noise_level`: the marker noise level seen in the third differences of
  each marker, robustly (median absolute deviation), independently of any fit. White noise
  of sd ``sigma`` gives third differences of sd ``sigma sqrt(20)``; a smooth motion, a
  drift or an offset add almost nothing to them, and the few samples right after a load
  step, where they do, are outliers the median ignores.
* :func:`whiteness`: the residual autocorrelation of each marker at lags 1..h with the
  Ljung-Box statistic ``Q = n (n + 2) sum_k rho_k^2 / (n - k)``, chi-square with ``h``
  degrees of freedom for white residuals (Ljung & Box 1978).
* :func:`hac_covariance`: the sandwich covariance of least-squares estimates whose residuals
  are serially correlated, with the Bartlett kernel and the automatic bandwidth of
  Andrews (1991, AR(1) plug-in), the Newey-West estimator.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np
import scipy.fft
import scipy.stats

__all__ = [
    "difference_noise_level",
    "NoiseLevel",
    "whiteness",
    "Whiteness",
    "hac_covariance",
]

#: Order of the differences used for the noise level.
_ORDER = 3
#: 1 / Phi^-1(3/4): the median absolute deviation of a Gaussian is 0.6745 sd.
_MAD = 1.482602218505602
#: Asymptotic variance of the MAD scale estimate of iid Gaussian data, times n / sigma^2,
#: and the inflation by the correlation of neighbouring third differences (lags 1-3 of
#: their autocorrelation, -15/20, 6/20, -1/20: 1 + 2 sum rho^2).
_MAD_VARIANCE = 1.3605 * (1.0 + 2.0 * (0.75**2 + 0.3**2 + 0.05**2))


@dataclass(frozen=True)
class NoiseLevel:
    """Marker noise levels from the third differences.

    Attributes
    ----------
    sd : numpy.ndarray, shape (5,)
        Noise standard deviation of each marker, m.
    rel_se : numpy.ndarray, shape (5,)
        Approximate relative standard error of each level (``sqrt(3.1 / n)``).
    """

    sd: np.ndarray
    rel_se: np.ndarray


def difference_noise_level(Y: np.ndarray, mask: np.ndarray | None = None) -> NoiseLevel:
    """Noise level of each row of ``Y`` from its third differences (robust scale).

    Parameters
    ----------
    Y : numpy.ndarray, shape (p, N)
        Samples (m); NaN marks a missing sample.
    mask : numpy.ndarray of bool, optional
        Observed samples (default: the finite ones).

    Returns
    -------
    NoiseLevel
    """
    if mask is None:
        mask = np.isfinite(Y)
    p = Y.shape[0]
    sd = np.zeros(p)
    se = np.full(p, np.inf)
    norm = np.sqrt(comb(2 * _ORDER, _ORDER))
    for j in range(p):
        y = Y[j]
        ok = mask[j]
        d = np.diff(np.where(ok, y, 0.0), _ORDER)
        # a difference is valid when its _ORDER + 1 samples are all observed
        valid = np.convolve(ok.astype(int), np.ones(_ORDER + 1, dtype=int), "valid") == _ORDER + 1
        d = d[valid]
        if d.size < 5:
            continue
        sd[j] = _MAD * float(np.median(np.abs(d - np.median(d)))) / norm
        se[j] = np.sqrt(_MAD_VARIANCE / d.size)
    return NoiseLevel(sd, se)


@dataclass(frozen=True)
class Whiteness:
    """Residual autocorrelation of each marker and the Ljung-Box test.

    Attributes
    ----------
    lag1 : numpy.ndarray, shape (5,)
        Lag-1 autocorrelation.
    band : numpy.ndarray, shape (5,)
        Half-width of its 99 % band for white residuals (``2.576 / sqrt(n)``).
    q : numpy.ndarray, shape (5,)
        Ljung-Box statistic over ``lags`` lags.
    p_value : numpy.ndarray, shape (5,)
        Its p-value (chi-square with ``lags`` degrees of freedom).
    lags : int
        Number of lags.
    """

    lag1: np.ndarray
    band: np.ndarray
    q: np.ndarray
    p_value: np.ndarray
    lags: int


def whiteness(R: np.ndarray, mask: np.ndarray, lags: int = 20) -> Whiteness:
    """Autocorrelation of each row of the residuals and the Ljung-Box test.

    Parameters
    ----------
    R : numpy.ndarray, shape (p, N)
        Residuals (any unit); entries where ``mask`` is False are ignored.
    mask : numpy.ndarray of bool, shape (p, N)
        Observed samples; missing ones drop out of the lagged products.
    lags : int
        Number of lags of the Ljung-Box statistic.

    Returns
    -------
    Whiteness
    """
    p, N = R.shape
    h = int(max(1, min(lags, N // 5)))
    lag1 = np.zeros(p)
    q = np.zeros(p)
    n_obs = np.maximum(mask.sum(axis=1), 1)
    for j in range(p):
        ok = mask[j]
        x = np.where(ok, R[j] - (R[j][ok].mean() if ok.any() else 0.0), 0.0)
        c0 = float(x @ x) / n_obs[j]
        if c0 <= 0:
            continue
        rho = np.empty(h)
        for k in range(1, h + 1):
            pairs = max(int(np.count_nonzero(ok[k:] & ok[:-k])), 1)
            rho[k - 1] = float(x[k:] @ x[:-k]) / pairs / c0
        n = float(n_obs[j])
        lag1[j] = rho[0]
        q[j] = n * (n + 2.0) * float(np.sum(rho**2 / (n - np.arange(1, h + 1))))
    p_value = scipy.stats.chi2.sf(q, h)
    return Whiteness(lag1, 2.576 / np.sqrt(n_obs), q, p_value, h)


def hac_covariance(J: np.ndarray, r: np.ndarray, time_index: np.ndarray, n_time: int):  # noqa: ANN201
    """Newey-West covariance of least-squares estimates with serially correlated residuals.

    Parameters
    ----------
    J : numpy.ndarray, shape (n, q)
        Jacobian of the (weighted) residuals with respect to the ``q`` parameters.
    r : numpy.ndarray, shape (n,)
        The weighted residuals at the optimum.
    time_index : numpy.ndarray of int, shape (n,)
        Sample (time) index of each residual; residuals of the same instant (the markers)
        are summed into one score, so that their correlation is kept.
    n_time : int
        Number of time samples.

    Returns
    -------
    cov : numpy.ndarray, shape (q, q)
        ``(J^T J)^-1 Omega (J^T J)^-1`` with ``Omega`` the Bartlett-weighted long-run
        covariance of the scores ``J_k r_k``.
    bandwidth : int
        The Bartlett bandwidth (lags).
    """
    q = J.shape[1]
    S = np.zeros((n_time, q))
    np.add.at(S, time_index, J * r[:, None])
    # Andrews (1991) AR(1) plug-in bandwidth for the Bartlett kernel
    num = den = 0.0
    for i in range(q):
        s = S[:, i]
        a, b = s[1:], s[:-1]
        bb = float(b @ b)
        if bb <= 0:
            continue
        rho = float(np.clip((a @ b) / bb, -0.99, 0.99))
        var = float(np.mean((a - rho * b) ** 2))
        num += 4 * rho**2 * var**2 / ((1 - rho) ** 6 * (1 + rho) ** 2)
        den += var**2 / (1 - rho) ** 4
    alpha = num / den if den > 0 else 0.0
    M = int(min(n_time - 1, np.ceil(1.1447 * (alpha * n_time) ** (1.0 / 3.0))))
    nfft = scipy.fft.next_fast_len(2 * n_time, real=True)
    Sf = scipy.fft.rfft(S, nfft, axis=0)  # (nf, q)
    # cross-covariances at lags 0..M: Gamma[l] = sum_k S[k + l] S[k]^T
    cross = scipy.fft.irfft(Sf[:, :, None] * np.conj(Sf[:, None, :]), nfft, axis=0)
    lagw = 1.0 - np.arange(M + 1) / (M + 1.0)
    G = cross[: M + 1]  # (M + 1, q, q), G[l][i, u] = sum_k S[k + l, i] S[k, u]
    Omega = G[0] + np.einsum("l,liu->iu", lagw[1:], G[1:] + G[1:].transpose(0, 2, 1))
    bread = np.linalg.inv(J.T @ J)
    cov = bread @ Omega @ bread
    return 0.5 * (cov + cov.T), M

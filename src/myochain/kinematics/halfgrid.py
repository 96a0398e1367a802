"""The smoothed posterior of a record observed at every other sample, by a run at ``2 dt``.

``model="select"`` fits each model to half of a record: the samples ``first, first + 2,
first + 4, ...`` (:mod:`myochain.kinematics.selection`), the others missing. At the
sampling interval ``dt`` such a record keeps the Kalman filter in its time-varying loop
(the covariance alternates between two values and never settles on the steady one). With
no update in between, two steps of ``x[k+1] = F x[k] + w[k]`` are one step of

``F2 = F F``, ``Q2 = F Q F' + Q``,

so the kept samples are a record at ``2 dt`` with every sample observed (but the record's
own gaps), which the filter runs with its steady-state gains (the fast path). The
skipped samples then follow from the RTS recursion at ``dt`` in one vectorised step: with
``x_p, P_p`` the prediction at a skipped sample ``k`` (the filtered state at ``k - 1``
moved over ``dt``, or the prior at ``k = 0``), ``P_n = F P_p F' + Q`` and
``G = P_p F' P_n^-1``,

``x_s[k] = x_p + G (x_s[k+1] - F x_p)``, ``P_s[k] = P_p + G (P_s[k+1] - P_n) G'``,

and ``x_s = x_p``, ``P_s = P_p`` at a skipped last sample. These are the recursions of the
run at ``dt`` regrouped: the same posterior, to rounding.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..estimation import LinearGaussianModel, smooth, smoother_gain

__all__ = ["smooth_every_other"]


def smooth_every_other(
    model: LinearGaussianModel,
    z: np.ndarray,
    first: int,
    x0: np.ndarray,
    P0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Kalman filter + RTS smoother of a one-output record kept only at every other sample.

    Parameters
    ----------
    model : LinearGaussianModel
        The model over one sampling interval ``dt`` (one output).
    z : numpy.ndarray, shape (N,)
        Samples in the output's unit; every sample but ``first, first + 2, ...`` is NaN
        (and any of those may be NaN too).
    first : {0, 1}
        Index of the first sample that may be observed.
    x0, P0 : numpy.ndarray, shapes (n,) and (n, n)
        Prior mean and covariance of the state at sample 0 (state units).

    Returns
    -------
    mean, variance : numpy.ndarray, shape (n, N)
        Smoothed state means (state units) and marginal variances (their squares) at every
        sample, as :func:`myochain.estimation.smooth` gives them for ``z`` at ``dt``.

    Raises
    ------
    ParameterError
        If ``first`` is not 0 or 1, the model has more than one output, or a sample off
        the kept grid is not NaN.
    """
    z = np.asarray(z, dtype=float)
    if first not in (0, 1):
        raise ParameterError(f"first must be 0 or 1, got {first!r}")
    if model.n_outputs != 1 or model.G is not None:
        raise ParameterError("model must have one output and no inputs")
    N = z.size
    if not np.all(np.isnan(z[1 - first :: 2])):
        raise ParameterError(f"z must be NaN at every sample but {first}, {first + 2}, ...")
    n = model.n_states
    s = np.ones(n) if model.scale is None else model.scale
    b = model.balanced()
    F, Q = b.F, b.Q
    x0 = np.asarray(x0, dtype=float) / s
    P0 = np.asarray(P0, dtype=float) / np.outer(s, s)
    Q2 = F @ Q @ F.T + Q
    double = LinearGaussianModel(F @ F, b.H, 0.5 * (Q2 + Q2.T), b.R)
    if first == 1:  # the prior moved over the skipped sample 0
        xk, Pk = F @ x0, F @ P0 @ F.T + Q
    else:
        xk, Pk = x0, P0
    est = smooth(double, z[first::2][None, :], x0=xk, P0=0.5 * (Pk + Pk.T), covariances=True)
    xs, xf = est.smoothed, est.filtered
    Ps = est.covariances("smoothed").transpose(2, 0, 1)
    Pf = est.covariances("filtered").transpose(2, 0, 1)
    M = xs.shape[1]
    # Skipped sample first + 1 + 2 j follows kept sample j and precedes kept sample j + 1.
    skipped = np.arange(first + 1, N, 2)
    xp = (F @ xf[:, : skipped.size]).T  # (K, n)
    Pp = F @ Pf[: skipped.size] @ F.T + Q
    nxt = np.arange(skipped.size) + 1
    if first == 1:  # sample 0: the prior, followed by kept sample 0
        skipped = np.concatenate([[0], skipped])
        xp = np.concatenate([x0[None], xp])
        Pp = np.concatenate([P0[None], Pp])
        nxt = np.concatenate([[0], nxt])
    Pp = 0.5 * (Pp + np.swapaxes(Pp, 1, 2))
    mean_s, cov_s = xp.copy(), Pp.copy()
    inner = nxt < M  # a skipped last sample keeps its prediction
    if np.any(inner):
        j = nxt[inner]
        P1 = Pp[inner]
        Pn = F @ P1 @ F.T + Q
        G = smoother_gain(P1, F, Pn)  # P_p F' P_n^-1, as the smoother at dt forms it
        x1 = xp[inner]
        d = xs[:, j].T - x1 @ F.T
        mean_s[inner] = x1 + np.einsum("kij,kj->ki", G, d)
        C = P1 + G @ (Ps[j] - Pn) @ np.swapaxes(G, 1, 2)
        cov_s[inner] = 0.5 * (C + np.swapaxes(C, 1, 2))
    mean = np.empty((n, N))
    var = np.empty((n, N))
    mean[:, first::2] = xs
    var[:, first::2] = np.einsum("kii->ik", Ps)
    mean[:, skipped] = mean_s.T
    var[:, skipped] = np.einsum("kii->ik", cov_s)
    return mean * s[:, None], var * (s**2)[:, None]

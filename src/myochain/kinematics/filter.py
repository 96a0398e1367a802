"""Reference Kalman filter and Rauch-Tung-Striebel smoother through filterpy.

A time-varying filter (:class:`filterpy.kalman.KalmanFilter`, ``batch_filter`` with the
update first, so that the prior ``x0, P0`` is that of the first sample) and
``rts_smoother``. A missing sample (NaN) is passed to filterpy as ``None``: the update is
skipped and the prediction carries the estimate across the gap. filterpy loops in Python
(tens of microseconds per sample); :func:`myochain.estimation.smooth` gives the same
estimates hundreds of times faster.
"""

from __future__ import annotations

import numpy as np

from ..estimation import StateEstimate, Window, steady_state
from .models import ProcessModel, diffuse_prior

__all__ = ["filterpy_smoother"]


def filterpy_smoother(
    z: np.ndarray,
    model: ProcessModel,
    r: float,
    q: float,
    *,
    x0: np.ndarray | None = None,
    P0: np.ndarray | None = None,
) -> StateEstimate:
    """Filter and smooth one marker with filterpy's ``KalmanFilter`` and ``rts_smoother``.

    Parameters
    ----------
    z, model : numpy.ndarray, ProcessModel
        Marker samples (N,) in m (NaN = missing) and the process model.
    r, q : float
        Measurement variance in m^2 and process intensity (``model.intensity_unit``).
    x0, P0 : numpy.ndarray, optional
        Prior mean (n,) and covariance (n, n) of the state at the first sample; by default
        :func:`myochain.kinematics.models.diffuse_prior`.

    Returns
    -------
    StateEstimate
        Filtered and smoothed means (n, N) and every per-sample covariance; the
        likelihood fields are not filled (zero).
    """
    from filterpy.kalman import KalmanFilter

    z = np.asarray(z, dtype=float)
    n, N = model.n_states, z.size
    if x0 is None or P0 is None:
        dx0, dP0 = diffuse_prior(model, z, r)
        x0 = dx0 if x0 is None else x0
        P0 = dP0 if P0 is None else P0
    kf = KalmanFilter(dim_x=n, dim_z=1)
    kf.x = np.array(x0, dtype=float).reshape(n, 1)
    kf.P = np.array(P0, dtype=float)
    kf.F = model.F.copy()
    kf.Q = model.Q(q)
    kf.H = model.H
    kf.R = np.array([[float(r)]])
    zs = [None if np.isnan(v) else np.array([[v]]) for v in z]
    xf, Pf, _, _ = kf.batch_filter(zs, update_first=True)
    xs, Ps, _, _ = kf.rts_smoother(xf, Pf)
    e = np.full((1, N), np.nan)
    ss = steady_state(model.state_space(r, q))
    return StateEstimate(
        predicted=None,
        filtered=xf[:, :, 0].T,
        smoothed=xs[:, :, 0].T,
        innovations=e,
        whitened=None,
        loglik=0.0,
        quad=0.0,
        logdet=0.0,
        n_obs=0,
        steady=ss,
        windows=[(0, N)],
        _steady_b=ss,
        _cov={"filtered": [Window(0, N, Pf)], "smoothed": [Window(0, N, Ps)]},
    )

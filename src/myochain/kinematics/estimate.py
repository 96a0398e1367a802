"""Velocities and accelerations from noisy marker samples.

Each marker is one model handed to the estimation core (:mod:`myochain.estimation`):
:meth:`~myochain.kinematics.models.ProcessModel.state_space` with its noise levels.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Literal

import numpy as np

from .._validation import as_finite_array, check_choice, check_time_grid
from ..errors import ParameterError, ParameterTypeError
from ..estimation import StateEstimate, smooth
from ..io.recording import Recording, as_recording
from ..signals import POSITIONS
from .filter import filterpy_smoother
from .likelihood import DIFFUSE_SAMPLES, NoiseFit, fit_noise
from .models import MODELS, ModelChoice, ProcessModel, diffuse_prior, process_model, reversed_model
from .result import KinematicsResult

__all__ = ["estimate_kinematics", "model_weights", "MIN_OBSERVED", "WEIGHT_CUTOFF"]

#: Fewest observed (non-NaN) samples per marker.
MIN_OBSERVED = DIFFUSE_SAMPLES + 6
#: Models with a smaller weight are left out of the ``model="auto"`` average.
WEIGHT_CUTOFF = 1e-9


def _markers(markers: object, N: int) -> tuple[tuple[str, ...], np.ndarray]:
    if isinstance(markers, Recording):
        markers.require(POSITIONS)
        if len(markers) != N:
            raise ParameterError(f"the recording has {len(markers)} samples but t has {N}")
        return POSITIONS, markers.markers
    if isinstance(markers, Mapping) or hasattr(markers, "keys"):
        names = tuple(str(k) for k in markers.keys())
        if not names:
            raise ParameterError("markers is an empty mapping; give at least one marker")
        rows = [
            as_finite_array(markers[k], f"markers[{k!r}]", shape=(N,), allow_nan=True)
            for k in markers.keys()
        ]
        return names, np.vstack(rows)
    Z = as_finite_array(markers, "markers", allow_nan=True)
    if Z.ndim == 1:
        Z = Z[None, :]
    if Z.ndim != 2 or Z.shape[1] != N:
        raise ParameterError(f"markers must have shape (n_markers, {N}) to match t, got {Z.shape}")
    names = tuple(f"x{k}" for k in range(Z.shape[0]))
    return names, Z


_INDEXED = re.compile(r"x\d+")


def _split_recording(recording: object) -> tuple[np.ndarray, object]:
    """``t`` and the markers of a recording given in place of ``t``."""
    rec = as_recording(recording, "t")
    if all(n in rec for n in POSITIONS):
        return rec.t, rec
    names = [k for k in rec.keys() if k != "t"]
    indexed = [k for k in names if _INDEXED.fullmatch(k)]
    names = indexed or names
    if not names:
        raise ParameterError(f"the recording has no marker column besides 't'; it has {rec.keys()}")
    return rec.t, {k: rec[k] for k in names}


def _per_marker(value: object, name: str, n: int, square: bool) -> list[float | None]:
    if value is None:
        return [None] * n
    arr = as_finite_array(value, name)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ParameterError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    if np.any(arr <= 0):
        raise ParameterError(f"{name} must be positive, got {arr.tolist()}")
    return [float(v * v if square else v) for v in arr]


def estimate_kinematics(
    t: object,
    markers: object = None,
    *,
    model: ModelChoice = "white-jerk",
    noise_sd: object = None,
    intensity: object = None,
    method: Literal["fast", "filterpy"] = "fast",
) -> KinematicsResult:
    """Position, velocity and acceleration of each marker by Kalman filter + RTS smoother.

    Each marker is smoothed on its own with a model-free process model (a chain of
    integrators driven by white noise, :mod:`myochain.kinematics.models`). Noise levels
    not given are estimated per marker by maximum likelihood of the innovations
    (:mod:`myochain.kinematics.likelihood`). A missing sample (NaN) skips the update: the
    estimate bridges the gap and its standard deviation grows there; before the first and
    after the last observed sample it is extrapolated. The prior is practically flat
    (:func:`~myochain.kinematics.models.diffuse_prior`); every marker is smoothed forwards
    and backwards in time and each run supplies the half of the record far from its
    start, where the RTS covariances keep their digits.

    Parameters
    ----------
    t : array_like, shape (N,), or Recording, mapping or pandas.DataFrame
        Uniformly spaced, increasing sample times in s. Non-uniform sampling is refused:
        put the samples on a uniform grid and mark the absent ones with NaN. A recording
        (with a ``t`` column) may be given here instead, without ``markers``: its times
        and markers are used (``estimate_kinematics(rec)``).
    markers : array_like (n, N), mapping of str to array_like (N,), or Recording
        Marker displacements in m (NaN = missing). Arrays give markers ``x0, x1, ...``;
        for a :class:`~myochain.io.Recording` its columns ``x0..x4`` are used; for a
        recording in place of ``t``, its columns ``x0..x4`` (or every ``x<k>`` column, or
        else every column but ``t``).
    model : {"white-jerk", "constant-acceleration", "white-snap", "auto"}
        Process model. ``"auto"`` fits every model (noise levels by maximum likelihood as
        below) and averages their smoothed estimates with the posterior model
        probabilities (:func:`model_weights`) computed from the total log-likelihood of
        the innovations over all markers; every model has the same two noise
        parameters, so these are also Akaike weights. The variance of the average adds
        the spread between the models. A clear winner (a log-likelihood ahead by more
        than a few units) takes practically all the weight; a near tie is averaged
        instead of decided by a coin flip. ``model_log_likelihood``, ``model_weights``
        and ``best_model`` of the result report the choice; its noise levels are those
        of the best model.
    noise_sd : float or array_like (n,), optional
        Marker noise standard deviation in m, per marker or for all; estimated by
        maximum likelihood if None.
    intensity : float or array_like (n,), optional
        Process intensity (jerk power spectral density in m^2/s^5 for the white-jerk and
        constant-acceleration models, snap in m^2/s^7 for white-snap); estimated by
        maximum likelihood if None.
    method : {"fast", "filterpy"}
        ``"fast"``: the estimation core, steady-state gains wherever the covariance is
        the steady one (:func:`myochain.estimation.smooth`); ``"filterpy"``: filterpy's
        time-varying ``KalmanFilter`` and ``rts_smoother`` (slow reference). Both give
        the same estimates; the noise levels are estimated with the fast filter either
        way.

    Returns
    -------
    KinematicsResult

    Raises
    ------
    TimeGridError
        If ``t`` is not uniform and increasing, or too short.
    ParameterError
        If the markers have the wrong shape, an infinite value, fewer than
        :data:`MIN_OBSERVED` observed samples, or a noise level is not positive.
    """
    check_choice(model, "model", (*MODELS, "auto"))
    check_choice(method, "method", ("fast", "filterpy"))
    if markers is None:
        if not (isinstance(t, Recording) or hasattr(t, "keys")):
            raise ParameterTypeError(
                "markers is missing: give estimate_kinematics(t, markers) or a recording "
                "(Recording, mapping or DataFrame with a 't' column) alone"
            )
        t, markers = _split_recording(t)
    t, dt = check_time_grid(t, min_samples=MIN_OBSERVED)
    names, Z = _markers(markers, t.size)
    n = Z.shape[0]
    observed = np.sum(~np.isnan(Z), axis=1)
    for i in range(n):
        if observed[i] < MIN_OBSERVED:
            raise ParameterError(
                f"marker {names[i]!r} has {int(observed[i])} observed (non-NaN) sample(s); "
                f"at least {MIN_OBSERVED} are needed"
            )
    # The likelihood of each marker starts at its first observed sample.
    first = [int(np.flatnonzero(~np.isnan(Z[i]))[0]) for i in range(n)]
    rs = _per_marker(noise_sd, "noise_sd", n, square=True)
    qs = _per_marker(intensity, "intensity", n, square=False)
    candidates = MODELS if model == "auto" else (model,)
    if model == "auto" and intensity is not None:
        raise ParameterError(
            "model='auto' needs intensity=None: intensities of different models are not "
            "comparable (give a model, or let the intensity be estimated)"
        )
    fits: dict[str, list[NoiseFit]] = {}
    for name in candidates:
        pm = process_model(name, dt)
        fits[name] = [fit_noise(Z[i, first[i] :], pm, r=rs[i], q=qs[i]) for i in range(n)]
    totals = {name: float(sum(f.log_likelihood for f in fs)) for name, fs in fits.items()}
    weights = model_weights(totals)
    best = max(totals, key=totals.__getitem__)
    N = t.size
    parts = []  # (weight, means (3, n, N), variances (3, n, N)) per model used
    for name, w in weights.items():
        if w < WEIGHT_CUTOFF:
            continue
        pm = process_model(name, dt)
        mu, var = np.empty((3, n, N)), np.empty((3, n, N))
        for i, f in enumerate(fits[name]):
            xs, vs = _smooth_both_ways(Z[i], pm, f, method)
            mu[:, i] = xs[:3]
            var[:, i] = np.maximum(vs[:3], 0.0)
        parts.append((w, mu, var))
    total = sum(w for w, _, _ in parts)
    mean = sum(w * mu for w, mu, _ in parts) / total
    # Law of total variance: within-model variance plus the spread between the models.
    variance = sum(w * (var + (mu - mean) ** 2) for w, mu, var in parts) / total
    sd = np.sqrt(variance)
    fs = fits[best]
    return KinematicsResult(
        t=t,
        names=names,
        position=mean[0],
        velocity=mean[1],
        acceleration=mean[2],
        sd_position=sd[0],
        sd_velocity=sd[1],
        sd_acceleration=sd[2],
        noise_sd=np.sqrt([f.r for f in fs]),
        intensity=np.array([f.q for f in fs]),
        model=model if model == "auto" else best,
        markers=Z,
        log_likelihood=np.array([f.log_likelihood for f in fs]),
        estimated={"noise_sd": noise_sd is None, "intensity": intensity is None},
        model_log_likelihood=totals,
        model_weights=weights,
        best_model=best,
        intensity_unit=process_model(best, dt).intensity_unit,
    )


def _smooth_once(z: np.ndarray, pm: ProcessModel, f: NoiseFit, method: str) -> StateEstimate:
    if method == "fast":
        x0, P0 = diffuse_prior(pm, z, f.r)
        return smooth(pm.state_space(f.r, f.q), z[None, :], x0=x0, P0=P0, covariances=True)
    return filterpy_smoother(z, pm, f.r, f.q)


def _smooth_both_ways(
    z: np.ndarray, pm: ProcessModel, f: NoiseFit, method: str
) -> tuple[np.ndarray, np.ndarray]:
    """RTS means and marginal variances (n, N) that keep their digits at both ends.

    An RTS smoother started from a practically diffuse prior loses digits in the
    covariances of its first samples (huge prior terms cancel). So the record is smoothed
    forwards and, with :func:`~myochain.kinematics.models.reversed_model`, backwards;
    each run gives the samples of its second half (split halfway between the first and
    the last observed sample, so that a leading or trailing gap is predicted by a filter
    coming from the data).
    """
    obs = np.flatnonzero(~np.isnan(z))
    split = (int(obs[0]) + int(obs[-1]) + 1) // 2
    fwd = _smooth_once(z, pm, f, method)
    bwd = _smooth_once(z[::-1].copy(), reversed_model(pm), f, method)
    xs = np.concatenate([bwd.smoothed[:, ::-1][:, :split], fwd.smoothed[:, split:]], axis=1)
    vf, vb = fwd.variances("smoothed"), bwd.variances("smoothed")
    vs = np.concatenate([vb[:, ::-1][:, :split], vf[:, split:]], axis=1)
    return xs, vs


def model_weights(log_likelihoods: dict[str, float]) -> dict[str, float]:
    """Posterior model probabilities (Akaike weights) from total log-likelihoods.

    With equal prior probabilities and the same number of estimated parameters in every
    model, ``w_m = exp(l_m - max l) / sum_j exp(l_j - max l)``.

    Parameters
    ----------
    log_likelihoods : dict of str to float
        Maximised log-likelihood of each model.

    Returns
    -------
    dict of str to float
        Weights summing to one, in the same order.
    """
    top = max(log_likelihoods.values())
    raw = {k: float(np.exp(v - top)) for k, v in log_likelihoods.items()}
    total = sum(raw.values())
    return {k: v / total for k, v in raw.items()}

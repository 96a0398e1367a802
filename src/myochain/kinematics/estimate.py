"""Velocities and accelerations from noisy marker samples.

Each marker is one model handed to the estimation core (:mod:`myochain.estimation`):
:meth:`~myochain.kinematics.models.ProcessModel.state_space` with its noise levels.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np

from .._validation import as_finite_array, check_choice, check_time_grid
from ..errors import ParameterError, ParameterTypeError, PrecisionError, TimeGridError
from ..estimation import smooth
from ..estimation.adaptive import PRECISION_TOLERANCE, adaptive_smooth, precision_loss
from ..io.recording import Recording, as_recording
from ..io.timegrid import rebuilt_grid
from ..signals import POSITIONS, is_indexed_marker
from .filter import filterpy_smoother
from .halfgrid import smooth_every_other
from .likelihood import DIFFUSE_SAMPLES, NoiseFit, fit_noise
from .models import (
    ADAPTIVE_ORDER,
    ADAPTIVE_UNIT,
    MODELS,
    ModelChoice,
    ProcessModel,
    diffuse_prior,
    process_model,
    reversed_model,
)
from .pool import map_threads
from .result import KinematicsResult
from .selection import (
    CANDIDATES,
    held_out_log_densities,
    held_out_predictions,
    prediction_groups,
    prefer_adaptive,
    selection_weights,
)

__all__ = [
    "estimate_kinematics",
    "model_weights",
    "MIN_OBSERVED",
    "WEIGHT_CUTOFF",
    "HELD_OUT_ITER",
    "KALMAN_MAX_SAMPLES",
    "EDGE_GAP",
]

#: Fewest observed (non-NaN) samples per marker.
MIN_OBSERVED = DIFFUSE_SAMPLES + 6
#: Posterior solves of the adaptive model's fits to half a record (``model="select"``).
HELD_OUT_ITER = 41
#: Models with a smaller weight are left out of the ``model="auto"`` average.
WEIGHT_CUTOFF = 1e-9
#: Longest record (samples per marker) for which the adaptive model may run on its Kalman
#: filter's route (about 0.1 ms per sample and solve, some 20-40 solves: at most a
#: minute or so per marker) where its banded posterior is inaccurate.
KALMAN_MAX_SAMPLES = 20_000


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


def _split_recording(recording: object) -> tuple[np.ndarray, object]:
    """``t`` and the markers of a recording given in place of ``t``."""
    rec = as_recording(recording, "t")
    if all(n in rec for n in POSITIONS):
        return rec.t, rec
    names = [k for k in rec.keys() if k != "t"]
    indexed = [k for k in names if is_indexed_marker(k)]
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


def _time_grid(t: object, model: str) -> tuple[np.ndarray, float, bool, str]:
    """Times, sampling interval (the median one), whether the grid is uniform, and a note
    when the times were taken as the uniform grid that rounded stamps come from."""
    try:
        t, dt = check_time_grid(t, min_samples=MIN_OBSERVED)
        return t, dt, True, ""
    except TimeGridError as exc:
        arr = as_finite_array(t, "t", ndim=1)
        grid, note = rebuilt_grid(arr)
        if note and grid.size >= MIN_OBSERVED:
            return grid, float(grid[1] - grid[0]), True, note
        if arr.size < MIN_OBSERVED:
            raise
        if model not in ("adaptive", "select"):
            raise TimeGridError(
                f"{exc}; model='select' (the default) or 'adaptive' takes any spacing"
            ) from None
        if np.any(np.diff(arr) <= 0):
            raise
        return arr, float(np.median(np.diff(arr))), False, ""


#: Samples missing at the start or end of a marker beyond which the summary says that the
#: estimate there is an extrapolation.
EDGE_GAP = 5


def _edge_gaps(names: tuple[str, ...], t: np.ndarray, Z: np.ndarray) -> tuple[str, ...]:
    """A line per marker missing more than :data:`EDGE_GAP` samples at the start or end."""
    out = []
    for name, z in zip(names, Z, strict=True):
        seen = np.flatnonzero(~np.isnan(z))
        if seen.size == 0:
            continue
        spans = [
            (what, dur)
            for what, k, dur in (
                ("first", int(seen[0]), float(t[seen[0]] - t[0])),
                ("last", int(z.size - 1 - seen[-1]), float(t[-1] - t[seen[-1]])),
            )
            if k > EDGE_GAP
        ]
        for what, dur in spans:
            out.append(
                f"{name}: no samples in the {what} {dur:.3g} s: the estimate there extrapolates "
                "the process model, and its band holds only if the motion goes on as the "
                "model does (it seldom does: leave those samples out of the analysis)"
            )
    return tuple(out)


def estimate_kinematics(
    t: object,
    markers: object = None,
    *,
    model: ModelChoice = "select",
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
        Increasing sample times in s: uniformly spaced for the stationary models; any
        spacing (rounded or jittered time stamps) for ``"adaptive"`` and ``"select"``,
        which then uses the adaptive model. A recording (with a ``t`` column) may be
        given here instead, without ``markers``: its times and markers are used
        (``estimate_kinematics(rec)``).
    markers : array_like (n, N), mapping of str to array_like (N,), or Recording
        Marker displacements in m (NaN = missing). Arrays give markers ``x0, x1, ...``;
        for a :class:`~myochain.io.Recording` its columns ``x0..x4`` are used; for a
        recording in place of ``t``, its columns ``x0..x4`` (or every ``x<k>`` column, or
        else every column but ``t``).
    model : str
        Process model: ``"select"`` (default), ``"white-jerk"``,
        ``"constant-acceleration"``, ``"white-snap"``, ``"adaptive"`` or ``"auto"``.
        ``"select"`` chooses for the record between the stationary models and the
        adaptive one: it fits every model of
        :data:`~myochain.kinematics.selection.CANDIDATES` to every other sample and scores
        how well it predicts the rest, both ways (:mod:`myochain.kinematics.selection`),
        then averages the models with weights ``exp(score - max score)``, candidates
        that make practically the same predictions sharing one weight
        (:func:`~myochain.kinematics.selection.selection_weights`); ``selection`` of the
        result gives every score, ``model_weights`` the weights, :meth:`KinematicsResult.choice`
        says it in one line. It costs about twelve stationary fits on a record of 1e4 samples;
        give a stationary model by name for the fastest estimate. ``"adaptive"`` is the
        white-snap chain with an intensity fitted for every sampling interval
        (:mod:`myochain.estimation.adaptive`): it follows impacts and bursts.
        ``"white-jerk"`` (the quintic-spline-like stationary model),
        ``"constant-acceleration"`` and ``"white-snap"`` have one intensity for the whole
        record. ``"auto"`` fits the three stationary models (noise levels by maximum
        likelihood as below) and averages their smoothed estimates with the posterior
        model probabilities (:func:`model_weights`) computed from the total
        log-likelihood of the innovations over all markers. For both averages the
        variance adds the spread between the models; ``best_model`` is the heaviest.
    noise_sd : float or array_like (n,), optional
        Marker noise standard deviation in m, per marker or for all; estimated by
        maximum likelihood if None.
    intensity : float or array_like (n,), optional
        Process intensity (jerk power spectral density in m^2/s^5 for the white-jerk and
        constant-acceleration models, snap in m^2/s^7 for white-snap); estimated by
        maximum likelihood if None. Only for a stationary model.
    method : {"fast", "filterpy"}
        ``"fast"``: the estimation core, steady-state gains wherever the covariance is
        the steady one (:func:`myochain.estimation.smooth`); ``"filterpy"``: filterpy's
        time-varying ``KalmanFilter`` and ``rts_smoother`` (slow reference) for the
        stationary models. Both give the same estimates; the noise levels are estimated
        with the fast filter either way.

    Returns
    -------
    KinematicsResult

    Raises
    ------
    TimeGridError
        If ``t`` is not increasing, or too short, or not uniform for a stationary model.
    ParameterError
        If the markers have the wrong shape, an infinite value, fewer than
        :data:`MIN_OBSERVED` observed samples, or a noise level is not positive.
    """
    check_choice(model, "model", (*MODELS, "adaptive", "auto", "select"))
    check_choice(method, "method", ("fast", "filterpy"))
    read = next((x for x in (t, markers) if isinstance(x, Recording)), None)
    if markers is None:
        if not (isinstance(t, Recording) or hasattr(t, "keys")):
            raise ParameterTypeError(
                "markers is missing: give estimate_kinematics(t, markers) or a recording "
                "(Recording, mapping or DataFrame with a 't' column) alone"
            )
        t, markers = _split_recording(t)
    t, dt, uniform, time_note = _time_grid(t, model)
    if read is not None and not time_note:  # a reader rebuilt the grid (its metadata say so)
        time_note = str(read.metadata.get("time", ""))
    names, Z = _markers(markers, t.size)
    n = Z.shape[0]
    observed = np.sum(~np.isnan(Z), axis=1)
    edge_notes = _edge_gaps(names, t, Z)
    for i in range(n):
        if observed[i] < MIN_OBSERVED:
            raise ParameterError(
                f"marker {names[i]!r} has {int(observed[i])} observed (non-NaN) sample(s); "
                f"at least {MIN_OBSERVED} are needed"
            )
    rs = _per_marker(noise_sd, "noise_sd", n, square=True)
    qs = _per_marker(intensity, "intensity", n, square=False)
    if model in ("auto", "adaptive", "select") and intensity is not None:
        raise ParameterError(
            f"model={model!r} needs intensity=None: its intensities are fitted (give a "
            "stationary model to set one)"
        )
    selection: dict[str, float] = {}
    preference: dict[str, tuple[float, float]] = {}
    first = [int(np.flatnonzero(~np.isnan(Z[i]))[0]) for i in range(n)]
    fits: dict[str, list[NoiseFit]] = {}

    def fitted(name: str) -> list[NoiseFit]:
        """The noise fits of a stationary model to every marker (each fitted once)."""
        if name not in fits:
            pm = process_model(name, dt)
            fits[name] = map_threads(
                lambda i: fit_noise(Z[i, first[i] :], pm, r=rs[i], q=qs[i]), n, t.size
            )
        return fits[name]

    def adaptive_inaccuracy() -> str | None:
        """Why the adaptive model is not accurate on this record, or None (uniform grids:
        its banded posterior against the Kalman filter of the stationary white snap)."""
        if not uniform:
            return None
        fs = fitted("white-snap")
        loss = [
            precision_loss(t[first[i] :], Z[i, first[i] :], f.q, f.r, f.log_likelihood)
            for i, f in enumerate(fs)
        ]
        worst = int(np.argmax(loss))
        if loss[worst] <= PRECISION_TOLERANCE:
            return None
        ratio = fs[worst].r / (fs[worst].q * dt ** (2 * ADAPTIVE_ORDER - 1))
        what = (
            f"{loss[worst]:.3g} nats per sample off the Kalman likelihood"
            if np.isfinite(loss[worst])
            else "too ill-conditioned"
        )
        return (
            f"marker {names[worst]!r}: noise {ratio:.1e} x the process variance per sample, {what}"
        )

    left_out: dict[str, str] = {}
    reason = ""  # why select chose without comparing models
    short = t.size <= KALMAN_MAX_SAMPLES
    route = "auto" if short else "banded"
    if model == "adaptive":
        why = adaptive_inaccuracy()
        if why is not None and not short:
            raise PrecisionError(
                f"model='adaptive' is inaccurate here ({why}) and the record too long for its "
                f"slower route ({t.size} > {KALMAN_MAX_SAMPLES} samples); use model='select'"
            )
        if why is not None:
            route = "kalman"  # the banded posterior would lose its digits: the filter's
    if model == "select":
        candidates = CANDIDATES if uniform else ("adaptive",)
        if "adaptive" in candidates and len(candidates) > 1:
            why = adaptive_inaccuracy()
            if why is not None:
                left_out["adaptive"] = why
                candidates = tuple(c for c in candidates if c != "adaptive")
        if len(candidates) > 1 and np.all(observed >= 2 * MIN_OBSERVED + 1):
            predictions, pointwise = {}, {}
            for name in candidates:
                fs = fitted("white-snap" if name == "adaptive" else name)
                predictions[name] = map_threads(
                    lambda i, name=name, fs=fs: held_out_predictions(
                        Z[i], _predictor(name, t, dt, fs[i], rs[i])
                    ),
                    n,
                    t.size,
                )
                pointwise[name] = np.concatenate(
                    [held_out_log_densities(Z[i], *p) for i, p in enumerate(predictions[name])]
                )
                selection[name] = float(np.nansum(pointwise[name]))
            keep, preference = prefer_adaptive(pointwise)
            if keep:
                weights = {name: float(name == "adaptive") for name in candidates}
            else:
                weights = selection_weights(selection, prediction_groups(predictions))
        elif not uniform:
            weights = {"adaptive": 1.0}
            reason = "the adaptive model, the one model for uneven time stamps"
        else:
            weights = {"white-jerk": 1.0}
            reason = (
                f"white-jerk: fewer than {2 * MIN_OBSERVED + 1} observed samples on a marker, "
                "too few to predict every other one from the rest"
            )
    elif model == "auto":
        weights = dict.fromkeys(MODELS, 1.0)
    else:
        weights = {model: 1.0}
    used = [m for m, w in weights.items() if w >= WEIGHT_CUTOFF]
    for name in used:
        if name != "adaptive":
            fitted(name)
    totals = {m: float(sum(f.log_likelihood for f in fits[m])) for m in used if m in fits}
    if model == "auto":
        weights = model_weights(totals)
    N = t.size
    parts = []  # (weight, means (3, n, N), variances (3, n, N)) per model used
    adaptive = None
    for name in used:
        w = weights[name]
        if w < WEIGHT_CUTOFF:
            continue
        mu, var = np.empty((3, n, N)), np.empty((3, n, N))
        if name == "adaptive":
            # The start: the steady-state white-snap fit, the stationary stage of the
            # adaptive model (the same likelihood up to the prior of the first samples)
            # at a fraction of its cost; on a non-uniform grid the adaptive model fits it.
            starts = [(f.q, f.r) for f in fitted("white-snap")] if uniform else [None] * n
            adaptive = map_threads(
                lambda i, starts=starts: adaptive_smooth(
                    t, Z[i], order=ADAPTIVE_ORDER, noise_var=rs[i], start=starts[i], route=route
                ),
                n,
                t.size,
            )
            for i, f in enumerate(adaptive):
                if not f.accurate and not uniform:  # the banded route only (a long record)
                    raise PrecisionError(
                        f"marker {names[i]!r}: the adaptive model, the one model for uneven time "
                        f"stamps, is too ill-conditioned here and the record too long for its "
                        f"slower route ({t.size} > {KALMAN_MAX_SAMPLES} samples); give uniform "
                        "time stamps"
                    )
                mu[:, i], var[:, i] = f.mean[:3], f.variance[:3]
        else:
            pm = process_model(name, dt)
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
    best = max(weights, key=weights.__getitem__)
    if best == "adaptive":
        noise = np.sqrt([f.noise_var for f in adaptive])
        q = np.array([float(np.median(f.intensity)) for f in adaptive])
        ll = np.array([f.log_likelihood for f in adaptive])
        unit = ADAPTIVE_UNIT
    else:
        fs = fits[best]
        noise, q = np.sqrt([f.r for f in fs]), np.array([f.q for f in fs])
        ll = np.array([f.log_likelihood for f in fs])
        unit = process_model(best, dt).intensity_unit
    return KinematicsResult(
        t=t,
        names=names,
        position=mean[0],
        velocity=mean[1],
        acceleration=mean[2],
        sd_position=sd[0],
        sd_velocity=sd[1],
        sd_acceleration=sd[2],
        noise_sd=noise,
        intensity=q,
        model=model if model in ("auto", "select") else best,
        markers=Z,
        log_likelihood=ll,
        estimated={"noise_sd": noise_sd is None, "intensity": intensity is None},
        model_log_likelihood=totals,
        model_weights=weights,
        best_model=best,
        intensity_unit=unit,
        selection=selection,
        left_out=left_out,
        interval_intensity=None if adaptive is None else np.stack([f.intensity for f in adaptive]),
        preference=preference,
        notes=((time_note,) if time_note else ()) + edge_notes,
        reason=reason,
    )


def _predictor(name: str, t: np.ndarray, dt: float, f: NoiseFit, r: float | None):  # noqa: ANN202
    """``fit(z_half, first) -> (position mean, position variance, r)`` of one model (selection).

    ``f`` is the noise fit of the model (of white-snap for the adaptive model) to the
    whole record. Every model keeps its measurement variance (``r`` if given, else
    ``f.r``), so that the held-out samples are judged against the same noise level
    whichever model predicts them. The adaptive model starts from ``f`` and fits its
    interval intensities to ``z_half``; a stationary model keeps its one intensity (its
    fit to the held-out samples would gain it about a nat) and smooths the kept samples
    as a record at ``2 dt`` (:mod:`.halfgrid`).
    """
    pm = process_model("white-snap" if name == "adaptive" else name, dt)
    if name == "adaptive":
        noise = f.r if r is None else r

        def fit_adaptive(zh: np.ndarray, kept: int) -> tuple[np.ndarray, np.ndarray, float]:
            a = adaptive_smooth(
                t,
                zh,
                order=ADAPTIVE_ORDER,
                noise_var=noise,
                start=(f.q, f.r),
                max_iter=HELD_OUT_ITER,
                route="banded",  # the whole record passed the precision check
            )
            return a.mean[0], a.variance[0], a.noise_var

        return fit_adaptive

    def fit_stationary(zh: np.ndarray, kept: int) -> tuple[np.ndarray, np.ndarray, float]:
        xs, vs = _smooth_both_ways(zh, pm, f, "fast", every_other=kept)
        return xs[0], np.maximum(vs[0], 0.0), f.r

    return fit_stationary


def _smooth_once(
    z: np.ndarray, pm: ProcessModel, f: NoiseFit, method: str, every_other: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed means and marginal variances (n, N) of one run from a diffuse prior."""
    if method == "filterpy":
        est = filterpy_smoother(z, pm, f.r, f.q)
        return est.smoothed, est.variances("smoothed")
    x0, P0 = diffuse_prior(pm, z, f.r)
    model = pm.state_space(f.r, f.q)
    if every_other is not None:
        return smooth_every_other(model, z, every_other, x0, P0)
    est = smooth(model, z[None, :], x0=x0, P0=P0, covariances=True)
    return est.smoothed, est.variances("smoothed")


def _smooth_both_ways(
    z: np.ndarray, pm: ProcessModel, f: NoiseFit, method: str, every_other: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """RTS means and marginal variances (n, N) that keep their digits at both ends.

    An RTS smoother started from a practically diffuse prior loses digits in the
    covariances of its first samples (huge prior terms cancel). So the record is smoothed
    forwards and, with :func:`~myochain.kinematics.models.reversed_model`, backwards;
    each run gives the samples of its second half (split halfway between the first and
    the last observed sample, so that a leading or trailing gap is predicted by a filter
    coming from the data). ``every_other``: the index (0 or 1) of the first sample of a
    record observed only at every other sample, smoothed as a record at ``2 dt``
    (:func:`~myochain.kinematics.halfgrid.smooth_every_other`; the same posterior).
    """
    obs = np.flatnonzero(~np.isnan(z))
    split = (int(obs[0]) + int(obs[-1]) + 1) // 2
    back = None if every_other is None else (z.size - 1 - every_other) % 2
    xf, vf = _smooth_once(z, pm, f, method, every_other)
    xb, vb = _smooth_once(z[::-1].copy(), reversed_model(pm), f, method, back)
    xs = np.concatenate([xb[:, ::-1][:, :split], xf[:, split:]], axis=1)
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

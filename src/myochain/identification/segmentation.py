"""Segmentation of a recording into load steps and their steady-state windows.

The load of a stepwise protocol is held at *plateaus* joined by transitions: sharp steps,
ramps of any length, or a dynamometer's overshoot. The plateaus are found on the load
smoothed by a running median (about 10 ms), as maximal runs that stay within a band of
their running mean (``force_tol``, by default five times the load's noise level, robustly
estimated from its third differences, or 1e-3 of its range) and are flat (the change of a
straight line fitted over the run is within half the band; a slice of a ramp is not), at
least 10 samples and 20 ms long; neighbouring plateaus at the same level are merged, and
each plateau is extended over the raw samples that stay in the band. A step begins where a
plateau ends (its onset) and ends where the next one begins; the transition ends where the
new plateau begins. Its steady-state window is the final part of the step
(``steady_fraction`` of it by default) and must lie on the plateau. The step has
*settled* when the marker velocity over that window is negligible: for every marker, the
drift over the window (fitted slope times window length) is below ``settle_tol`` of the
marker's displacement change in the step, or not distinguishable from noise (below three
standard errors of the slope). The reference window (the rest before the first step) gives
the unloaded marker positions from which eq. 3 measures displacements.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.ndimage

from .._plotting import plot_doc
from .._validation import check_time_grid
from ..errors import IdentificationError, ParameterError, RecordingError
from ..io.recording import Recording, as_recording
from ..signals import POSITIONS

__all__ = ["Step", "Segmentation", "segment_recording", "window_mean", "Work"]

#: Kind of work of a step: lengthening (the paper's p = w) or shortening (p = s).
Work = Literal["lengthening", "shortening"]


@dataclass(frozen=True)
class Step:
    """One load step of a recording.

    Attributes
    ----------
    number : int
        1-based step number (used in messages).
    start, stop : int
        Sample indices: the first sample at the new load and one past the last.
    steady_start, steady_stop : int
        Sample indices of the steady-state window at the end of the step.
    load_before, load_after : float
        Held loads before and after the step in N (medians over the steady windows).
    work : {"lengthening", "shortening"}
        Kind of work: lengthening (p = w) if the load rises, shortening (p = s) if it falls.
    settled : bool
        Whether the markers are steady in the window (see the module docstring).
    drift : float
        Largest relative marker drift over the window (drift / displacement change) among
        the markers whose slope is significant; 0 if none is.
    ramp_stop : int
        First sample of the new plateau (the end of the transition; ``start`` for a sharp
        step or steps given by hand).
    """

    number: int
    start: int
    stop: int
    steady_start: int
    steady_stop: int
    load_before: float
    load_after: float
    work: str
    settled: bool
    drift: float
    ramp_stop: int = -1

    def __post_init__(self) -> None:
        if self.ramp_stop < 0:
            object.__setattr__(self, "ramp_stop", self.start)

    @property
    def steady(self) -> slice:
        """Slice of the steady-state window."""
        return slice(self.steady_start, self.steady_stop)


@dataclass
class Segmentation:
    """The load steps of a recording.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times of the recording in s.
    steps : list of Step
        The steps, in time order.
    reference : slice or None
        Steady window before the first step (the unloaded state), if the load there is
        zero; ``None`` when the markers are taken as displacements already.
    reference_load : float
        Load held before the first step, N.
    force_tol : float
        Tolerance of a held load used to find the plateaus, N.
    reference_window : tuple of int
        Sample range of the steady window before the first step.
    plateaus : list of (int, int, float)
        The plateaus of the load: sample range and mean level (N).
    force_noise : float
        Noise level of ``P_ext`` seen in its third differences, N.
    """

    t: np.ndarray
    steps: list[Step]
    reference: slice | None
    reference_load: float
    force_tol: float
    reference_window: tuple[int, int] = field(default=(0, 0))
    plateaus: list[tuple[int, int, float]] = field(default_factory=list)
    force_noise: float = 0.0

    @property
    def unsettled(self) -> list[Step]:
        """Steps whose markers had not settled by the end of the step."""
        return [s for s in self.steps if not s.settled]

    def previous_window(self, step: Step) -> slice:
        """Steady window before ``step`` (the previous step's, or the reference window)."""
        i = self.steps.index(step)
        if i == 0:
            a, b = self.reference_window
            return slice(a, b)
        return self.steps[i - 1].steady

    def to_pandas(self):  # noqa: ANN201
        """One row per step: times in s, loads in N, kind of work, settling."""
        import pandas as pd

        t = self.t
        rows = [
            {
                "step": s.number,
                "work": s.work,
                "t_start": t[s.start],
                "t_stop": t[s.stop - 1],
                "t_steady": t[s.steady_start],
                "load_before": s.load_before,
                "load_after": s.load_after,
                "t_ramp_stop": t[min(s.ramp_stop, s.stop - 1)],
                "settled": s.settled,
                "drift": s.drift,
            }
            for s in self.steps
        ]
        return pd.DataFrame(rows)

    @plot_doc(panels="P_ext, then x0 with a recording", layout="shape (n_panels, 1)")
    def plot(  # noqa: ANN201
        self,
        recording: Recording | Any = None,
        *,
        title: str | None = None,
        ax: Any = None,
        fig: Any = None,
    ):
        """Plot ``P_ext`` (and ``x0`` if a recording is given) with the steady windows shaded.

        Parameters
        ----------
        recording : Recording, mapping or DataFrame, optional
            The segmented recording, to draw ``P_ext`` (N) and ``x0`` (mm).
        """
        from .._plotting import panels

        nrow = 2 if recording is not None else 1
        p = panels(nrow, 1, ax=ax, fig=fig, sharex=True, figsize=(8, 2.6 * nrow))
        axes = p.flat
        if recording is not None:
            recording = as_recording(recording)
            axes[0].plot(recording.t, recording["P_ext"], lw=1)
            axes[1].plot(recording.t, 1e3 * recording["x0"], lw=0.8)
            axes[1].set_ylabel("x0 [mm]")
        axes[0].set_ylabel("P_ext [N]")
        for s in self.steps:
            color = "tab:green" if s.settled else "tab:red"
            for a in axes:
                a.axvspan(self.t[s.steady_start], self.t[s.steady_stop - 1], color=color, alpha=0.2)
        axes[-1].set_xlabel("Time [s]")
        for a in axes:
            a.grid(True)
        return p.done(title, "Load steps and steady-state windows (red: not settled)")


def window_mean(X: np.ndarray, window: slice | tuple[int, int]) -> np.ndarray:
    """Mean of each row of ``X`` over a window of columns, ignoring NaN (missing samples).

    Parameters
    ----------
    X : numpy.ndarray, shape (n, N)
        Samples (e.g. markers in m); NaN marks a missing one.
    window : slice or (int, int)
        The columns, as a slice or ``(start, stop)`` sample indices.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The means; NaN (without a warning) for a row with no observed sample there.
    """
    if isinstance(window, tuple):
        window = slice(*window)
    W = X[:, window]
    ok = ~np.isnan(W)
    n = ok.sum(axis=1)
    total = np.where(ok, W, 0.0).sum(axis=1)
    return np.where(n > 0, total / np.maximum(n, 1), np.nan)


#: Shortest plateau: samples and seconds.
_MIN_PLATEAU = (10, 0.02)
#: Plateaus shorter than this fraction of the median plateau belong to a transition
#: (an overshoot's crest).
_TRANSITIONAL = 0.25
#: Width of the running median, s (and its largest number of samples).
_SMOOTH = (0.01, 25)


def _plateaus(P: np.ndarray, dt: float, force_tol: float | None) -> tuple[list, float, float]:
    """Plateaus ``(start, stop, level)`` of the load, the band half-width and the noise."""
    from .noise import difference_noise_level

    N = P.size
    sigma = float(difference_noise_level(P[None]).sd[0])
    span = float(np.ptp(P))
    h = int(min(_SMOOTH[1], max(1, round(_SMOOTH[0] / dt))))
    h += 1 - h % 2  # odd
    if force_tol is None:
        tol = max(5.0 * sigma, 1e-3 * span, 1e-12 * float(np.max(np.abs(P))))
    elif not (np.isfinite(force_tol) and force_tol > 0):
        raise ParameterError(f"force_tol must be finite and positive (N), got {force_tol!r}")
    else:
        tol = float(force_tol)
    if tol <= 0:  # a constant zero load
        return [], 0.0, sigma
    Ps = scipy.ndimage.median_filter(P, size=h, mode="nearest") if h > 1 and sigma > 0 else P
    # band of the smoothed load: its noise is about sigma sqrt(pi / 2h)
    band = tol if force_tol is not None else max(tol * np.sqrt(np.pi / (2 * h)), 1e-3 * span)
    band = max(band, 1e-12 * float(np.max(np.abs(P))))
    runs = []
    i = 0
    while i < N:
        j, total = i, float(Ps[i])
        while j + 1 < N and abs(Ps[j + 1] - total / (j - i + 1)) <= band:
            j += 1
            total += float(Ps[j])
        runs.append((i, j + 1))
        i = j + 1
    min_len = max(_MIN_PLATEAU[0], int(np.ceil(_MIN_PLATEAU[1] / dt)))
    flat = []
    for a, b in runs:
        if b - a < min_len:
            continue
        # the core of the run near its median level (a run may begin on the end of a ramp)
        near = np.flatnonzero(np.abs(Ps[a:b] - np.median(Ps[a:b])) <= 0.5 * band)
        a, b = a + int(near[0]), a + int(near[-1]) + 1
        if b - a < min_len:
            continue
        x = np.arange(b - a, dtype=float)
        x -= x.mean()
        slope = float(x @ (P[a:b] - P[a:b].mean())) / float(x @ x)
        if abs(slope) * (b - a) <= 0.5 * band:
            flat.append([a, b, float(np.mean(P[a:b]))])
    if flat:  # plateaus much shorter than the typical one are part of a transition
        typical = float(np.median([b - a for a, b, _ in flat]))
        flat = [p for p in flat if p[1] - p[0] >= _TRANSITIONAL * typical]
    merged: list[list] = []
    for a, b, level in flat:
        if merged and abs(level - merged[-1][2]) <= band:
            pa, _, _ = merged[-1]
            merged[-1] = [pa, b, float(np.mean(P[pa:b]))]
        else:
            merged.append([a, b, level])
    # extend each plateau over the smoothed samples within the band of its level
    for k, p in enumerate(merged):
        lo = merged[k - 1][1] if k else 0
        hi = merged[k + 1][0] if k + 1 < len(merged) else N
        while p[0] > lo and abs(Ps[p[0] - 1] - p[2]) <= band:
            p[0] -= 1
        while p[1] < hi and abs(Ps[p[1]] - p[2]) <= band:
            p[1] += 1
    # a transition that spans samples: its corners where a line through its middle meets
    # the two levels (a ramp's ends; exact for a linear ramp)
    for k in range(len(merged) - 1):
        a, b = merged[k][1], merged[k + 1][0]
        if b - a < 3:
            continue
        lv0, lv1 = merged[k][2], merged[k + 1][2]
        frac = (Ps[a:b] - lv0) / (lv1 - lv0)
        mid = np.flatnonzero((frac > 0.2) & (frac < 0.8)) + a
        if mid.size < 2:
            continue
        slope, icpt = np.polyfit(mid.astype(float), Ps[mid], 1)
        if slope == 0 or not np.isfinite(slope):
            continue
        on = int(np.ceil((lv0 - icpt) / slope - 1e-9))
        end = int(np.ceil((lv1 - icpt) / slope - 1e-9))
        merged[k][1] = int(np.clip(on, merged[k][0] + 1, a))
        merged[k + 1][0] = int(np.clip(end, b, merged[k + 1][1] - 1))
    return [(a, b, float(np.mean(P[a:b]))) for a, b, _ in merged], tol, sigma


def _onsets_from_plateaus(plateaus: list, t: np.ndarray, P: np.ndarray, tol: float, sigma: float):
    """Onsets and transition ends of the steps between plateaus, or a clear error."""
    if len(plateaus) < 2:
        found = (
            "no plateau"
            if not plateaus
            else f"1 plateau (load {plateaus[0][2]:.4g} N from {t[plateaus[0][0]]:.4g} s to "
            f"{t[plateaus[0][1] - 1]:.4g} s)"
        )
        raise IdentificationError(
            f"no load steps found in P_ext: found {found}, and a load step needs two "
            f"plateaus at different levels (P_ext range {float(np.ptp(P)):.4g} N, noise level "
            f"{sigma:.3g} N, tolerance of a held load {tol:.3g} N); the identification "
            "protocol needs stepwise loading (the load held at two or more levels, each "
            "for at least 20 ms); if it has it, give the onset times of the steps by hand "
            "(steps / --steps)"
        )
    onsets = np.array([p[1] for p in plateaus[:-1]])
    ramp_stops = np.array([p[0] for p in plateaus[1:]])
    return onsets, ramp_stops


def _drift(X: np.ndarray, t: np.ndarray, window: slice, change: np.ndarray) -> float:
    """Largest significant relative drift of the markers over a window."""
    tw = t[window] - t[window].mean()
    worst = 0.0
    for j in range(X.shape[0]):
        y = X[j, window]
        ok = np.isfinite(y)
        if ok.sum() < 3:
            return np.inf
        tt, yy = tw[ok], y[ok]
        tt = tt - tt.mean()
        sxx = float(tt @ tt)
        slope = float(tt @ (yy - yy.mean())) / sxx
        resid = yy - yy.mean() - slope * tt
        se = np.sqrt(float(resid @ resid) / max(yy.size - 2, 1) / sxx)
        if abs(slope) <= 3.0 * se:
            continue
        span = tt.max() - tt.min()
        scale = abs(change[j]) if change[j] != 0 else np.inf
        worst = max(worst, abs(slope) * span / scale if np.isfinite(scale) else np.inf)
    return worst


def segment_recording(
    recording: Recording | Any,
    *,
    steps: Sequence[float] | None = None,
    steady: Sequence[tuple[float, float]] | None = None,
    steady_fraction: float = 0.2,
    settle_tol: float = 1e-3,
    force_tol: float | None = None,
) -> Segmentation:
    """Find the load steps of a recording and the steady-state window of each.

    Parameters
    ----------
    recording : Recording, mapping of str to array_like, or pandas.DataFrame
        With columns ``t`` (s), ``x0..x4`` (m) and ``P_ext`` (N).
    steps : sequence of float, optional
        Onset times of the steps in s, given by hand (each is rounded to the first sample
        at or after it); by default found from the plateaus of ``P_ext`` (module
        docstring).
    steady : sequence of (float, float), optional
        Steady-state windows ``(t_begin, t_end)`` in s, one per step, given by hand; by
        default the last ``steady_fraction`` of each step.
    steady_fraction : float
        Fraction of each step used as its steady-state window, in (0, 1).
    settle_tol : float
        Largest admissible marker drift over the window, relative to the marker's
        displacement change in the step.
    force_tol : float, optional
        Tolerance of a held load in N (half-width of the band of a plateau); default: five
        times the noise level of ``P_ext`` or 1e-3 of its range, whichever is larger.

    Returns
    -------
    Segmentation

    Raises
    ------
    IdentificationError
        If no step is found, a step is too short for a steady window, a hand-given window
        lies outside its step, or ``P_ext`` has missing samples.
    RecordingError
        If a marker column has no observed sample (all NaN).
    """
    recording = as_recording(recording)
    recording.require(("P_ext", *POSITIONS))
    t, _ = check_time_grid(recording.t, "recording.t")
    P = recording["P_ext"]
    if np.isnan(P).any():
        k = int(np.argmax(np.isnan(P)))
        raise IdentificationError(
            f"P_ext has a missing sample at t = {t[k]:.6g} s; the load must be known throughout"
        )
    X = recording.markers
    observed = np.sum(~np.isnan(X), axis=1)
    for name, n in zip(POSITIONS, observed, strict=True):
        if n == 0:
            raise RecordingError(
                f"marker {name} has 0 observed samples (all NaN); every marker x0..x4 is "
                "needed for the identification"
            )
    if not (0 < steady_fraction < 1):
        raise ParameterError(f"steady_fraction must lie in (0, 1), got {steady_fraction!r}")
    if not (np.isfinite(settle_tol) and settle_tol > 0):
        raise ParameterError(f"settle_tol must be finite and positive, got {settle_tol!r}")
    dt = float(t[1] - t[0])
    plateaus, tol, sigma = _plateaus(P, dt, force_tol)
    if steps is not None:
        times = np.asarray(steps, dtype=float)
        if times.ndim != 1 or times.size == 0 or not np.all(np.isfinite(times)):
            raise IdentificationError(
                f"steps must be a non-empty list of onset times in s, got {steps!r}"
            )
        if np.any(np.diff(times) <= 0) or times[0] <= t[0] or times[-1] >= t[-1]:
            raise IdentificationError(
                f"steps must be increasing onset times inside ({t[0]:.6g}, {t[-1]:.6g}) s, "
                f"got {times.tolist()}"
            )
        onsets = np.searchsorted(t, times - 1e-9 * dt)
        ramp_stops = onsets.copy()
    else:
        onsets, ramp_stops = _onsets_from_plateaus(plateaus, t, P, tol, sigma)
    if steady is not None and len(steady) != onsets.size:
        raise IdentificationError(
            f"steady must give one window per step: {onsets.size} steps, {len(steady)} windows"
        )
    bounds = np.concatenate([onsets, [t.size]])

    def window(k: int, a: int, b: int, settle: int) -> tuple[int, int]:
        if steady is not None and k >= 0:
            lo, hi = steady[k]
            i0, i1 = int(np.searchsorted(t, lo)), int(np.searchsorted(t, hi, side="right"))
            if not (a <= i0 < i1 <= b) or i1 - i0 < 3:
                raise IdentificationError(
                    f"step {k + 1}: steady window ({lo:.6g}, {hi:.6g}) s must lie inside the step "
                    f"[{t[a]:.6g}, {t[b - 1]:.6g}] s and hold at least 3 samples"
                )
            return i0, i1
        n = b - a
        w = int(round(steady_fraction * n))
        start = max(b - w, settle)
        if b - start < 3:
            what = "the rest before step 1" if k < 0 else f"step {k + 1}"
            on_plateau = "" if settle <= a else f", {b - settle} of them on its plateau"
            raise IdentificationError(
                f"{what} has only {n} samples{on_plateau}: too short for a steady-state "
                f"window (steady_fraction {steady_fraction})"
            )
        return start, b

    ref0, ref1 = window(-1, 0, int(onsets[0]), 0)
    ref_load = float(np.median(P[ref0:ref1]))
    prev_mean = window_mean(X, slice(ref0, ref1))
    prev_load = ref_load
    out: list[Step] = []
    for k in range(onsets.size):
        a, b = int(bounds[k]), int(bounds[k + 1])
        s0, s1 = window(k, a, b, int(ramp_stops[k]))
        load = float(np.median(P[s0:s1]))
        mean = window_mean(X, slice(s0, s1))
        drift = _drift(X, t, slice(s0, s1), mean - prev_mean)
        work = "lengthening" if load > prev_load else "shortening"
        if load == prev_load:
            raise IdentificationError(
                f"step {k + 1} at t = {t[a]:.6g} s does not change the held load ({load:.6g} N)"
            )
        out.append(
            Step(
                k + 1,
                a,
                b,
                s0,
                s1,
                prev_load,
                load,
                work,
                bool(drift <= settle_tol),
                drift,
                int(ramp_stops[k]),
            )
        )
        prev_mean, prev_load = mean, load
    reference = slice(ref0, ref1) if abs(ref_load) <= tol else None
    return Segmentation(t, out, reference, ref_load, tol, (ref0, ref1), plateaus, sigma)

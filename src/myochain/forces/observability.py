"""Which internal forces a recording determines, and up to which frequency.

A nodal force ``f_i`` moves the five markers through the muscle's frequency response
``H_i(j omega)`` (m/N, the column of ``(j omega I - A)^-1 B`` for ``f_i``, positions only);
an element force moves them through the nodal pattern it acts with (eq. 7). Its
signal-to-noise ratio at frequency ``omega`` is

``SNR_i(omega) = a_i ||H_i(j omega)|| / sigma``

with ``a_i`` the force's size in the recording (the standard deviation of its estimate over
the record, N) and ``sigma`` the marker noise sd (m): a sinusoid of that amplitude moves
the markers, all five taken together, by ``SNR`` times their noise. Where ``SNR < 1`` the
markers cannot tell the force from noise sample by sample; the frequency where it falls
below 1 is the force's **cut-off** (0 when it is below 1 at every frequency).

The estimator's prior does the rest: below the cut-off the band is the data's, above it
the prior's guess. When the other forces show narrow-band content (a spectral peak of
their estimates) above a force's cut-off, that force is reported **not determined** at
that frequency, and its variance gets the floor ``(sigma / ||H_i(j omega_p)||)^2 / 2``:
the variance of the largest sinusoid at ``omega_p`` that would stay below the marker noise.
The band then covers what the recording cannot exclude, and says so.

Together with the smoother's steady-state posterior sd of each force (interior of the
record, given the steps) this is :class:`Observability`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal

from .._plotting import panels, plot_doc
from ..model import Muscle
from ..signals import NODAL_FORCES
from .closures import element_map
from .nodal import UNBALANCED_MAP, UNBALANCED_NAMES

__all__ = ["Observability", "observability", "force_response", "spectral_peaks"]

#: A spectral peak stands this factor above the median of its neighbourhood [f/2, 2f].
PEAK_PROMINENCE = 10.0
#: Lowest frequency bin of a peak (the neighbourhood [f/2, 2f] must be resolved).
MIN_BIN = 8
#: ... and carries at least this share of the signals' variance.
PEAK_SHARE = 0.01
#: Longest Welch segment (samples): a longer record averages more segments instead of
#: resolving finer bins, which keeps the search for lines O(N).
MAX_SEGMENT = 16384
#: Frequencies of the SNR curves, per record (log-spaced from 0.1 Hz to Nyquist).
N_FREQ = 200


def force_response(muscle: Muscle, frequencies: np.ndarray) -> np.ndarray:
    """Marker response to each nodal force, ``H_i(j omega)``.

    Parameters
    ----------
    muscle : Muscle
        The model (eq. 6).
    frequencies : numpy.ndarray, shape (m,)
        Frequencies in Hz.

    Returns
    -------
    numpy.ndarray, shape (m, 5, 4), complex
        Response of ``x0..x4`` (m) to a unit sinusoid of ``f1..f4`` (N).
    """
    A = np.asarray(muscle.nodal_ss.A)
    B = np.asarray(muscle.nodal_ss.B)[:, 1:]
    n = A.shape[0]
    out = np.empty((len(frequencies), 5, B.shape[1]), dtype=complex)
    for k, f in enumerate(np.asarray(frequencies, dtype=float)):
        out[k] = np.linalg.solve(2j * np.pi * f * np.eye(n) - A, B)[:5]
    return out


def spectral_peaks(signals: np.ndarray, dt: float, variance: float | None = None) -> np.ndarray:
    """Frequencies of narrow-band content common to a set of signals.

    Parameters
    ----------
    signals : numpy.ndarray, shape (n, N)
        The signals (any unit), uniformly sampled.
    dt : float
        Sampling interval in s.
    variance : float, optional
        The variance (unit^2) a peak's share is taken of: by default the signals' own,
        summed. The forces' when ``signals`` are what is left of them after their steps:
        the few-percent ripple that a step's uncertain time leaves there is no content
        of the forces.

    Returns
    -------
    numpy.ndarray
        Frequencies (Hz) where the summed Welch spectrum of the linearly detrended signals
        (segments of an eighth of the record, at least 512 and at most
        :data:`MAX_SEGMENT` samples) stands
        :data:`PEAK_PROMINENCE` times above its median over [f/2, 2f] (the peak left out) and carries
        :data:`PEAK_SHARE` of ``variance``, at :data:`MIN_BIN` frequency bins
        or more, in increasing order. Steps and ramps have smooth spectra and give none.
    """
    X = np.asarray(signals, dtype=float)
    N = X.shape[1]
    if N < 64:
        return np.empty(0)
    nper = int(min(N, max(512, min(N // 8, MAX_SEGMENT))))
    f, P = _welch_linear(X, 1.0 / dt, nper)
    S = P.sum(axis=0)
    df = float(f[1] - f[0])
    total = float(np.sum(np.var(X, axis=1))) if variance is None else float(variance)
    out = []
    for k in scipy.signal.find_peaks(S)[0]:
        if k < MIN_BIN:  # the low-frequency bulk of steps and pulses, not a line
            continue
        band = (f >= f[k] / 2) & (f <= f[k] * 2)
        band[max(0, k - 2) : k + 3] = False
        if band.sum() < 3 or S[k] <= PEAK_PROMINENCE * np.median(S[band]):
            continue
        # the peak's share of the signals' variance: a sinusoid, not a ripple
        power = float(np.sum(S[max(0, k - 2) : k + 3]) * df)
        if power >= PEAK_SHARE * total:
            out.append(f[k])
    return np.asarray(out)


def _welch_linear(X: np.ndarray, fs: float, nper: int) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.welch(X, fs, nperseg=nper, detrend="linear", axis=1)``: Hann
    segments overlapping by half, each detrended by its least-squares line, one-sided
    density (unit^2/Hz). The same values (3e-15 relative on 1e6 samples) in a quarter of
    the time: the segments are views of the record and their lines one product each."""
    from numpy.lib.stride_tricks import sliding_window_view

    step = nper - nper // 2
    window = scipy.signal.get_window("hann", nper)
    tc = np.arange(nper) - 0.5 * (nper - 1)
    count = (X.shape[1] - nper) // step + 1
    P = np.empty((X.shape[0], nper // 2 + 1))
    for i, x in enumerate(X):
        seg = sliding_window_view(x, nper)[::step][:count]
        seg = seg - seg.mean(axis=1, keepdims=True) - np.outer(seg @ tc / (tc @ tc), tc)
        P[i] = np.mean(np.abs(np.fft.rfft(seg * window, axis=1)) ** 2, axis=0)
    P /= fs * float(window @ window)
    P[:, 1 : (nper + 1) // 2] *= 2.0  # one-sided: all but 0 and (even nper) Nyquist
    return np.fft.rfftfreq(nper, 1.0 / fs), P


@dataclass
class Observability:
    """What a recording determines about each force (see the module notes).

    Attributes
    ----------
    names : tuple of str
        ``f1..f4`` and the element forces ``P11, P12, P2, P31, P32``.
    posterior_sd : numpy.ndarray, shape (n,)
        Steady-state smoothed sd of each force (N), interior of the record, given the steps.
    scale : numpy.ndarray, shape (n,)
        Size of each force in the recording (sd of its estimate), N.
    frequencies : numpy.ndarray, shape (m,)
        Frequencies of :attr:`snr` (Hz).
    snr : numpy.ndarray, shape (n, m)
        Signal-to-noise ratio of each force at each frequency.
    cutoff : numpy.ndarray, shape (n,)
        Frequency (Hz) where the SNR falls below 1 (0: below 1 everywhere; the Nyquist
        frequency: above 1 up to it).
    noise_sd : float
        Marker noise sd (m).
    content : numpy.ndarray
        Frequencies (Hz) of narrow-band content in the estimated nodal forces.
    undetermined : dict of str to float
        Forces not determined at a frequency with content (Hz), with the variance floor
        added to their bands (:attr:`floor_sd`).
    floor_sd : dict of str to float
        Standard deviation added to the band of each undetermined nodal force (N).
    """

    names: tuple[str, ...]
    posterior_sd: np.ndarray
    scale: np.ndarray
    frequencies: np.ndarray
    snr: np.ndarray
    cutoff: np.ndarray
    noise_sd: float
    content: np.ndarray
    undetermined: dict[str, float] = field(default_factory=dict)
    floor_sd: dict[str, float] = field(default_factory=dict)

    def to_pandas(self):  # noqa: ANN201
        """Table with one row per force: ``posterior_sd`` and ``scale`` (N), ``cutoff_hz``
        (Hz) and ``not_determined_at_hz`` (Hz, NaN when determined)."""
        import pandas as pd

        return pd.DataFrame(
            {
                "posterior_sd": self.posterior_sd,
                "scale": self.scale,
                "cutoff_hz": self.cutoff,
                "not_determined_at_hz": [self.undetermined.get(n, np.nan) for n in self.names],
            },
            index=pd.Index(self.names, name="force"),
        )

    def table(self) -> list[str]:
        """The table as plain lines (for a summary). A force whose estimate varies by no
        more than twice its posterior sd (a force that is zero, or constant, in the
        record) has no size to measure an SNR by: its limit reads "size within 2 sd", not
        the 0 Hz that would read as not determined.

        Returns
        -------
        list of str
        """
        lines = ["force   posterior sd [N]   size [N]   SNR > 1 up to [Hz]"]
        nyq = float(self.frequencies[-1])
        for i, n in enumerate(self.names):
            c = self.cutoff[i]
            cs = f">= {nyq:.0f}" if c >= nyq else f"{c:.3g}"
            if self.scale[i] <= 2.0 * self.posterior_sd[i]:  # (no size to measure it by)
                cs = "size within 2 sd"
            flag = (
                f"   not determined at {self.undetermined[n]:.3g} Hz"
                if n in self.undetermined
                else ""
            )
            lines.append(
                f"{n:<6}  {self.posterior_sd[i]:>16.3g}   {self.scale[i]:>8.3g}   {cs:>18}{flag}"
            )
        return lines

    def warning(self) -> str | None:
        """One plain line when a force is not determined at a frequency with content.

        Returns
        -------
        str or None
        """
        nodal = [n for n in NODAL_FORCES if n in self.undetermined]
        if not nodal:
            return None
        what = ", ".join(f"{n} at {self.undetermined[n]:.3g} Hz" for n in nodal)
        return (
            f"not determined by the markers: {what} (a force of its size moves the markers "
            f"by less than their noise, {self.noise_sd:.2g} m, there); the band is widened "
            "to what the markers cannot exclude. Lower marker noise or a slower protocol helps"
        )

    @plot_doc(panels="SNR against frequency", layout="shape (1, 1)")
    def plot(self, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN201
        """Signal-to-noise ratio of each force against frequency (log-log), with SNR = 1."""
        p = panels(1, 1, ax=ax, fig=fig, figsize=(7, 4))
        a = p.flat[0]
        for i, n in enumerate(self.names):
            a.loglog(self.frequencies, np.maximum(self.snr[i], 1e-6), label=n)
        a.axhline(1.0, color="k", linewidth=0.8, linestyle="--")
        for f in self.content:
            a.axvline(f, color="0.5", linewidth=0.8, linestyle=":")
        a.set_xlabel("frequency [Hz]")
        a.set_ylabel("SNR (force of its size / marker noise)")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize="small", ncol=3)
        return p.done(title, "Which forces the markers determine")


def _cutoff(freq: np.ndarray, snr: np.ndarray) -> float:
    """Highest frequency below which the SNR is at least 1 (log interpolation)."""
    above = snr >= 1.0
    if not above[0]:
        return 0.0
    if above.all():
        return float(freq[-1])
    k = int(np.argmin(above))  # first below
    f0, f1 = np.log(freq[k - 1]), np.log(freq[k])
    s0, s1 = np.log(snr[k - 1]), np.log(snr[k])
    return float(np.exp(f0 + (f1 - f0) * (0.0 - s0) / (s1 - s0)))


def observability(
    muscle: Muscle,
    dt: float,
    noise_sd: float,
    forces: np.ndarray,
    nodal_cov: np.ndarray,
    smooth_part: np.ndarray | None = None,
) -> Observability:
    """The observability view of a joint estimate.

    Parameters
    ----------
    muscle : Muscle
        The model (eq. 6).
    dt : float
        Sampling interval in s.
    noise_sd : float
        Marker noise sd in m.
    forces : numpy.ndarray, shape (4, N)
        Estimated nodal forces (N): their sizes and their narrow-band content.
    nodal_cov : numpy.ndarray, shape (4, 4)
        Steady-state smoothed covariance of the nodal forces (N^2).
    smooth_part : numpy.ndarray, shape (4, N), optional
        The part of ``forces`` that follows their prior (N): the forces less their
        detected steps. Its narrow-band content is what is tested; the steps are
        determined by their own fit (a train of steps repeated every 0.5 s has harmonics
        at 2, 6, 10, 14 .. Hz that a force's prior does not have to follow). Default: the
        forces themselves.

    Returns
    -------
    Observability
    """
    nyq = 0.5 / dt
    freq = np.geomspace(min(0.1, nyq / 10), nyq, N_FREQ)
    H = force_response(muscle, freq)  # (m, 5, 4)
    Lm = element_map()
    # nodal patterns: identity for f1..f4, the columns of eq. 7 for the element forces
    patterns = np.hstack([np.eye(4), UNBALANCED_MAP])
    names = (*NODAL_FORCES, *UNBALANCED_NAMES)
    gain = np.linalg.norm(np.einsum("mci,ij->mcj", H, patterns), axis=1).T  # (n, m), m/N
    # the nodal and element forces are linear in the nodal ones: their sd from a 4 x 4
    # covariance (no (9, N) array of the estimates)
    M = np.vstack([np.eye(forces.shape[0]), Lm])

    def sd(C: np.ndarray) -> np.ndarray:
        return np.sqrt(np.clip(np.einsum("ij,jk,ik->i", M, C, M), 0.0, None))

    scale = sd(np.atleast_2d(np.cov(forces, bias=True)))
    snr = scale[:, None] * gain / noise_sd
    cutoff = np.array([_cutoff(freq, s) for s in snr])
    post = sd(nodal_cov)
    # a peak counts by its share of the forces, also when it is sought in their smooth
    # part (on a record of activation steps at 500 Hz the ripple a step's uncertain time
    # leaves at 21.5 Hz held 2.2 % of the smooth part and 0.002 % of the forces)
    content = spectral_peaks(
        forces if smooth_part is None else smooth_part,
        dt,
        variance=float(np.sum(np.var(forces, axis=1))),
    )
    undetermined: dict[str, float] = {}
    floor: dict[str, float] = {}
    for i, n in enumerate(names):
        above = content[content > cutoff[i]]
        if above.size:
            fp = float(above[0])
            undetermined[n] = fp
            if i < 4:
                g = np.interp(np.log(fp), np.log(freq), gain[i])
                floor[n] = float(noise_sd / g / np.sqrt(2.0))
    return Observability(
        names=names,
        posterior_sd=post,
        scale=scale,
        frequencies=freq,
        snr=snr,
        cutoff=cutoff,
        noise_sd=float(noise_sd),
        content=content,
        undetermined=undetermined,
        floor_sd=floor,
    )

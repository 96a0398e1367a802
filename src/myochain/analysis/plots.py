"""Plots in python-control's style: Bode diagram, pole map, grid of step responses."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .frequency import FrequencyResponse
    from .step import StepAnalysis

__all__ = ["bode_plot", "pole_map", "step_grid", "kernel_plot"]


def _finish(fig, ax, xlabel: str, ylabel: str, title: str, legend_loc: str = "best"):  # noqa: ANN001, ANN202
    """Labels, grid, legend and title in one style."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.4)
    ax.legend(loc=legend_loc, fontsize="small")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def bode_plot(resp: FrequencyResponse, *, title: str | None = None, hz: bool = False):  # noqa: ANN201
    """Bode diagram: magnitude (log scale, unit of each pair) and phase (deg) per pair.

    Parameters
    ----------
    resp : FrequencyResponse
        The responses.
    title : str, optional
        Figure title.
    hz : bool
        Frequency axis in Hz instead of rad/s.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    f = resp.omega / (2 * np.pi) if hz else resp.omega
    for p, r in zip(resp.pairs, resp.response, strict=True):
        ax_m.loglog(f, np.abs(r), label=f"{p.label} [{p.unit}]")
        ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(r))))
    ax_m.set_ylabel("Magnitude [unit of pair]")
    ax_p.set_ylabel("Phase [deg]")
    ax_p.set_xlabel("Frequency [Hz]" if hz else "Frequency [rad/sec]")
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.4)
    ax_m.legend(fontsize="small", loc="best")
    fig.suptitle(title or "Bode plot for " + ", ".join(p.label for p in resp.pairs))
    fig.tight_layout()
    return fig


def pole_map(poles: np.ndarray, *, title: str | None = None):  # noqa: ANN201
    """Pole map with a symmetric-log real axis (poles from -10 to -6e7 1/s).

    Parameters
    ----------
    poles : array_like of complex
        Poles in 1/s.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    poles = np.asarray(poles, dtype=complex)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(poles.real, poles.imag, "x", markersize=10, mew=2, label="poles")
    ax.set_xscale("symlog", linthresh=1.0)
    if np.any(poles.imag != 0):
        ax.set_yscale("symlog", linthresh=1.0)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    return _finish(
        fig, ax, "Real [1/s] (symmetric log)", "Imaginary [1/s]", title or "Pole map", "upper left"
    )


def step_grid(step: StepAnalysis, *, title: str | None = None):  # noqa: ANN201
    """Step responses, one panel per pair, on a log time axis (from the fastest pole).

    Parameters
    ----------
    step : StepAnalysis
        The responses.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    from ..signals import unit_of

    n = len(step.pairs)
    ncol = 1 if n == 1 else 2
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5 * ncol, 2.6 * nrow), squeeze=False)
    pos = step.t > 0
    for ax, p, y, m in zip(axes.flat, step.pairs, step.y, step.metrics, strict=False):
        ax.semilogx(step.t[pos], y[pos])
        ax.axhline(m["SteadyStateValue"], color="k", ls=":", lw=0.8)
        ax.set_title(f"{p.input} to {p.output}", fontsize="medium")
        ax.set_ylabel(f"{p.output} [{unit_of(p.output)}]")
        ax.set_xlabel("Time [s]")
        ax.grid(True, which="both", alpha=0.4)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title or "Step responses (unit step, 1 N)")
    fig.tight_layout()
    return fig


def kernel_plot(kernels, names, *, title: str | None = None):  # noqa: ANN001, ANN201
    """Kernels of eqs. 8-9 against time (log axis from 1e-9 s), each scaled by its peak.

    Parameters
    ----------
    kernels : ConvolutionKernels
        The kernels.
    names : iterable of str
        Kernel names (``"x0"`` or forces).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    t = np.logspace(-9, 0, 600)
    fig, ax = plt.subplots(figsize=(8, 4))
    for n in names:
        k = kernels.kernel(n)(t)
        peak = np.max(np.abs(k))
        ax.semilogx(t, k / peak if peak > 0 else k, label=f"{n} (peak {peak:.3g})")
    return _finish(
        fig, ax, "Time [s]", "k(t) / max|k| [-]", title or "Convolution kernels of eqs. 8-9"
    )

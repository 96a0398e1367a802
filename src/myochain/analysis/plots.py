"""Plots in python-control's style: Bode diagram, pole map, grid of step responses."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import panels, plot_doc

if TYPE_CHECKING:  # pragma: no cover
    from .frequency import FrequencyResponse
    from .step import StepAnalysis

__all__ = ["bode_plot", "pole_map", "step_grid", "kernel_plot"]


def _style(ax, xlabel: str, ylabel: str, legend_loc: str | None = "best") -> None:  # noqa: ANN001
    """Labels, grid and legend in one style."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.4)
    if legend_loc is not None:
        ax.legend(loc=legend_loc, fontsize="small")


@plot_doc(panels="magnitude, phase", layout="shape (2, 1)")
def bode_plot(  # noqa: ANN201
    resp: FrequencyResponse,
    *,
    title: str | None = None,
    hz: bool = False,
    ax: Any = None,
    fig: Any = None,
):
    """Bode diagram: magnitude (log scale, unit of each pair) and phase (deg) per pair.

    Parameters
    ----------
    resp : FrequencyResponse
        The responses.
    hz : bool
        Frequency axis in Hz instead of rad/s.
    """
    p = panels(2, 1, ax=ax, fig=fig, sharex=True, figsize=(8, 6))
    ax_m, ax_p = p.flat
    f = resp.omega / (2 * np.pi) if hz else resp.omega
    for q, r in zip(resp.pairs, resp.response, strict=True):
        ax_m.loglog(f, np.abs(r), label=f"{q.label} [{q.unit}]")
        ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(r))))
    _style(ax_m, "", "Magnitude [unit of pair]")
    _style(ax_p, "Frequency [Hz]" if hz else "Frequency [rad/sec]", "Phase [deg]", None)
    return p.done(title, "Bode plot for " + ", ".join(q.label for q in resp.pairs))


@plot_doc(panels="one", layout="shape (1, 1)")
def pole_map(poles: np.ndarray, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN201
    """Pole map with a symmetric-log real axis (poles from -10 to -6e7 1/s).

    Parameters
    ----------
    poles : array_like of complex
        Poles in 1/s.
    """
    poles = np.asarray(poles, dtype=complex)
    p = panels(1, 1, ax=ax, fig=fig, figsize=(8, 4))
    (a,) = p.flat
    a.plot(poles.real, poles.imag, "x", markersize=10, mew=2, label="poles")
    a.set_xscale("symlog", linthresh=1.0)
    if np.any(poles.imag != 0):
        a.set_yscale("symlog", linthresh=1.0)
    a.axhline(0, color="k", lw=0.5)
    a.axvline(0, color="k", lw=0.5)
    _style(a, "Real [1/s] (symmetric log)", "Imaginary [1/s]", "upper left")
    return p.done(title, "Pole map")


@plot_doc(
    panels="one per pair",
    layout="one column for one pair, else two, the last unused panel hidden; with ax=, shape (n_pairs, 1)",
)
def step_grid(step: StepAnalysis, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN201
    """Step responses, one panel per pair, on a log time axis (from the fastest pole).

    Parameters
    ----------
    step : StepAnalysis
        The responses.
    """
    from ..signals import unit_of

    n = len(step.pairs)
    if ax is not None:
        nrow, ncol = n, 1
    else:
        ncol = 1 if n == 1 else 2
        nrow = -(-n // ncol)
    p = panels(nrow, ncol, ax=ax, fig=fig, figsize=(5 * ncol, 2.6 * nrow))
    pos = step.t > 0
    for a, q, y, m in zip(p.flat, step.pairs, step.y, step.metrics, strict=False):
        a.semilogx(step.t[pos], y[pos])
        a.axhline(m["SteadyStateValue"], color="k", ls=":", lw=0.8)
        a.set_title(f"{q.input} to {q.output}", fontsize="medium")
        _style(a, "Time [s]", f"{q.output} [{unit_of(q.output)}]", None)
    for a in p.flat[n:]:
        a.set_visible(False)
    return p.done(title, "Step responses (unit step, 1 N)")


@plot_doc(panels="one", layout="shape (1, 1)")
def kernel_plot(kernels, names, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN001, ANN201
    """Kernels of eqs. 8-9 against time (log axis from 1e-9 s), each scaled by its peak.

    Parameters
    ----------
    kernels : ConvolutionKernels
        The kernels.
    names : iterable of str
        Kernel names (``"x0"`` or forces).
    """
    t = np.logspace(-9, 0, 600)
    p = panels(1, 1, ax=ax, fig=fig, figsize=(8, 4))
    (a,) = p.flat
    for n in names:
        k = kernels.kernel(n)(t)
        peak = np.max(np.abs(k))
        a.semilogx(t, k / peak if peak > 0 else k, label=f"{n} (peak {peak:.3g})")
    _style(a, "Time [s]", "k(t) / max|k| [-]")
    return p.done(title, "Convolution kernels of eqs. 8-9")

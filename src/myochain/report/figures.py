"""Make a plot readable in a report: displacements in mm, legends beside the curves."""

from __future__ import annotations

import re
from typing import Any

__all__ = ["readable", "finish_panels"]

_METRES = re.compile(r"\[m\]\s*$")


def readable(fig: Any) -> Any:
    """Axes labelled in metres show millimetres; every legend moves to the right of its
    axes, so that no curve is hidden behind it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Changed in place.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``.
    """
    from matplotlib.ticker import FuncFormatter

    moved = False
    for ax in fig.axes:
        label = ax.get_ylabel()
        if _METRES.search(label):
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{1e3 * v:.4g}"))
            ax.set_ylabel(_METRES.sub("[mm]", label))
        if ax.get_legend() is not None:
            handles, labels = ax.get_legend_handles_labels()
            ncol = 2 if len(labels) > 8 else 1
            ax.legend(
                handles,
                labels,
                loc="upper left",
                bbox_to_anchor=(1.0, 1.0),
                fontsize="small",
                ncol=ncol,
            )
            moved = True
    if moved:
        w, h = fig.get_size_inches()
        fig.set_size_inches(max(w, 10.0), h)
    fig.tight_layout()  # once, after every change of size and legend
    return fig


def finish_panels(fig: Any, axes: Any, title: str) -> Any:
    """Grid on every panel, time on the last one's axis and the title.

    The layout is made tight when the figure is saved (:func:`readable`).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    axes : sequence of matplotlib.axes.Axes
        Its panels, top to bottom, sharing the time axis.
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``.
    """
    for ax in axes:
        ax.grid(True)
    axes[-1].set_xlabel("Time [s]")
    fig.suptitle(title)
    return fig

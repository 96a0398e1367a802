"""The one way every ``.plot()`` of myochain gets its axes and returns (internal).

A plot draws into the axes it is given (``ax=``: one per panel), into a figure it is given
(``fig=``: the panels are added to it), or into a new figure; it never creates a figure
when given axes. It returns a :class:`control.ControlPlot`, as python-control's plot
functions do: ``.lines`` (per axes, the Line2D objects drawn), ``.axes`` (2-D array of
Axes, the panel layout) and ``.figure``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

__all__ = ["Panels", "panels", "plot_doc"]

F = TypeVar("F", bound=Callable[..., Any])


def _is_axes(obj: object) -> bool:
    from matplotlib.axes import Axes

    return isinstance(obj, Axes)


class Panels:
    """Axes of one plot, with what the plot drew into them.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
        The figure holding the axes.
    axes : numpy.ndarray of matplotlib.axes.Axes, shape (nrows, ncols)
        The panels, in layout order.
    owned : bool
        Whether the plot created the figure or was handed one (``fig=``): then it sets the
        figure title and the layout; with ``ax=`` it leaves the user's figure alone (but
        for a title the caller asks for).
    """

    def __init__(self, figure: Any, axes: np.ndarray, owned: bool) -> None:
        self.figure = figure
        self.axes = axes
        self.owned = owned
        self._before = [len(a.lines) for a in axes.flat]

    @property
    def flat(self) -> list[Any]:
        """The axes in layout order (row by row)."""
        return list(self.axes.flat)

    def done(self, title: str | None = None, default: str | None = None) -> Any:
        """Title and layout, then the :class:`control.ControlPlot` of what was drawn.

        Parameters
        ----------
        title : str, optional
            The title the caller asked for.
        default : str, optional
            The plot's own title, used on a figure the plot owns.

        Returns
        -------
        control.ControlPlot
        """
        import control

        if self.owned:
            if title or default:
                self.figure.suptitle(title or default)
            self.figure.tight_layout()
        elif title:  # the caller's figure: its title only when asked for
            self.figure.suptitle(title)
        lines = np.empty(self.axes.shape, dtype=object)
        legends = np.empty(self.axes.shape, dtype=object)
        for idx, a, n0 in zip(np.ndindex(self.axes.shape), self.flat, self._before, strict=True):
            lines[idx] = list(a.lines[n0:])
            legends[idx] = a.get_legend()
        return control.ControlPlot(lines, self.axes, self.figure, legend=legends)


def panels(
    nrows: int = 1,
    ncols: int = 1,
    *,
    ax: Any = None,
    fig: Any = None,
    figsize: tuple[float, float] | None = None,
    **subplot_kw: Any,
) -> Panels:
    """The axes a plot of ``nrows x ncols`` panels draws into.

    Parameters
    ----------
    nrows, ncols : int
        Panel layout.
    ax : matplotlib.axes.Axes or sequence of Axes, optional
        Axes to draw into, one per panel in layout order (row by row); no figure is
        created.
    fig : matplotlib.figure.Figure, optional
        Figure to add the panels to (it should be empty).
    figsize : (float, float), optional
        Size in inches of a new figure.
    **subplot_kw
        Passed to :meth:`matplotlib.figure.Figure.subplots` (e.g. ``sharex=True``).

    Returns
    -------
    Panels

    Raises
    ------
    TypeError
        If ``ax`` holds anything but Axes, or ``fig`` is not a Figure, or both are given.
    ParameterError
        If ``ax`` does not hold one Axes per panel.
    """
    from .errors import ParameterError

    n = nrows * ncols
    if ax is not None and fig is not None:
        raise TypeError("give ax (axes to draw into) or fig (a figure to fill), not both")
    if ax is not None:
        items = [ax] if _is_axes(ax) else list(np.asarray(ax, dtype=object).flat)
        bad = [type(a).__name__ for a in items if not _is_axes(a)]
        if bad:
            raise TypeError(f"ax must be a matplotlib Axes or a sequence of Axes, got {bad[0]}")
        if len(items) != n:
            raise ParameterError(
                f"ax must hold {n} axes (one per panel, {nrows} x {ncols}), got {len(items)}"
            )
        axes = np.empty((nrows, ncols), dtype=object)
        for idx, a in zip(np.ndindex(nrows, ncols), items, strict=True):
            axes[idx] = a
        return Panels(items[0].figure, axes, owned=False)
    if fig is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=figsize)
    else:
        from matplotlib.figure import Figure

        if not isinstance(fig, Figure):
            raise TypeError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    axes = np.asarray(fig.subplots(nrows, ncols, squeeze=False, **subplot_kw), dtype=object)
    return Panels(fig, axes, owned=True)


_PARAMETERS = """title : str, optional
    Figure title (each plot has its own by default).
ax : matplotlib.axes.Axes or sequence of Axes, optional
    Axes to draw into, one per panel ({panels}); no figure is created.
fig : matplotlib.figure.Figure, optional
    An empty figure to draw the panels into."""

_RETURNS = """Returns
-------
control.ControlPlot
    ``.lines`` (per axes, the lines drawn), ``.axes`` ({layout}) and ``.figure``."""


def plot_doc(panels: str, layout: str) -> Callable[[F], F]:
    """Complete a plot's docstring with the parameters and the return value all plots share.

    ``title``, ``ax`` and ``fig`` are added at the end of the Parameters section (which is
    made if the docstring has none) and the Returns section is appended.

    Parameters
    ----------
    panels : str
        The panels, in order, e.g. ``"magnitude, phase"``.
    layout : str
        The shape of ``.axes``, e.g. ``"shape (2, 1)"``.

    Returns
    -------
    callable
        The decorator.
    """

    def fill(func: F) -> F:
        import inspect

        doc = inspect.cleandoc(func.__doc__ or "")
        shared = _PARAMETERS.format(panels=panels)
        lines = doc.splitlines()
        if "Parameters" in lines:
            k = lines.index("Parameters") + 2
            while k < len(lines) and not (
                k + 1 < len(lines) and set(lines[k + 1]) == {"-"} and lines[k + 1]
            ):
                k += 1
            while lines[k - 1] == "":
                k -= 1
            lines[k:k] = shared.splitlines()
            doc = "\n".join(lines)
        else:
            doc = f"{doc}\n\nParameters\n----------\n{shared}"
        func.__doc__ = f"{doc.rstrip()}\n\n{_RETURNS.format(layout=layout)}\n"
        return func

    return fill

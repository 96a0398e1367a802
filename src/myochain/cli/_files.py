"""The output files of the sub-commands: folders and figures (internal)."""

from __future__ import annotations

import os

from ..errors import ParameterError

__all__ = ["ensure_parent", "check_figure_path", "save_plot"]


def ensure_parent(path: str) -> None:
    """Create the directory that will hold ``path``."""
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)


def check_figure_path(path: str | None, option: str = "--plot") -> None:
    """Refuse a figure file name whose extension matplotlib cannot write (before any work)."""
    if path is None:
        return
    from matplotlib.backend_bases import FigureCanvasBase

    ext = path.rpartition(".")[2].lower() if "." in os.path.basename(path) else ""
    formats = FigureCanvasBase.get_supported_filetypes()
    if ext not in formats:
        raise ParameterError(
            f"{option} {path!r}: unknown figure format {ext!r}; use one of {sorted(formats)}"
        )


def save_plot(result: object, path: str, *, dpi: int = 120, option: str = "--plot") -> None:
    """Save ``result.plot()`` (a ControlPlot), or a Figure, to ``path`` (non-interactive)."""
    check_figure_path(path, option)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ensure_parent(path)
    fig = (result if hasattr(result, "savefig") else result.plot()).figure
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    print(f"wrote {path}")

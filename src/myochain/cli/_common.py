"""Helpers shared by the sub-commands (internal)."""

from __future__ import annotations

import argparse
import os

from ..parameters import MuscleParameters

__all__ = [
    "add_params_option",
    "load_params",
    "positive_float",
    "ensure_parent",
    "save_plot",
]


def positive_float(text: str) -> float:
    """argparse type: a finite, positive float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {text!r}")
    return value


def add_params_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--params p.json`` (the paper's parameters by default)."""
    parser.add_argument(
        "--params",
        metavar="P.JSON",
        help='muscle parameters as JSON {"K": [5], "L": [5], "m": [5]} in SI '
        "(default: the paper's figure-C values)",
    )


def load_params(path: str | None) -> MuscleParameters:
    """Parameters from ``--params`` or the paper's."""
    return MuscleParameters.paper() if path is None else MuscleParameters.load(path)


def ensure_parent(path: str) -> None:
    """Create the directory that will hold ``path``."""
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)


def save_plot(result: object, path: str, *, dpi: int = 120) -> None:
    """Save ``result.plot()`` (a ControlPlot), or a Figure, to ``path`` (non-interactive)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ensure_parent(path)
    fig = (result if hasattr(result, "savefig") else result.plot()).figure
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    print(f"wrote {path}")

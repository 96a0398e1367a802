"""The muscle-parameter options of the sub-commands (internal)."""

from __future__ import annotations

import argparse

__all__ = ["add_params_option", "load_params", "positive_float", "nonnegative_int"]


def positive_float(text: str) -> float:
    """argparse type: a finite, positive float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite positive number, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0 (a seed, say)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return value


def add_params_option(parser: argparse.ArgumentParser, *, default: bool = True) -> None:
    """Add ``--params p.json`` (the paper's parameters by default, unless ``default`` is
    False: a command whose parameters come from this option or another)."""
    parser.add_argument(
        "--params",
        metavar="P.JSON",
        help='muscle parameters as JSON {"K": [5], "L": [5], "m": [5]} in SI'
        + (" (default: the paper's figure-C values)" if default else ""),
    )


def load_params(path: str | None):  # noqa: ANN201 - MuscleParameters, imported here
    """Parameters from ``--params`` or the paper's."""
    from ..parameters import MuscleParameters

    return MuscleParameters.paper() if path is None else MuscleParameters.load(path)

"""What the demo steps share, and what each returns (a section of the report)."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model import Muscle
from ..parameters import MuscleParameters

__all__ = ["DemoContext", "DemoSection", "DemoReport"]


@dataclass
class DemoSection:
    """One part of the demo report.

    Attributes
    ----------
    title : str
        Heading.
    text : str
        Plain-text summary (printed, and shown preformatted in the report).
    figures : list of str
        PNG file names, relative to the output directory.
    table : list of dict, optional
        Rows of a summary table (same keys in every row).
    """

    title: str
    text: str
    figures: list[str] = field(default_factory=list)
    table: list[dict[str, Any]] | None = None


@dataclass
class DemoContext:
    """What the demo steps share: output directory, model, seed and earlier results."""

    out_dir: str
    params: MuscleParameters
    seed: int = 20100101
    results: dict[str, Any] = field(default_factory=dict)
    verbose: bool = True

    @property
    def muscle(self) -> Muscle:
        if "muscle" not in self.results:
            self.results["muscle"] = Muscle(self.params)
        return self.results["muscle"]

    def rng(self, offset: int = 0) -> np.random.Generator:
        """A seeded generator (distinct per ``offset``)."""
        return np.random.default_rng(self.seed + offset)

    def savefig(self, fig: Any, name: str) -> str:
        """Save a figure (or a plot's ControlPlot) as ``name`` in the output directory.

        Returns ``name``.
        """
        import matplotlib.pyplot as plt

        fig = fig.figure  # a Figure's own figure is itself

        fig.savefig(os.path.join(self.out_dir, name), dpi=110)
        plt.close(fig)
        return name

    def log(self, message: str) -> None:
        if self.verbose:
            print(message, file=sys.stderr, flush=True)


@dataclass
class DemoReport:
    """The sections of a demo run and where they were written."""

    out_dir: str
    sections: list[DemoSection]
    html_path: str

    def __str__(self) -> str:
        parts = []
        for s in self.sections:
            parts.append(f"== {s.title} ==\n{s.text}")
        return "\n\n".join(parts)

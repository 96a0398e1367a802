"""What the steps of a report share: the output folder, the recording, the model and the
results of earlier steps."""

from __future__ import annotations

import os
import shlex
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["ReportContext"]


@dataclass
class ReportContext:
    """What the steps of a report share.

    Attributes
    ----------
    out_dir : str
        Output folder (figures, report.html and the files the commands read).
    params : MuscleParameters, optional
        The muscle; ``None`` until identified (``myochain report`` without ``--params``).
    seed : int
        Seed of the generators of a run that simulates (the demo).
    results : dict
        Results of earlier steps, by name.
    verbose : bool
        Print progress to standard error.
    recording : Recording, optional
        The recording being reported on.
    masses : sequence of 5 floats, optional
        m0..m4 in kg, for identification.
    truth : dict of str to numpy.ndarray, optional
        True signals on the recording's samples (a simulation): ``x0..``, ``v0..``,
        ``a0..`` (SI) and forces (N), drawn and compared where given.
    truth_params : MuscleParameters, optional
        True parameters (a simulation).
    recording_file : str
        Name of the recording's CSV copy in ``out_dir``, which the commands read.
    params_file : str, optional
        Name of the parameter JSON the commands read (``--params``).
    label : str
        Prefix of the progress lines.
    """

    out_dir: str
    params: Any = None
    seed: int = 20100101
    results: dict[str, Any] = field(default_factory=dict)
    verbose: bool = True
    recording: Any = None
    masses: Any = None
    truth: dict[str, np.ndarray] | None = None
    truth_params: Any = None
    recording_file: str = "recording.csv"
    params_file: str | None = None
    label: str = "report"

    @property
    def muscle(self) -> Any:
        """The :class:`~myochain.model.Muscle` of :attr:`params` (built once)."""
        from ..errors import ParameterError
        from ..model import Muscle

        if self.params is None:
            raise ParameterError("the report has no muscle parameters yet: give --params")
        cached = self.results.get("muscle")
        if cached is None or cached.params is not self.params:
            cached = self.results["muscle"] = Muscle(self.params)
        return cached

    def rng(self, offset: int = 0) -> np.random.Generator:
        """A seeded generator (distinct per ``offset``)."""
        return np.random.default_rng(self.seed + offset)

    def savefig(self, fig: Any, name: str, caption: str = "") -> str:
        """Save a figure (or a plot's ControlPlot) as ``name`` in the output folder.

        Parameters
        ----------
        fig : Figure or ControlPlot
            What to save (closed afterwards).
        name : str
            PNG file name.
        caption : str
            One sentence on what the figure shows (kept in :attr:`captions`).

        Returns
        -------
        str
            ``name``.
        """
        import matplotlib.pyplot as plt

        from .figures import readable

        fig = readable(fig.figure)  # a Figure's own figure is itself
        fig.savefig(os.path.join(self.out_dir, name), dpi=110)
        plt.close(fig)
        if caption:
            self.captions[name] = caption
        return name

    @property
    def captions(self) -> dict[str, str]:
        """Caption of each figure saved so far, by file name."""
        return self.results.setdefault("_captions", {})

    def log(self, message: str) -> None:
        """Print a progress line to standard error (when verbose)."""
        if self.verbose:
            print(message, file=sys.stderr, flush=True)

    def command(self, *words: object) -> str:
        """A ``myochain`` command line, its arguments quoted for a POSIX shell."""
        return "myochain " + " ".join(shlex.quote(str(w)) for w in words)

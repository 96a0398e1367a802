"""The main job, ``myochain demo``: the whole pipeline on the paper's model.

The demo is a list of steps (:data:`STEPS`). Each step is a function taking a
:class:`DemoContext` and returning a :class:`DemoSection` (title, text, figures, table);
steps share results through ``context.results``. The sections are printed and written to
a self-contained HTML report with their figures.
"""

from __future__ import annotations

import importlib
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .model import Muscle
from .parameters import PART_NAMES, MuscleParameters

__all__ = ["DemoContext", "DemoSection", "DemoReport", "run_demo", "STEPS"]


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
        """Save a matplotlib figure as ``name`` in the output directory; return ``name``."""
        import matplotlib.pyplot as plt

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


def figure_c_section(ctx: DemoContext) -> DemoSection:
    """Simulate the paper's figure C and check the admissible state."""
    from .admissible import check_admissible
    from .presets import figure_c

    result = figure_c(params=ctx.params)
    ctx.results["figure_c"] = result
    fig = result.plot()
    name = ctx.savefig(fig, "figure_c.png")
    i = int(np.argmin(np.abs(result.t - 0.099)))
    x = [result[f"x{k}"][i] for k in range(5)]
    poles = ctx.muscle.poles
    rows = [
        {
            "part": PART_NAMES[k],
            "K [N/m]": ctx.params.K[k],
            "L [N s/m]": ctx.params.L[k],
            "m [kg]": ctx.params.m[k],
            "x at 0.099 s [mm]": round(1e3 * x[k], 3),
        }
        for k in range(5)
    ]
    report = check_admissible(result)
    text = (
        f"Simulated {result.t.size} samples (dt = {result.t[1] - result.t[0]:g} s, exact "
        f"{result.hold}).\n"
        "Displacements at t = 0.099 s [mm]: "
        + ", ".join(f"x{k} = {round(1e3 * v, 3) + 0.0:+.3f}" for k, v in enumerate(x))
        + f"\nPoles span {poles.real.min():.3g} to {poles.real.max():.3g} 1/s (stiff).\n"
        + str(report)
    )
    return DemoSection("Figure C: forward simulation", text, [name], rows)


#: The demo steps, in order: (name, "module:function").
STEPS: list[tuple[str, str]] = [
    ("figure-c", "myochain.demo:figure_c_section"),
    ("kinematics", "myochain.kinematics.demo_section:kinematics_section"),
    ("analysis", "myochain.analysis.demo_section:analysis_section"),
    ("identification", "myochain.identification.demo_section:identification_section"),
    ("forces", "myochain.forces.demo_section:forces_section"),
]


def _resolve(spec: str) -> Callable[[DemoContext], DemoSection]:
    module, _, func = spec.partition(":")
    return getattr(importlib.import_module(module), func)


def _html(
    sections: list[DemoSection], out_dir: str = ".", seconds: list[float] | None = None
) -> str:
    from . import __version__
    from .report import render_html

    return render_html(
        sections,
        out_dir,
        title="myochain demo report",
        intro="Wojnicz & Wittbrodt's five-part muscle with the paper's parameters, run "
        "end to end. SI units throughout unless a label says otherwise (mm in tables).",
        seconds=seconds,
        footer=f"myochain {__version__}. Figures are embedded and also written as PNG "
        "files beside this report.",
    )


def run_demo(
    out_dir: str = "myochain-demo",
    *,
    params: MuscleParameters | None = None,
    steps: list[str] | None = None,
    verbose: bool = True,
) -> DemoReport:
    """Run the demo steps and write ``report.html`` with its figures to ``out_dir``.

    Parameters
    ----------
    out_dir : str
        Output directory (created).
    params : MuscleParameters, optional
        The paper's parameters by default.
    steps : list of str, optional
        Names of the steps to run (default: all of :data:`STEPS`).
    verbose : bool
        Print progress to standard error.

    Returns
    -------
    DemoReport
        The sections and the path of the report.
    """
    import matplotlib

    matplotlib.use("Agg")
    from .io.atomic import atomic_write_text

    known = dict(STEPS)
    chosen = [n for n, _ in STEPS] if steps is None else list(steps)
    for name in chosen:
        if name not in known:
            raise ValueError(f"unknown demo step {name!r}; expected some of {list(known)}")
    os.makedirs(out_dir, exist_ok=True)
    ctx = DemoContext(out_dir, params or MuscleParameters.paper(), verbose=verbose)
    sections = []
    seconds = []
    for name in chosen:
        t0 = time.perf_counter()
        ctx.log(f"[demo] {name} ...")
        sections.append(_resolve(known[name])(ctx))
        seconds.append(time.perf_counter() - t0)
        ctx.log(f"[demo] {name} done in {seconds[-1]:.1f} s")
    path = os.path.join(out_dir, "report.html")
    atomic_write_text(path, _html(sections, out_dir, seconds))
    return DemoReport(out_dir, sections, path)

"""The main job, ``myochain demo``: the whole pipeline on the paper's model.

The demo is a list of steps (:data:`STEPS`). Each step is a function taking a
:class:`DemoContext` and returning a :class:`DemoSection` (title, text, figures, table);
steps share results through ``context.results``. The sections are printed and written to
a self-contained HTML report with their figures.

The demo composes the capabilities: its modules import them, and nothing under
``myochain.kinematics``, ``identification``, ``forces`` or ``analysis`` imports the demo.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from ..parameters import MuscleParameters
from .analysis import analysis_section
from .context import DemoContext, DemoReport, DemoSection
from .figure_c import figure_c_section
from .forces import forces_section
from .identification import identification_section
from .kinematics import kinematics_section

__all__ = ["DemoContext", "DemoSection", "DemoReport", "run_demo", "STEPS"]

#: The demo steps, in order: (name, function of the context).
STEPS: list[tuple[str, Callable[[DemoContext], DemoSection]]] = [
    ("figure-c", figure_c_section),
    ("kinematics", kinematics_section),
    ("analysis", analysis_section),
    ("identification", identification_section),
    ("forces", forces_section),
]


def _html(
    sections: list[DemoSection], out_dir: str = ".", seconds: list[float] | None = None
) -> str:
    from .. import __version__
    from ..report import render_html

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
    from ..io.atomic import atomic_write_text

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
        sections.append(known[name](ctx))
        seconds.append(time.perf_counter() - t0)
        ctx.log(f"[demo] {name} done in {seconds[-1]:.1f} s")
    path = os.path.join(out_dir, "report.html")
    atomic_write_text(path, _html(sections, out_dir, seconds))
    return DemoReport(out_dir, sections, path)

"""The main job, ``myochain demo``: the whole pipeline on the paper's model.

The demo is a list of steps (:data:`STEPS`). Each step is a function taking a
:class:`DemoContext` and returning a :class:`DemoSection` (title, text, figures, table);
steps share results through ``context.results``. The sections are printed and written to
a self-contained HTML report with their figures.

The demo composes the capabilities: its modules import them, and nothing under
``myochain.kinematics``, ``identification``, ``forces`` or ``analysis`` imports the demo.
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError

if TYPE_CHECKING:
    from ..parameters import MuscleParameters
    from .context import DemoContext, DemoReport, DemoSection

__all__ = ["DemoContext", "DemoSection", "DemoReport", "run_demo", "STEPS", "STEP_NAMES"]

#: The demo steps, in order, with the module and function that make each section
#: (imported when the step runs, so that listing the steps costs nothing).
_SECTIONS: dict[str, str] = {
    "figure-c": "figure_c:figure_c_section",
    "kinematics": "kinematics:kinematics_section",
    "analysis": "analysis:analysis_section",
    "identification": "identification:identification_section",
    "forces": "forces:forces_section",
}
#: Names of the demo steps, in order.
STEP_NAMES: tuple[str, ...] = tuple(_SECTIONS)
_CONTEXT = ("DemoContext", "DemoReport", "DemoSection")


def _section(name: str) -> Callable[[DemoContext], DemoSection]:
    module, _, func = _SECTIONS[name].partition(":")
    return getattr(importlib.import_module(f".{module}", __name__), func)


def __getattr__(name: str) -> Any:
    if name == "STEPS":  # (name, function of the context), in order
        return [(n, _section(n)) for n in STEP_NAMES]
    if name in _CONTEXT:
        from . import context

        return getattr(context, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    from ..parameters import MuscleParameters
    from .context import DemoContext, DemoReport

    chosen = list(STEP_NAMES) if steps is None else list(steps)
    for name in chosen:
        if name not in _SECTIONS:
            raise ParameterError(f"unknown demo step {name!r}; expected some of {list(STEP_NAMES)}")
    os.makedirs(out_dir, exist_ok=True)
    ctx = DemoContext(out_dir, params or MuscleParameters.paper(), verbose=verbose)
    sections = []
    seconds = []
    for name in chosen:
        t0 = time.perf_counter()
        ctx.log(f"[demo] {name} ...")
        sections.append(_section(name)(ctx))
        seconds.append(time.perf_counter() - t0)
        ctx.log(f"[demo] {name} done in {seconds[-1]:.1f} s")
    path = os.path.join(out_dir, "report.html")
    atomic_write_text(path, _html(sections, out_dir, seconds))
    return DemoReport(out_dir, sections, path)

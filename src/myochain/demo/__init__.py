"""The main job, ``myochain demo``: the report on the paper's built-in figure-C recording.

The demo is a report (:mod:`myochain.report`): the same steps, the same page, run on a
figure-C simulation of the paper's muscle sampled at 1 kHz with seeded marker noise and a
gap in one marker, with the simulated truth drawn and compared. Two steps of its own
come first (the figure-C simulation and the analysis of the model), and its
identification runs on a simulated stepwise protocol, since figure C has no settled load
steps. The steps are :data:`STEPS`; each is a function of a
:class:`~myochain.report.ReportContext` returning a :class:`~myochain.report.Section`.

The demo composes the capabilities: its modules import them, and nothing under
``myochain.kinematics``, ``identification``, ``forces`` or ``analysis`` imports the demo.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError

if TYPE_CHECKING:
    from ..parameters import MuscleParameters
    from ..report import ReportContext, ReportResult, Section

__all__ = ["DemoContext", "DemoSection", "DemoReport", "run_demo", "STEPS", "STEP_NAMES"]

#: The demo steps, in order, with the module and function that make each section
#: (imported when the step runs, so that listing the steps costs nothing).
_SECTIONS: dict[str, str] = {
    "figure-c": "myochain.demo.figure_c:figure_c_section",
    "analysis": "myochain.demo.analysis:analysis_section",
    "recording": "myochain.report.recording_section:recording_section",
    "kinematics": "myochain.report.kinematics_section:kinematics_section",
    "identification": "myochain.demo.identification:identification_section",
    "forces": "myochain.report.forces_section:forces_section",
    "verification": "myochain.report.verification_section:verification_section",
}
#: Names of the demo steps, in order.
STEP_NAMES: tuple[str, ...] = tuple(_SECTIONS)
#: Steps that run on the figure-C recording (built before them).
_ON_RECORDING = ("recording", "kinematics", "forces", "verification")
_CONTEXT = ("DemoContext", "DemoReport", "DemoSection")


def _section(name: str) -> Callable[[ReportContext], Section]:
    module, _, func = _SECTIONS[name].partition(":")
    section = getattr(importlib.import_module(module), func)
    if name not in _ON_RECORDING:
        return section

    def on_recording(ctx: ReportContext) -> Section:
        from .recording import figure_c_trial

        figure_c_trial(ctx)
        return section(ctx)

    on_recording.__doc__ = section.__doc__
    return on_recording


def __getattr__(name: str) -> Any:
    if name == "STEPS":  # (name, function of the context), in order
        return [(n, _section(n)) for n in STEP_NAMES]
    if name in _CONTEXT:
        from . import context

        return getattr(context, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def run_demo(
    out_dir: str = "myochain-demo",
    *,
    params: MuscleParameters | None = None,
    steps: list[str] | None = None,
    verbose: bool = True,
    progress: Any = None,
) -> ReportResult:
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
        Print progress and warnings to standard error.
    progress : object, optional
        A progress bar with ``stage(text)``.

    Returns
    -------
    ReportResult
        The sections and the path of the report.
    """
    import matplotlib

    matplotlib.use("Agg")
    from ..parameters import MuscleParameters
    from ..report.context import ReportContext
    from ..report.runner import print_warning, run_steps, write_report

    chosen = list(STEP_NAMES) if steps is None else list(steps)
    for name in chosen:
        if name not in _SECTIONS:
            raise ParameterError(f"unknown demo step {name!r}; expected some of {list(STEP_NAMES)}")
    os.makedirs(out_dir, exist_ok=True)
    params = params or MuscleParameters.paper()
    ctx = ReportContext(out_dir, params, verbose=verbose, masses=params.m, label="demo")
    sections = run_steps(
        ctx,
        [(n, _section(n)) for n in chosen],
        progress=progress,
        on_warning=print_warning if verbose else None,
    )
    return write_report(
        ctx,
        sections,
        title="myochain demo report",
        intro="Wojnicz & Wittbrodt's five-part muscle with the paper's parameters, run end "
        "to end: the report that 'myochain report' writes for a recording, here on the "
        "paper's figure C simulated at 1 kHz with 0.02 mm marker noise and a gap in x2, "
        "with the simulated truth drawn and compared. SI units throughout unless a label "
        "says otherwise (mm for markers).",
        facts=[("recording", "figure C of the paper, simulated (recording.csv)")],
    )

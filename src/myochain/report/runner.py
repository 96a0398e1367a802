"""Run the steps of a report, collecting each step's warnings and diagnostics, and write
the page."""

from __future__ import annotations

import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import warning_text
from .context import ReportContext
from .document import Section, diagnostics_of

__all__ = ["run_steps", "write_report", "ReportResult", "print_warning"]

#: A step: its name and the function of the context that makes its section.
_Step = tuple[str, Callable[[ReportContext], Section]]

#: Warnings that are the business of the libraries myochain uses, not of the user.
_IGNORED = (DeprecationWarning, PendingDeprecationWarning)


@dataclass
class ReportResult:
    """The sections of a report run and where they were written.

    Attributes
    ----------
    out_dir : str
        Output folder.
    sections : list of Section
        In the order of the page.
    html_path : str
        Path of ``report.html``.
    """

    out_dir: str
    sections: list[Section]
    html_path: str

    @property
    def warnings(self) -> list[str]:
        """Every warning of every step, one line each, in order."""
        return [w for s in self.sections for w in s.warnings]

    def __str__(self) -> str:
        parts = []
        for s in self.sections:
            body = s.text
            if s.warnings:
                body += "\n" + "\n".join(f"warning: {w}" for w in s.warnings)
            parts.append(f"== {s.title} ==\n{body}")
        return "\n\n".join(parts)


def _carried_warnings(result: Any) -> list[str]:
    """The warning lines a result carries in a ``warnings`` list, if it has one."""
    lines = getattr(result, "warnings", None)
    if not isinstance(lines, list | tuple):
        return []
    return [line for line in lines if isinstance(line, str)]


def print_warning(line: str) -> None:
    """Print a warning line on standard error.

    Parameters
    ----------
    line : str
        The warning, one plain line.
    """
    print(f"warning: {line}", file=sys.stderr, flush=True)


def run_steps(
    ctx: ReportContext,
    steps: Sequence[_Step],
    *,
    progress: Any = None,
    on_warning: Callable[[str], None] | None = print_warning,
) -> list[Section]:
    """Run the steps in order; each section gets its warnings, diagnostics and run time.

    Parameters
    ----------
    ctx : ReportContext
        Shared by the steps.
    steps : sequence of (str, callable)
        Name and function of each step.
    progress : object, optional
        Anything with ``stage(text)`` (the command line's progress bar); told the name of
        each step as it starts.
    on_warning : callable, optional
        Called with each warning line as it is collected (default: print it on standard
        error); ``None`` to stay silent.

    Returns
    -------
    list of Section
    """
    sections = []
    for name, func in steps:
        if progress is not None:
            progress.stage(name)
        ctx.log(f"[{ctx.label}] {name} ...")
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for category in _IGNORED:
                warnings.simplefilter("ignore", category)
            section = func(ctx)
        section.seconds = time.perf_counter() - t0
        # the warnings its results carry (an internal-force estimate lists its own), then
        # those raised while it ran
        carried = [w for result in section.results for w in _carried_warnings(result)]
        for line in [*carried, *(warning_text(w.message) for w in caught)]:
            if line not in section.warnings:
                section.warnings.append(line)
                if on_warning is not None:
                    on_warning(line)
        for result in section.results:
            section.diagnostics.update(diagnostics_of(result))
        if "verdict" in section.diagnostics:
            section.verdict = f"{section.headline}; diagnostics: {section.diagnostics['verdict']}"
        for fig in section.figures:
            if fig in ctx.captions and fig not in section.captions:
                section.captions[fig] = ctx.captions[fig]
        sections.append(section)
        ctx.log(f"[{ctx.label}] {name} done in {section.seconds:.1f} s")
    return sections


def write_report(
    ctx: ReportContext,
    sections: list[Section],
    *,
    title: str,
    intro: str = "",
    facts: Sequence[tuple[str, str]] = (),
) -> ReportResult:
    """Write ``report.html`` for the sections into the context's output folder.

    Parameters
    ----------
    ctx : ReportContext
        Gives the output folder.
    sections : list of Section
        From :func:`run_steps`.
    title, intro : str
        Page title and opening paragraph.
    facts : sequence of (str, str)
        Name and value lines shown above the summary.

    Returns
    -------
    ReportResult
    """
    from .. import __version__
    from ..io.atomic import atomic_write_text
    from .render import render_html

    path = os.path.join(ctx.out_dir, "report.html")
    html = render_html(
        sections,
        ctx.out_dir,
        title=title,
        intro=intro,
        facts=facts,
        footer=f"myochain {__version__}. SI units unless a label says otherwise. Figures "
        "are embedded and also written as PNG files beside this report.",
    )
    atomic_write_text(path, html)
    return ReportResult(ctx.out_dir, sections, path)

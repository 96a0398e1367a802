"""Reports: one HTML page with its figures for a run of the pipeline.

``myochain report RECORDING --out DIR`` and ``myochain demo`` share this package: a run is
a list of steps, each a function of a :class:`ReportContext` returning a
:class:`Section` (text, tables, figures with captions, the commands that reproduce its
numbers); :func:`run_steps` runs them with progress on standard error and collects every
warning of each step and the diagnostics of its results; :func:`render_html` writes the
page from a Jinja2 template with autoescaping, so that no text from a file (a marker
label, a metadata value) can become markup.

The report composes the capabilities (kinematics, identification, forces); nothing under
them imports it.
"""

from __future__ import annotations

from .._lazy import lazy_exports

#: Exported name -> module that defines it (imported on first use).
_EXPORTS = {
    "Section": ".document",
    "ReportContext": ".context",
    "render_html": ".render",
    "run_steps": ".runner",
    "write_report": ".runner",
    "run_report": ".pipeline",
    "REPORT_STEPS": ".pipeline",
    "ReportResult": ".runner",
}

__all__ = [
    "Section",
    "ReportContext",
    "ReportResult",
    "render_html",
    "run_steps",
    "write_report",
    "run_report",
    "REPORT_STEPS",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

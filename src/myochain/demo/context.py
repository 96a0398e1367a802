"""What the demo steps share, and what each returns: the report's context and sections.

The demo is a report (:mod:`myochain.report`) on the built-in figure-C recording; these
names are kept for the demo's steps and callers.
"""

from __future__ import annotations

from ..report.context import ReportContext
from ..report.document import Section
from ..report.runner import ReportResult

__all__ = ["DemoContext", "DemoSection", "DemoReport"]

#: The context the demo's steps share (:class:`myochain.report.ReportContext`).
DemoContext = ReportContext
#: One part of the demo report (:class:`myochain.report.Section`).
DemoSection = Section
#: The sections of a demo run and where they were written.
DemoReport = ReportResult

"""The report as one HTML page, from a Jinja2 template with autoescaping.

Every text that reaches the page (titles, section texts, table cells, captions, warning
lines, marker labels and metadata read from a file) is escaped by the template engine;
the template itself is the only markup. The figures are PNG files beside the report; each
is embedded in the page (as a ``data:`` URI, so the HTML file alone can be mailed or
archived) and links to its PNG file.
"""

from __future__ import annotations

import base64
import os
import re
from collections.abc import Sequence
from typing import Any

from .document import Section

__all__ = ["render_html"]


def _slug(title: str, used: set[str]) -> str:
    base = re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-") or "section"
    slug, i = base, 2
    while slug in used:
        slug, i = f"{base}-{i}", i + 1
    used.add(slug)
    return slug


def _cell(value: Any) -> dict[str, str]:
    """Text and alignment class of a table cell."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return {"text": str(value), "cls": "text"}
    if isinstance(value, float):
        return {"text": f"{value + 0.0:.6g}", "cls": ""}  # + 0.0: no "-0" in a table
    return {"text": str(value), "cls": ""}


def _table(rows: Sequence[dict[str, Any]] | None) -> dict[str, Any] | None:
    if not rows:
        return None
    keys: list[str] = []
    for row in rows:
        keys.extend(k for k in row if k not in keys)
    body = [[_cell(row.get(k, "")) for k in keys] for row in rows]
    head = [{"text": k, "cls": c["cls"]} for k, c in zip(keys, body[0], strict=True)]
    return {"head": head, "body": body}


def _diagnostic_rows(diagnostics: dict[str, Any]) -> list[dict[str, str]]:
    """Diagnostics as (name, value) rows, nested mappings flattened with dots."""
    rows: list[dict[str, str]] = []

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        elif isinstance(value, (list, tuple)) and value and all(isinstance(v, dict) for v in value):
            for i, v in enumerate(value):
                walk(f"{prefix}[{i}]", v)
        else:
            text = f"{value:.4g}" if isinstance(value, float) else str(value)
            rows.append({"name": prefix, "value": text})

    walk("", diagnostics)
    return rows


def _figure(out_dir: str, name: str, caption: str) -> dict[str, Any]:
    path = os.path.join(out_dir, name)
    fig: dict[str, Any] = {"name": name, "caption": caption, "data": None}
    if os.path.isfile(path):
        with open(path, "rb") as fh:
            fig["data"] = "data:image/png;base64," + base64.b64encode(fh.read()).decode("ascii")
    return fig


def _environment() -> Any:
    import jinja2

    return jinja2.Environment(
        loader=jinja2.PackageLoader("myochain.report", "templates"),
        autoescape=True,  # every value is escaped unless the template says otherwise
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def render_html(
    sections: Sequence[Section],
    out_dir: str,
    *,
    title: str = "myochain report",
    intro: str = "",
    seconds: Sequence[float] | None = None,
    footer: str = "",
    facts: Sequence[tuple[str, str]] = (),
) -> str:
    """The report as one HTML page.

    Parameters
    ----------
    sections : sequence of Section
        Each with ``title``, ``text``, ``figures`` (PNG names relative to ``out_dir``),
        ``table`` and, when present, ``captions``, ``verdict``, ``commands``,
        ``warnings`` and ``diagnostics``.
    out_dir : str
        Folder of the report and its figures.
    title : str
        Page title.
    intro : str
        Paragraph under the title (plain text).
    seconds : sequence of float, optional
        Run time of each section, s (default: each section's ``seconds``).
    footer : str
        Closing line (plain text).
    facts : sequence of (str, str)
        Name and value lines shown above the summary (e.g. the recording's file).

    Returns
    -------
    str
        The HTML document. A figure that does not exist is flagged in the page, not
        silently dropped.
    """
    used: set[str] = {"summary", "warnings", "reproduce"}
    items = []
    for i, s in enumerate(sections):
        secs = seconds[i] if seconds is not None else getattr(s, "seconds", None)
        captions = getattr(s, "captions", {}) or {}
        items.append(
            {
                "slug": _slug(s.title, used),
                "title": s.title,
                "text": s.text,
                "headline": getattr(s, "headline", s.text.strip().split("\n")[0]),
                "seconds": "" if secs is None else f"{secs:.2f}",
                "table": _table(s.table),
                "figures": [_figure(out_dir, f, captions.get(f, "")) for f in s.figures],
                "commands": list(getattr(s, "commands", []) or []),
                "warnings": list(getattr(s, "warnings", []) or []),
                "diagnostics": _diagnostic_rows(getattr(s, "diagnostics", {}) or {}),
            }
        )
    return (
        _environment()
        .get_template("report.html.j2")
        .render(title=title, intro=intro, footer=footer, sections=items, facts=list(facts))
    )

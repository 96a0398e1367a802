"""A self-contained HTML report: table of contents, a summary table, and per section its
text, table and figures.

The figures are PNG files beside the report; each is embedded in the page (as a ``data:``
URI, so the HTML file alone can be mailed or archived) and links to its PNG file.
"""

from __future__ import annotations

import base64
import html
import os
import re
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

__all__ = ["render_html", "ReportSection"]

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;max-width:1000px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #2a6f97;padding-bottom:.2em}
h2{border-bottom:1px solid #ccc;padding-bottom:.15em;margin-top:2em}
nav{background:#f5f8fa;border:1px solid #d8e2ea;padding:.6em 1.2em;border-radius:4px}
nav ol{margin:.3em 0}
pre{background:#f4f4f4;padding:.8em;overflow-x:auto;font-size:90%}
table{border-collapse:collapse;margin:1em 0;font-size:92%}
td,th{border:1px solid #bbb;padding:.25em .6em;text-align:right}
th{background:#eef3f7}td.text,th.text{text-align:left}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:85%;color:#555}
.missing{color:#a00;font-weight:bold}
footer{margin-top:3em;font-size:85%;color:#666}
"""


class ReportSection(Protocol):
    """What a report section provides (e.g. :class:`myochain.demo.DemoSection`)."""

    title: str
    text: str
    figures: list[str]
    table: list[dict[str, Any]] | None


def _slug(title: str, used: set[str]) -> str:
    base = re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-") or "section"
    slug, i = base, 2
    while slug in used:
        slug, i = f"{base}-{i}", i + 1
    used.add(slug)
    return slug


def _cell(value: Any) -> tuple[str, str]:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return html.escape(str(value)), "text"
    if isinstance(value, float):
        return html.escape(f"{value + 0.0:.6g}"), ""  # + 0.0: no "-0" in a table
    return html.escape(str(value)), ""


def _table(rows: Sequence[Mapping[str, Any]]) -> str:
    keys: list[str] = []
    for row in rows:
        keys.extend(k for k in row if k not in keys)
    first = [_cell(rows[0].get(k, "")) for k in keys]
    head = "".join(
        f'<th class="{cls}">{html.escape(k)}</th>' for k, (_, cls) in zip(keys, first, strict=True)
    )
    body = []
    for row in rows:
        cells = [_cell(row.get(k, "")) for k in keys]
        body.append("<tr>" + "".join(f'<td class="{c}">{v}</td>' for v, c in cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _figure(out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    ref = html.escape(name)
    if not os.path.isfile(path):
        return f'<p class="missing">Figure {ref} was not written.</p>'
    with open(path, "rb") as fh:
        data = base64.b64encode(fh.read()).decode("ascii")
    return (
        f'<figure><a href="{ref}"><img src="data:image/png;base64,{data}" alt="{ref}"></a>'
        f'<figcaption><a href="{ref}">{ref}</a></figcaption></figure>'
    )


def render_html(
    sections: Sequence[ReportSection],
    out_dir: str,
    *,
    title: str = "myochain demo report",
    intro: str = "",
    seconds: Sequence[float] | None = None,
    footer: str = "",
) -> str:
    """The report as one HTML page.

    Parameters
    ----------
    sections : sequence of section objects
        Each with ``title``, ``text``, ``figures`` (PNG names relative to ``out_dir``)
        and ``table`` (list of dicts, or None).
    out_dir : str
        Folder of the report and its figures.
    title : str
        Page title.
    intro : str
        Paragraph under the title (plain text).
    seconds : sequence of float, optional
        Run time of each section, s, shown in the summary table.
    footer : str
        Closing line (plain text).

    Returns
    -------
    str
        The HTML document. A figure that does not exist is flagged in the page, not
        silently dropped.
    """
    used: set[str] = {"summary"}
    slugs = [_slug(s.title, used) for s in sections]
    out = [
        "<!DOCTYPE html>",
        f'<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    if intro:
        out.append(f"<p>{html.escape(intro)}</p>")
    summary = []
    for i, (s, slug) in enumerate(zip(sections, slugs, strict=True)):
        lines = s.text.strip().splitlines()
        summary.append(
            {
                "section": f'<a href="#{slug}">{html.escape(s.title)}</a>',
                "time [s]": "" if seconds is None else f"{seconds[i]:.2f}",
                "figures": str(len(s.figures)),
                "table rows": str(len(s.table or [])),
                "first line": html.escape(lines[0] if lines else ""),
            }
        )
    out.append('<nav><strong>Contents</strong><ol><li><a href="#summary">Summary</a></li>')
    out.extend(
        f'<li><a href="#{slug}">{html.escape(s.title)}</a></li>'
        for s, slug in zip(sections, slugs, strict=True)
    )
    out.append("</ol></nav>")
    keys = ["section", "time [s]", "figures", "table rows", "first line"]
    out.append('<section id="summary"><h2>Summary</h2><table><thead><tr>')
    out.append("".join(f'<th class="text">{k}</th>' for k in keys) + "</tr></thead><tbody>")
    for row in summary:  # cells are escaped above (the section cell is a link)
        out.append("<tr>" + "".join(f'<td class="text">{row[k]}</td>' for k in keys) + "</tr>")
    out.append("</tbody></table></section>")
    for s, slug in zip(sections, slugs, strict=True):
        out.append(f'<section id="{slug}"><h2>{html.escape(s.title)}</h2>')
        if s.text:
            out.append(f"<pre>{html.escape(s.text)}</pre>")
        if s.table:
            out.append(_table(s.table))
        out.extend(_figure(out_dir, f) for f in s.figures)
        out.append("</section>")
    if footer:
        out.append(f"<footer>{html.escape(footer)}</footer>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"

"""The demo writes a report whose every figure exists, with contents and summary."""

from __future__ import annotations

import base64
from html import escape
from html.parser import HTMLParser
from pathlib import Path

import pytest

from myochain.demo import DemoSection, run_demo
from myochain.report import render_html

PNG = b"\x89PNG\r\n\x1a\n"


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.img: list[str] = []
        self.href: list[str] = []
        self.ids: list[str] = []
        self.h2: int = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.img.append(a["src"])
        if tag == "a" and "href" in a:
            self.href.append(a["href"])
        if "id" in a:
            self.ids.append(a["id"])
        self.h2 += tag == "h2"


def _parse(path: Path) -> _Links:
    p = _Links()
    p.feed(path.read_text(encoding="utf-8"))
    return p


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The whole demo, every step (about 15 s): the report ``myochain demo`` writes."""
    out = tmp_path_factory.mktemp("demo")
    report = run_demo(str(out), verbose=False)
    return out, report


def test_every_referenced_figure_exists(demo):
    out, report = demo
    links = _parse(Path(report.html_path))
    files = [h for h in links.href if not h.startswith("#")]
    assert "figure_c.png" in files
    # Every figure a section lists is in the page, and nothing else is.
    assert sorted(set(files)) == sorted({f for sec in report.sections for f in sec.figures})
    for name in files:
        assert (out / name).is_file(), name
        assert (out / name).read_bytes()[:8] == PNG
    # Embedded copies are the same PNG files.
    assert links.img
    for src in links.img:
        head, _, data = src.partition(",")
        assert head == "data:image/png;base64"
        assert base64.b64decode(data) in {(out / f).read_bytes() for f in files}


def test_contents_and_summary(demo):
    _, report = demo
    links = _parse(Path(report.html_path))
    anchors = [h[1:] for h in links.href if h.startswith("#")]
    assert "summary" in anchors
    assert set(anchors) <= set(links.ids)  # every contents entry points at a section
    html = Path(report.html_path).read_text(encoding="utf-8")
    assert "Figure C: forward simulation" in html
    assert "x at 0.099 s [mm]" in html  # the section's table
    assert links.h2 == 1 + len(report.sections)  # the summary, then one per step
    for section in report.sections:
        assert escape(section.title) in html


def test_command_line_demo(tmp_path, capsys):
    from myochain.cli import main

    out = tmp_path / "cli-demo"
    assert main(["demo", "--out", str(out), "--steps", "figure-c", "--quiet"]) == 0
    assert f"report: {out / 'report.html'}" in capsys.readouterr().out
    links = _parse(out / "report.html")
    assert all((out / h).is_file() for h in links.href if not h.startswith("#"))


def test_missing_figure_is_flagged_not_dropped(tmp_path):
    section = DemoSection("Lost", "text", figures=["nope.png"])
    html = render_html([section], str(tmp_path))
    assert "Figure nope.png was not written." in html
    assert "<img" not in html

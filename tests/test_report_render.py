"""The report's page and step runner without running the pipeline: escaping of every text
slot, flagged missing figures, warnings and diagnostics collected from any step."""

from __future__ import annotations

import warnings
from html.parser import HTMLParser

import matplotlib
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from myochain.errors import MyochainWarning  # noqa: E402
from myochain.report import ReportContext, Section, render_html, run_steps  # noqa: E402

EVIL = '<img src=x onerror="window.bad=1">&<script>alert(1)</script>'


class _Tags(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def _tags(text: str) -> list[tuple[str, dict]]:
    p = _Tags()
    p.feed(text)
    return p.tags


def test_every_text_slot_is_escaped(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    ctx = ReportContext(str(tmp_path))
    name = ctx.savefig(fig, "f.png", f"caption {EVIL}")
    section = Section(
        f"title {EVIL}",
        f"text {EVIL}",
        [name],
        [{f"col {EVIL}": f"cell {EVIL}", "n": 1.5}],
        captions=dict(ctx.captions),
        verdict=f"verdict {EVIL}",
        commands=[f"myochain smooth {EVIL}"],
        warnings=[f"warning {EVIL}"],
        diagnostics={"verdict": f"ok {EVIL}", "nested": {"k": EVIL}},
    )
    page = render_html(
        [section], str(tmp_path), title=f"page {EVIL}", intro=EVIL, facts=[(EVIL, EVIL)]
    )
    # Not one script, and the only images are the figure, whose source is a data URI.
    tags = _tags(page)
    assert not [t for t, _ in tags if t == "script"]
    imgs = [a for t, a in tags if t == "img"]
    assert len(imgs) == 1 and imgs[0]["src"].startswith("data:image/png;base64,")
    assert not any("onerror" in a for _, a in tags)
    assert EVIL not in page
    escaped = EVIL.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    # Each of the 14 slots carries the text once, escaped (quotes may be escaped too).
    assert page.replace("&#34;", '"').count(escaped) >= 14
    assert (tmp_path / "f.png").is_file()


def test_missing_figure_is_flagged(tmp_path):
    page = render_html([Section("Lost", "text", figures=["nope.png"])], str(tmp_path))
    assert "Figure nope.png was not written." in page
    assert "<img" not in page


class _Result:
    """A result object of some future capability, with diagnostics of its own."""

    diagnostics = {"verdict": "suspect", "residual sd ratio": 1.8}


def test_runner_collects_warnings_and_diagnostics(tmp_path):
    def noisy(ctx):
        warnings.warn(
            MyochainWarning("first thing", hint="python hint", cli_hint="--opt"), stacklevel=2
        )
        warnings.warn(
            MyochainWarning("first thing", hint="python hint", cli_hint="--opt"), stacklevel=2
        )
        warnings.warn("a plain warning\nover two lines", UserWarning, stacklevel=2)
        warnings.warn("library internals", DeprecationWarning, stacklevel=2)
        return Section("Noisy", "did things", results=[_Result()])

    def clean(ctx):
        return Section("Clean", "nothing to say")

    seen: list[str] = []
    ctx = ReportContext(str(tmp_path), verbose=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing escapes the runner
        noisy_s, clean_s = run_steps(ctx, [("a", noisy), ("b", clean)], on_warning=seen.append)
    # One line per distinct warning, the command-line advice, no deprecations.
    assert noisy_s.warnings == ["first thing; --opt", "a plain warning over two lines"]
    assert seen == noisy_s.warnings
    assert clean_s.warnings == []  # a clean step gets no warning
    assert noisy_s.diagnostics == _Result.diagnostics
    assert noisy_s.headline == "did things; diagnostics: suspect"
    assert noisy_s.seconds is not None and noisy_s.seconds >= 0
    page = render_html([noisy_s, clean_s], str(tmp_path))
    summary = page[page.index('id="summary"') : page.index('id="reproduce"')]
    for line in noisy_s.warnings:
        assert line in summary
    assert "residual sd ratio" in page and "1.8" in page


class _Written:
    """A result whose diagnostics are only in what it writes (``to_dict()``)."""

    def to_dict(self):
        return {"K": [1.0], "diagnostics": {"verdict": "ok", "problems": []}}


def test_diagnostics_found_in_every_form():
    from myochain.report.document import diagnostics_of

    assert diagnostics_of(_Result()) == _Result.diagnostics
    assert diagnostics_of(_Written()) == {"verdict": "ok", "problems": []}
    assert diagnostics_of({"diagnostics": {"verdict": "failed"}}) == {"verdict": "failed"}
    assert diagnostics_of(object()) == {}  # a result without diagnostics adds nothing


def test_cli_refuses_what_it_cannot_report_on(tmp_path, capsys):
    from myochain.cli import main

    (tmp_path / "load.csv").write_text("t,P_ext\n0,0\n0.001,1\n0.002,1\n")
    argv = ["report", str(tmp_path / "load.csv")]
    assert main([*argv, "--masses", "1,1,1,1,1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress lines
    assert (
        err.startswith("myochain report: error:") and "has no ['x0', 'x1', 'x2', 'x3', 'x4']" in err
    )
    assert not (tmp_path / "o").exists()  # nothing written for a recording it refused
    (tmp_path / "map.json").write_text("[1, 2]")
    status = main(
        [
            *argv,
            "--masses",
            "1,1,1,1,1",
            "--mapping",
            str(tmp_path / "map.json"),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert status == 2
    assert "map.json" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # neither --params nor --masses
        main([*argv, "--out", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()

"""``myochain report`` on a C3D recording written here with ezc3d, whose first marker's
label holds markup: every text from the file is escaped, every figure exists and loads
(headless Chromium where installed), every warning of the run is in the summary."""

from __future__ import annotations

import contextlib
import html
import io
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import ezc3d  # the [test] extra installs it: no skip
import numpy as np
import pytest

from myochain import Muscle, MuscleParameters
from myochain.cli import main
from myochain.identification import simulate_protocol, stepwise_protocol

#: A label that would run a script if the report pasted it into the page unescaped.
LABEL = "<script>window.pwned=1</script>&INS"
LABELS = (LABEL, "B1", "B2", "B3", "B4", "ORIGIN")
RATE = 500.0
PAPER = MuscleParameters.paper()
MASSES = ",".join(repr(float(v)) for v in PAPER.m)
PNG = b"\x89PNG\r\n\x1a\n"


def _write_c3d(path: Path) -> None:
    # Two load levels of 0.4 s at 500 Hz: short enough for a fast test and too short to
    # settle, so the paper's method warns on every step (the run has warnings to report).
    protocol = stepwise_protocol((10.0, 20.0), step_duration=0.4, rate=RATE)
    rec = simulate_protocol(Muscle(PAPER), protocol, noise_sd=2e-5, rng=np.random.default_rng(3))
    n = rec.t.size
    pts = np.ones((4, len(LABELS), n))
    pts[:3] = 0.0
    for k in range(5):  # along +y, the line of action towards the origin marker, in mm
        pts[1, k] = 1e3 * (0.05 * k + rec[f"x{k}"])
    pts[1, 5] = 300.0
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [RATE]
    c["parameters"]["POINT"]["LABELS"]["value"] = LABELS
    c.add_parameter("POINT", "UNITS", ["mm"])
    c["data"]["points"] = pts
    c["parameters"]["ANALOG"]["RATE"]["value"] = [RATE]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Force",)
    c["parameters"]["ANALOG"]["UNITS"]["value"] = ("N",)
    c["data"]["analogs"] = rec.P_ext[None, None, :]
    c.write(str(path))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One report (about 20 s of CPU): the CLI on the C3D file, with its stdout and stderr."""
    d = tmp_path_factory.mktemp("report")
    _write_c3d(d / "trial.c3d")
    names = dict(zip(("x0", "x1", "x2", "x3", "x4", "origin"), LABELS, strict=True))
    (d / "map.json").write_text(json.dumps({"markers": names, "analog": {"P_ext": "Force"}}))
    out = d / "out"
    # capsys is function-scoped: redirect the streams of this one run by hand.
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(
            [
                "report",
                str(d / "trial.c3d"),
                "--mapping",
                str(d / "map.json"),
                "--masses",
                MASSES,
                "--out",
                str(out),
            ]
        )
    return status, out, stdout.getvalue(), stderr.getvalue()


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.img: list[str] = []
        self.links: list[str] = []
        self.scripts = 0
        self.captions: list[str] = []
        self._in_caption = False
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.scripts += tag == "script"
        if tag == "img":
            self.img.append(a["src"])
        if tag == "a" and not a.get("href", "#").startswith("#"):
            self.links.append(a["href"])
        if tag == "figcaption":
            self._in_caption = True
            self.captions.append("")

    def handle_endtag(self, tag):
        if tag == "figcaption":
            self._in_caption = False

    def handle_data(self, data):
        self.text.append(data)
        if self._in_caption:
            self.captions[-1] += data


def _page(out: Path) -> tuple[str, _Page]:
    text = (out / "report.html").read_text(encoding="utf-8")
    p = _Page()
    p.feed(text)
    return text, p


def _warnings(stderr: str) -> list[str]:
    prefix = "myochain report: warning: "
    return [line[len(prefix) :] for line in stderr.splitlines() if line.startswith(prefix)]


def test_escaped_and_every_figure_exists(run):
    status, out, stdout, stderr = run
    assert status == 0, stderr
    text, page = _page(out)
    # The label reaches the page only as text: no script element at all, and the
    # escaped form is there.
    assert page.scripts == 0
    assert LABEL not in text
    assert html.escape(LABEL) in text
    assert LABEL in "".join(page.text)  # what a reader sees
    figures = sorted({h for h in page.links if h.endswith(".png")})
    assert {"recording.png", "kinematics.png", "identification_residuals.png"} <= set(figures)
    assert {"forces_joint.png", "verification.png"} <= set(figures)
    for name in figures:
        assert (out / name).read_bytes()[:8] == PNG, name
    assert len(page.img) == len(figures)  # every figure embedded once
    # Every figure has a sentence as caption, not just its file name.
    assert len(page.captions) == len(figures)
    for cap in page.captions:
        assert len(cap.split()) >= 8, cap
    # The files the commands read are there, and they load.
    assert (out / "recording.csv").is_file()
    assert MuscleParameters.load(out / "params.json").K.shape == (5,)
    assert f"report: {out / 'report.html'}" in stdout


def test_every_warning_in_the_summary(run):
    status, out, stdout, stderr = run
    lines = _warnings(stderr)
    # Two load levels up and down make four steps of 0.4 s, none settled: the paper's
    # method says so for each one.
    assert len(lines) >= 4
    text, _ = _page(out)
    summary = text[text.index('id="summary"') : text.index('id="reproduce"')]
    shown = html.unescape(summary)  # (the page may escape an apostrophe as &#39;)
    for line in lines:
        assert line in shown, line
        assert f"warning: {line}" in stdout  # and in the printed summary
    n = sum(int(m) for m in re.findall(r"<td>(\d+)</td><td>\d+</td><td>[\d.]*</td></tr>", summary))
    assert n == len(lines)  # the per-section counts add up to the warnings printed


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


#: Appended to a copy of the report: after the page has loaded, writes what the test
#: checks into an attribute of <body> for --dump-dom to show.
_PROBE = """<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var result = {
    images: imgs.length,
    loaded: imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length,
    pwned: typeof window.pwned !== "undefined",
    labelShown: document.body.innerText.indexOf(%s) >= 0
  };
  document.body.setAttribute("data-probe", JSON.stringify(result));
});
</script>"""


def test_in_a_browser(run, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("no Chromium binary on PATH (chromium, chromium-browser, google-chrome)")
    _, out, _, _ = run
    page = (out / "report.html").read_text(encoding="utf-8")
    probe = _PROBE % json.dumps(LABEL).replace("<", "\\u003c")
    copy = out / "probe.html"
    copy.write_text(page.replace("</body>", probe + "</body>"), encoding="utf-8")
    args = ["--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=10000"]
    dom = subprocess.run(
        [browser, *args, "--dump-dom", copy.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    found = re.search(r'data-probe="([^"]*)"', dom)
    assert found, dom[-2000:]
    result = json.loads(html.unescape(found.group(1)))
    assert result["images"] >= 5
    assert result["loaded"] == result["images"]  # every figure decoded, with a width
    assert result["pwned"] is False  # the label's script did not run
    assert result["labelShown"] is True  # it shows as text
    # And a screenshot of the real report is not blank.
    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            browser,
            *args,
            "--window-size=1000,1400",
            f"--screenshot={shot}",
            (out / "report.html").as_uri(),
        ],
        capture_output=True,
        timeout=120,
        check=True,
    )
    import matplotlib.image as mpimg

    pixels = mpimg.imread(shot)[..., :3]
    assert pixels.std() > 0.05  # a blank page is one colour (std 0)
    assert (pixels < 0.5).mean() > 0.01  # some dark text and curves


def test_the_kinematics_command_reproduces_the_model_shown(run):
    # The report smooths with white jerk (what invert and verify use on markers without
    # derivatives); myochain smooth's default is select, so the command it lists must name
    # the model, or it would give other kinematics than those shown.
    _, out, _, _ = run
    text, _ = _page(out)
    assert "myochain smooth recording.csv --model white-jerk --out kinematics.csv" in text
    assert "the default of myochain smooth" not in text


class _Context:
    """What run_steps reads of a report's context."""

    label = "test"
    captions: dict = {}

    def log(self, text: str) -> None:
        pass


def test_warnings_a_result_carries_reach_the_summary():
    # An internal-force estimate lists its warnings instead of raising them: they are
    # the step's warnings (a report once said "No step raised a warning." under a
    # forces section whose estimate warned three times), printed once each, in order,
    # with the raised ones after them and no line twice.
    import warnings as _w

    from myochain.forces.result import InternalForces
    from myochain.report import run_steps
    from myochain.report.document import Section

    est = InternalForces.__new__(InternalForces)
    est.warnings = ["first carried", "second carried"]

    def step(ctx):
        _w.warn("raised", UserWarning, stacklevel=1)
        _w.warn("first carried", UserWarning, stacklevel=1)
        return Section("Forces", "text", results=[est, "not a result"])

    printed: list[str] = []
    (section,) = run_steps(_Context(), [("forces", step)], on_warning=printed.append)
    assert section.warnings == ["first carried", "second carried", "raised"]
    assert printed == section.warnings

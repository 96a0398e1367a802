"""The command line tells the user's mistakes from bugs, prints warnings as one plain
line, shows progress on stderr only, and starts without importing the heavy libraries."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

import myochain.kinematics
from myochain.cli import main
from myochain.cli._console import Progress
from myochain.errors import MyochainWarning, ParameterError
from myochain.identification import IdentificationWarning
from myochain.io import write_csv


@pytest.fixture
def recording(tmp_path):
    t = np.arange(200) * 1e-3
    rng = np.random.default_rng(3)
    cols = {f"x{k}": 1e-3 * np.sin(5 * t) + rng.normal(0, 2e-5, t.size) for k in range(5)}
    path = tmp_path / "rec.csv"
    write_csv(path, {"t": t, **cols, "P_ext": np.zeros(t.size)})
    return path


def _smooth(recording, tmp_path, *extra):
    return main(["smooth", str(recording), "--out", str(tmp_path / "k.csv"), *extra])


def test_a_user_error_exits_2_with_one_line(recording, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x0\n0,1\n1,abc\n")
    assert _smooth(bad, tmp_path) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "line 3, column 'x0'" in err and "Traceback" not in err


def test_a_bug_exits_1_and_says_it_is_internal(recording, tmp_path, capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise TypeError("float() argument must be a string or a real number, not 'Muscle'")

    monkeypatch.setattr(myochain.kinematics, "estimate_kinematics", broken)
    assert _smooth(recording, tmp_path) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "internal error" in err and "not in your input" in err and "TypeError" in err
    log = err.split("traceback in ")[1].split(" (run with --debug")[0]
    with open(log) as fh:  # the traceback is kept, with the failing frame
        assert "in broken" in fh.read()
    assert not (tmp_path / "k.csv").exists()


def test_debug_prints_the_traceback(recording, tmp_path, capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise KeyError("x9")

    monkeypatch.setattr(myochain.kinematics, "estimate_kinematics", broken)
    assert _smooth(recording, tmp_path, "--debug") == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "internal error" in err


def test_warnings_are_one_line_with_the_cli_option(recording, tmp_path, capsys, monkeypatch):
    def warns(*args, **kwargs):
        warnings.warn(
            IdentificationWarning(
                "the fit stopped at a bound",
                hint="try start=MuscleParameters(...)",
                cli_hint="try other starting values (--params BASE.JSON)",
            ),
            stacklevel=2,
        )
        warnings.warn("a plain warning\nover two lines", UserWarning, stacklevel=2)
        raise ParameterError("stop here")

    monkeypatch.setattr(myochain.kinematics, "estimate_kinematics", warns)
    assert _smooth(recording, tmp_path) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "myochain smooth: warning: the fit stopped at a bound; try other starting values "
        "(--params BASE.JSON)",
        "myochain smooth: warning: a plain warning over two lines",
        "myochain smooth: error: stop here",
    ]


def test_warning_keeps_its_hints_through_pickling():
    import pickle

    w = IdentificationWarning("m", hint="h", cli_hint="c")
    back = pickle.loads(pickle.dumps(w))
    assert type(back) is IdentificationWarning and back.cli_text() == "m; c" and str(back) == "m; h"
    assert isinstance(back, MyochainWarning)


class _Terminal:
    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s

    def flush(self):
        pass

    def isatty(self):
        return True


def test_progress_goes_to_a_terminal_stderr_only(monkeypatch):
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with Progress("smooth", 2) as p:
        p.stage("reading")
        p.stage("smoothing")
    assert "myochain smooth" in term.text and "smoothing" in term.text
    quiet = _Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    with Progress("smooth", 2, quiet=True) as p:
        p.stage("reading")
    assert quiet.text == ""


def test_stdout_is_the_same_with_and_without_quiet(recording, tmp_path, capsys):
    fixed = ("--noise-sd", "2e-5", "--intensity", "1e3")  # no noise fit: fast
    assert _smooth(recording, tmp_path, *fixed) == 0
    loud = capsys.readouterr().out
    assert _smooth(recording, tmp_path, *fixed, "--quiet") == 0
    assert capsys.readouterr().out == loud


@pytest.mark.parametrize(
    "code",
    [
        "import myochain",
        "import myochain.cli; myochain.cli.build_parser()",
        "from myochain import Recording, MuscleParameters, read_recording",
    ],
)
def test_startup_imports_no_heavy_library(code):
    heavy = ("control", "matplotlib", "scipy.signal", "pandas", "scipy.linalg")
    probe = f"import sys; {code}; print(','.join(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"{code!r} imported {out.stdout.strip()}"


def test_lazy_exports_are_the_objects_of_their_modules():
    import myochain
    from myochain.simulation import simulate

    assert myochain.simulate is simulate
    assert set(myochain.__all__) <= set(dir(myochain))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        myochain.nothing  # noqa: B018


def test_python_dash_m_runs_the_command_line():
    # `python -m myochain` is the `myochain` command: the same help text, status 0
    out = subprocess.run(
        [sys.executable, "-m", "myochain", "--help"], capture_output=True, text=True, check=True
    )
    assert out.stdout.startswith("usage: myochain ")
    bad = subprocess.run([sys.executable, "-m", "myochain", "nosuch"], capture_output=True)
    assert bad.returncode == 2


def test_a_missing_file_is_named_in_one_line(tmp_path, capsys):
    missing = tmp_path / "nothere.csv"
    assert main(["smooth", str(missing), "--out", str(tmp_path / "k.csv")]) == 2
    err = capsys.readouterr().err.strip()
    # the file and what is wrong with it, not the exception's repr
    assert err.endswith("nothere.csv: no such file or directory"), err
    assert "Errno" not in err and len(err.splitlines()) == 1

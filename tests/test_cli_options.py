"""Options a new user types: negative numbers reach the range checks, output folders are
created, and the report says what its numbers are."""

from __future__ import annotations

import numpy as np
import pytest

from myochain import Muscle, MuscleParameters
from myochain.analysis.kernels import ConvolutionKernels
from myochain.cli import main
from myochain.cli._parser import NEGATIVE_NUMBER
from myochain.io import read_recording
from myochain.io.atomic import atomic_write_text
from myochain.report import Section, render_html


@pytest.mark.parametrize("text", ["-2", "-0.5", "-.5", "-2e-5", "-1E+3", "-3.e2", "-inf", "-NaN"])
def test_negative_numbers_are_values(text):
    assert NEGATIVE_NUMBER.match(text)
    float(text)  # and Python reads each of them as a number


@pytest.mark.parametrize("text", ["-x", "--out", "-2e", "-e5", "-", "-1,2", "-2e-5x"])
def test_options_and_other_text_are_not_numbers(text):
    assert not NEGATIVE_NUMBER.match(text)


def _simulate(tmp_path, *extra):
    return main(["simulate", "--preset", "figure-c", "--out", str(tmp_path / "s.csv"), *extra])


def test_a_negative_noise_level_meets_the_range_check(tmp_path, capsys):
    # argparse alone takes "-2e-5" for an option ("expected one argument").
    assert _simulate(tmp_path, "--noise-sd", "-2e-5") == 2
    err = capsys.readouterr().err
    assert "--noise-sd must be a finite number >= 0 (m), got -2e-05" in err
    assert "expected one argument" not in err
    assert not (tmp_path / "s.csv").exists()


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("--dt", "-1e-3", "--dt: expected a finite positive number, got '-1e-3'"),
        ("--t-end", "-0.5", "--t-end: expected a finite positive number, got '-0.5'"),
        ("--seed", "-3", "--seed: expected a whole number >= 0, got '-3'"),
        ("--noise-sd", "-x", "(write a value that starts with '-' as --noise-sd=VALUE)"),
    ],
)
def test_a_bad_numeric_option_is_named_with_what_it_takes(
    tmp_path, capsys, option, value, expected
):
    with pytest.raises(SystemExit) as exit_:
        _simulate(tmp_path, option, value)
    assert exit_.value.code == 2
    assert expected in capsys.readouterr().err


def test_batch_jobs_below_one_is_refused(tmp_path, capsys):
    (tmp_path / "a.csv").write_text("t,x0\n0,0\n0.001,0\n")
    assert main(["batch", str(tmp_path), "--jobs", "-1"]) == 2
    assert "--jobs must be at least 1, got -1" in capsys.readouterr().err


def test_outputs_go_into_folders_that_do_not_exist_yet(tmp_path):
    out = tmp_path / "new" / "deeper" / "sim.csv"
    fig = tmp_path / "figures" / "sim.png"
    status = main(
        ["simulate", "--preset", "figure-c", "--dt", "1e-4", "--t-end", "0.05"]
        + ["--noise-sd", "2e-5", "--seed", "4", "--out", str(out), "--plot", str(fig), "--quiet"]
    )
    assert status == 0
    assert fig.stat().st_size > 0
    rec = read_recording(out)  # with its sidecar, written beside it
    assert rec.metadata["seed"] == 4 and rec.t.size == 501


def test_a_file_in_the_way_of_the_folder_is_named(tmp_path, capsys):
    (tmp_path / "results").write_text("not a folder\n")
    target = tmp_path / "results" / "run1" / "p.json"
    with pytest.raises(NotADirectoryError) as err:
        atomic_write_text(target, "{}\n")
    assert err.value.filename == str(tmp_path / "results")
    assert _simulate(tmp_path, "--out", str(tmp_path / "results" / "s.csv")) == 2
    line = capsys.readouterr().err
    assert line.count("\n") == 1 and "results: is a file, not a folder" in line


def test_library_writers_create_the_folder(tmp_path):
    path = tmp_path / "a" / "b" / "params.json"
    MuscleParameters.paper().save(path)
    assert MuscleParameters.load(path) == MuscleParameters.paper()


def test_the_kernel_table_says_its_exponents_are_not_the_poles():
    kern = ConvolutionKernels.from_muscle(Muscle(MuscleParameters.paper()))
    text = kern.table()
    assert "exponent s_i [1/s]" in text and "not the poles of eq. 6" in text
    # And they are not: the clamped subsystem (x0 held) has 8 exponents, eq. 6 has 10 poles.
    poles = np.linalg.eigvals(Muscle(MuscleParameters.paper()).A)
    assert kern.poles.size == 8 and poles.size == 10


def test_diagnostics_are_shown_as_numbers_and_lines_not_python_lists(tmp_path):
    diagnostics = {
        "verdict": "ok",
        "problems": [],
        "notes": ["no mass test", "short record"],
        "residual_sd_m": [1.98765e-5, 2.0e-5],
        "ratio": np.array([1.01234, 0.99]),
        "spread": [[1, 2], [3.5, 4]],
    }
    page = render_html([Section("Fit", "text", diagnostics=diagnostics)], str(tmp_path))
    for shown in [
        "1.988e-05, 2e-05",
        "1.012, 0.99",
        "no mass test; short record",
        "(1, 2); (3.5, 4)",
    ]:
        assert shown in page
    assert "[1.98765e-05" not in page and "&#39;no mass test&#39;" not in page
    assert ">none<" in page  # the empty list of problems

"""Bad input to the foundation's public functions and the command line.

Every case must end in an exception that subclasses ValueError or TypeError and names
the offending parameter; on the command line, exit status 2 with one line on stderr and
no traceback; and no output file written half-way.
"""

from __future__ import annotations

import codecs
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from myochain import (
    Muscle,
    MuscleParameters,
    Recording,
    StepSignal,
    check_admissible,
    discretize,
    figure_c,
    read_recording,
    simulate,
    write_csv,
)
from myochain.cli import main
from myochain.errors import ParameterError, RecordingError
from myochain.io.jsonio import read_json
from myochain.io.mapping import RecordingMapping
from myochain.io.trc import load_trc

GOOD = {"K": [1e3] * 5, "L": [1e1] * 5, "m": [1e-2] * 5}
MUSCLE = Muscle()
T = np.arange(5) * 1e-3


def expect_clear_error(func, name: str, kinds=(ValueError, TypeError)):
    """Call ``func``; it must raise one of ``kinds`` whose message names ``name``."""
    with pytest.raises(kinds) as info:
        func()
    assert name in str(info.value), f"message {str(info.value)!r} does not name {name!r}"
    return info.value


# -- parameters --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("K", [1e3] * 4),
        ("K", [[1e3] * 5]),
        ("L", 5.0),
        ("m", None),
        ("m", "12345"),
        ("K", [1e3, 1e3, 1e3, 1e3, 0.0]),
        ("L", [1e1, -1.0, 1e1, 1e1, 1e1]),
        ("m", [1e-2, 1e-2, np.nan, 1e-2, 1e-2]),
        ("K", [1e3, np.inf, 1e3, 1e3, 1e3]),
        ("K", [1e3, 1e3, 1e3, 1e3, 1e3 + 1j]),
        ("K", np.full(5, 1e3 + 0j)),
        ("K", ["1e3"] * 5),
        ("L", [True] * 5),
        ("m", [1e-2, None, 1e-2, 1e-2, 1e-2]),
        ("m", {"a": 1}),
    ],
)
def test_bad_coefficients_are_refused(field: str, value: object) -> None:
    # the message names the coefficient (K, L or m, with the index where one value is
    # wrong) and what was expected
    data = dict(GOOD, **{field: value})
    err = expect_clear_error(lambda: MuscleParameters(**data), field)
    assert re.match(
        rf"{field}(\[\d\])? must (hold 5 values|be a sequence of 5 numbers|be finite and positive)",
        str(err),
    ), str(err)


def test_bad_extra_is_refused() -> None:
    expect_clear_error(lambda: MuscleParameters(**GOOD, extra=[1]), "extra")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "not valid JSON"),
        ('{"K": [1, 2, 3, 4, 5], "L": [1, 2, 3, 4, 5]', "not valid JSON"),
        ("[1, 2, 3]", "expected a JSON object"),
        ('{"K": [1, 2, 3, 4, 5], "L": [1, 2, 3, 4, 5]}', "missing key"),
        ('{"K": [1, 2, 3, 4, 5], "L": [1, 2, 3, 4, 5], "m": [1, 2, 3, 4, NaN]}', "m[4]"),
        ('{"K": [1, 2, 3, 4, 5], "L": [1, 2, 3, 4, 5], "m": [1, 2, 3, 4, 1e999]}', "m[4]"),
        ('{"K": [1, 2, 3, 4, 5], "L": [1, 2, 3, 4, 5], "m": [1, 2, 3, 4, "5"]}', "m must"),
        ('{"K": [1,2,3,4,5], "L": [1,2,3,4,5], "m": [1,2,3,4,5], "K": [9,9,9,9,9]}', "'K'"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ],
)
def test_bad_parameter_files_are_refused(tmp_path, text: str, needle: str) -> None:
    path = tmp_path / "p.json"
    path.write_text(text)
    err = expect_clear_error(lambda: MuscleParameters.load(path), needle)
    assert str(path) in str(err)


def test_binary_parameter_file_is_refused(tmp_path) -> None:
    path = tmp_path / "p.json"
    path.write_bytes(b"\xff\xfe\x00\x01binary")
    err = expect_clear_error(lambda: MuscleParameters.load(path), "not UTF-8")
    assert str(path) in str(err)


def test_missing_parameter_file_is_an_oserror(tmp_path) -> None:
    with pytest.raises(FileNotFoundError):
        MuscleParameters.load(tmp_path / "absent.json")


def test_save_is_atomic(tmp_path, monkeypatch) -> None:
    """A failure while writing leaves the earlier file untouched and no temporary file."""
    path = tmp_path / "p.json"
    path.write_text("old")

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(json, "dumps", broken)
    with pytest.raises(OSError, match="disk full"):
        MuscleParameters(**GOOD).save(path)
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["p.json"]


# -- model ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: Muscle("paper"), "params"),
        (lambda: Muscle(GOOD), "params"),
        (lambda: MUSCLE.system("reduced"), "kind"),
        (lambda: MUSCLE.system(["full"]), "kind"),
        (lambda: MUSCLE.input_map("x"), "kind"),
        (lambda: MUSCLE.input_map(["x"]), "kind"),
        (lambda: MUSCLE.input_names(None), "kind"),
        (lambda: MUSCLE.output_index("x9"), "x9"),
        (lambda: MUSCLE.input_index("P4"), "P4"),
        (lambda: MUSCLE.static_state([1.0] * 6), "u must have shape (7,)"),
        (lambda: MUSCLE.static_state([1.0] * 6 + [np.nan]), "u must be finite"),
        (lambda: MUSCLE.static_state("1234567"), "u must be numeric"),
    ],
)
def test_model_bad_input(call, name: str) -> None:
    expect_clear_error(call, name)


# -- simulate ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"muscle": "paper"}, "muscle must be a Muscle, MuscleParameters"),
        ({"t": []}, "t must have at least 2 samples"),
        ({"t": [0.0]}, "t must have at least 2 samples"),
        ({"t": [[0.0, 1.0]]}, "t must have 1 dimension"),
        ({"t": "0123"}, "t must be numeric"),
        ({"t": [0.0, np.nan, 2.0]}, "t must be finite"),
        ({"t": [0.0, 1.0, np.inf]}, "t must be finite"),
        ({"t": [0.0, 2.0, 1.0]}, "t must be strictly increasing"),
        ({"t": [0.0, 1.0, 1.0, 2.0]}, "t must be strictly increasing"),
        ({"t": [0.0, 1.0, 3.0]}, "uniformly"),
        ({"t": np.array([0.0, 1.0]) + 0j}, "t must be real"),
        ({"inputs": [1.0, 2.0]}, "inputs"),
        ({"inputs": {"P4": 1.0}}, "P4"),
        ({"inputs": {5: 1.0}}, "5"),
        ({"inputs": {"P1": 1.0, "P11": 2.0}}, "P11"),
        ({"inputs": {"P_ext": np.ones(4)}}, "P_ext"),
        ({"inputs": {"P_ext": np.ones((5, 1))}}, "P_ext"),
        ({"inputs": {"P_ext": np.nan}}, "P_ext"),
        ({"inputs": {"P_ext": [0, 1, np.inf, 0, 0]}}, "P_ext"),
        ({"inputs": {"P_ext": "abc"}}, "P_ext"),
        ({"inputs": {"P_ext": None}}, "P_ext"),
        ({"inputs": {"P_ext": np.ones(5) * 1j}}, "P_ext"),
        ({"inputs": {"P_ext": lambda t: t[:-1]}}, "P_ext"),
        ({"hold": "ZOH"}, "hold"),
        ({"hold": None}, "hold"),
        ({"method": "euler"}, "method"),
        ({"initial_state": "rest"}, "initial_state"),
        ({"initial_state": np.zeros(9)}, "initial_state"),
        ({"initial_state": {"x7": 0.0}}, "x7"),
        ({"initial_state": {"x0": [1.0, 2.0]}}, "initial_state"),
        ({"initial_state": np.full(10, np.nan)}, "initial_state"),
        ({"inputs": {"P_ext": 1e308}}, "overflows"),
        ({"t": [0.0, 1e300]}, "dt"),
    ],
)
def test_simulate_bad_input(kwargs: dict, name: str) -> None:
    args = {"muscle": MUSCLE, "t": T, **kwargs}
    muscle, t = args.pop("muscle"), args.pop("t")
    expect_clear_error(lambda: simulate(muscle, t, **args), name)


def test_simulate_one_sample_is_refused_with_reason() -> None:
    err = expect_clear_error(lambda: simulate(MUSCLE, [0.5]), "at least 2 samples")
    assert "t" in str(err)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: discretize(MUSCLE.A, MUSCLE.B, 0.0), "dt"),
        (lambda: discretize(MUSCLE.A, MUSCLE.B, -1e-3), "dt"),
        (lambda: discretize(MUSCLE.A, MUSCLE.B, np.nan), "dt"),
        (lambda: discretize(MUSCLE.A, MUSCLE.B, "1e-3"), "dt"),
        (lambda: discretize(MUSCLE.A, MUSCLE.B, [1e-3]), "dt"),
        (lambda: discretize(MUSCLE.A, MUSCLE.B, 1e-3, "tustin"), "hold"),
        (lambda: discretize(MUSCLE.A, MUSCLE.B, 1e200), "dt"),
        (lambda: figure_c(dt=0.0), "dt"),
        (lambda: figure_c(dt=np.nan), "dt"),
        (lambda: figure_c(dt="1e-3"), "dt"),
        (lambda: figure_c(t_end=-1.0), "t_end"),
        (lambda: figure_c(dt=1e-2, t_end=1e-3), "t_end"),
        (lambda: figure_c(hold="linear"), "hold"),
        (lambda: StepSignal(5), "steps"),
        (lambda: StepSignal([(0.1,)]), "steps"),
        (lambda: StepSignal([(0.1, np.nan)]), "steps"),
        (lambda: StepSignal.pulse("big", 0.0, 1.0), "amplitude"),
    ],
)
def test_other_foundation_functions_bad_input(call, name: str) -> None:
    expect_clear_error(call, name)


# -- admissible state ------------------------------------------------------------------------
RESULT = simulate(MUSCLE, T, {"P_ext": 1.0})


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"bounds": [("F_ins", (0, 1))]}, "bounds"),
        ({"bounds": {"F_ins": 5}}, "F_ins"),
        ({"bounds": {"F_ins": (1.0, 0.0)}}, "F_ins"),
        ({"bounds": {"F_ins": (np.nan, 0.0)}}, "F_ins"),
        ({"bounds": {"x9": (0.0, 1.0)}}, "x9"),
        ({"atol": -1.0}, "atol"),
        ({"atol": np.nan}, "atol"),
        ({"atol": "0.1"}, "atol"),
        ({"atol": None}, "atol"),
    ],
)
def test_check_admissible_bad_input(kwargs: dict, name: str) -> None:
    expect_clear_error(lambda: check_admissible(RESULT, **kwargs), name)


@pytest.mark.parametrize("name", ["x9", "P4", "", 5, None])
def test_unknown_signal_names_are_refused(name) -> None:
    expect_clear_error(
        lambda: RESULT[name] if isinstance(name, str) else RESULT.signal(name), repr(name)
    )


def test_check_admissible_without_time_is_refused() -> None:
    expect_clear_error(lambda: check_admissible({"F_ins": [1.0]}), "result")


# -- recordings ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "no header"),
        ("# only: metadata\n", "no header"),
        ("t,x0\n", "no data rows"),
        ("x0,x1\n1,2\n", "no 't' column"),
        ("t,x0,x0\n0,1,2\n", "duplicated column"),
        ("t,,x0\n0,1,2\n", "empty column name"),
        ("t,x0\n0,1,2\n", "line 2"),
        ("t,x0\n0\n", "line 2"),
        ("t,x0\n0,abc\n", "'x0'"),
        ("t,x0\n0,1\n,2\n", "time 't'"),
        ("t,x0\n0,1\nnan,2\n", "time 't'"),
        ("t,x0\n0,1\n1,inf\n", "'x0'"),
        ("t,x0\n0,1\n1e999,2\n", "time 't'"),
        ("t,x0\n0,1\x00\n", "'x0'"),
        ('t,x0\n0,"1' + "2" * 200_000 + "\n", "malformed CSV"),
    ],
)
def test_bad_recording_csv_is_refused(tmp_path, text: str, needle: str) -> None:
    path = tmp_path / "r.csv"
    path.write_text(text)
    err = expect_clear_error(lambda: read_recording(path), needle, kinds=(ValueError,))
    assert str(path) in str(err)


def test_recording_csv_missing_required_column(tmp_path) -> None:
    path = tmp_path / "r.csv"
    path.write_text("t,x0\n0,1\n")
    expect_clear_error(lambda: read_recording(path, require=["P_ext"]), "P_ext")


def test_recording_csv_not_utf8_is_refused(tmp_path) -> None:
    path = tmp_path / "r.csv"
    path.write_bytes(b"t,x0\n0,\xff\xfe\n")
    err = expect_clear_error(lambda: read_recording(path), "not UTF-8")
    assert str(path) in str(err)


def test_recording_csv_with_byte_order_mark_is_read(tmp_path) -> None:
    """Spreadsheets write UTF-8 CSV with a byte-order mark; the 't' column must be found."""
    path = tmp_path / "r.csv"
    path.write_bytes("t,x0\n0,1\n0.1,2\n".encode("utf-8-sig"))
    rec = read_recording(path)
    np.testing.assert_array_equal(rec.t, [0.0, 0.1])


@pytest.mark.parametrize(
    ("t", "needle"),
    [([0.0, 0.2, 0.1], "strictly increasing"), ([0.0, 0.1, 0.1], "strictly increasing")],
)
def test_recording_unsorted_time_refused_by_dt(tmp_path, t, needle: str) -> None:
    rec = Recording(t, {"x0": [1.0, 2.0, 3.0]}, source="r.csv")
    err = expect_clear_error(lambda: rec.dt, needle)
    assert "r.csv" in str(err)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: Recording([0.0, 1.0], {"x0": [1.0]}), "x0"),
        (lambda: Recording([0.0, 1.0], {"x0": ["a", "b"]}), "x0"),
        (lambda: Recording(["a", "b"], {}), "t must be numeric"),
        (lambda: write_csv("never-written.csv", {"a": [1.0], "b": ["x"]}), "'b'"),
        (lambda: Recording([[0.0, 1.0]], {}), "t must be 1-D"),
        (lambda: Recording.from_mapping({"x0": [1.0]}), "needs a 't' column"),
        (lambda: Recording([0.0], {"x0": [1.0]})["x9"], "x9"),
        (lambda: Recording([0.0], {"x0": [1.0]}).markers, "x1"),
    ],
)
def test_recording_object_bad_input(call, name: str) -> None:
    expect_clear_error(call, name)


def test_write_csv_unequal_columns_writes_nothing(tmp_path) -> None:
    path = tmp_path / "o.csv"
    expect_clear_error(lambda: write_csv(path, {"a": [1.0, 2.0], "b": [1.0]}), "'a'")
    assert not path.exists() and os.listdir(tmp_path) == []


def test_write_csv_failure_midway_leaves_nothing(tmp_path) -> None:
    """A column that fails to convert part-way: no file, no temporary left behind."""
    path = tmp_path / "o.csv"

    class Table(dict):
        pass

    with pytest.raises((ValueError, TypeError)):
        write_csv(path, Table(a=[1.0, 2.0], b=["x", "y"]))
    assert os.listdir(tmp_path) == []


# -- command line ----------------------------------------------------------------------------
def run_cli(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status = main(argv)
    err = capsys.readouterr().err
    return status, err


def assert_one_line_error(status: int, err: str, needle: str) -> None:
    assert status == 2
    assert "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("myochain "), err
    assert needle in err, err


@pytest.fixture
def files(tmp_path):
    """Inputs CSVs and parameter files, good and bad."""
    (tmp_path / "unsorted.csv").write_text("t,P_ext\n0,1\n0.002,2\n0.001,3\n")
    (tmp_path / "dup.csv").write_text("t,P_ext\n0,1\n0.001,2\n0.001,3\n0.002,1\n")
    (tmp_path / "noinput.csv").write_text("t,x0\n0,1\n0.001,2\n")
    (tmp_path / "gap.csv").write_text("t,P_ext\n0,1\n0.001,\n0.002,1\n")
    (tmp_path / "badname.csv").write_text("t,P_ext,P4\n0,1,2\n0.001,1,2\n")
    (tmp_path / "twice.csv").write_text("t,P1,P11\n0,1,2\n0.001,1,2\n")
    (tmp_path / "trunc.csv").write_text("t,P_ext\n0,1\n0.001")
    (tmp_path / "bad.json").write_text('{"K": [1, 2')
    (tmp_path / "neg.json").write_text(json.dumps(dict(GOOD, K=[-1.0] * 5)))
    return tmp_path


SIM = ["simulate", "--out", "out.csv"]


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--inputs", "unsorted.csv"], "strictly increasing"),
        (["--inputs", "dup.csv"], "strictly increasing"),
        (["--inputs", "noinput.csv"], "no input columns"),
        (["--inputs", "gap.csv"], "missing values"),
        (["--inputs", "trunc.csv"], "line 3"),
        (["--inputs", "absent.csv"], "absent.csv"),
        (["--inputs", "twice.csv"], "P11"),
        (["--preset", "figure-c", "--params", "bad.json"], "not valid JSON"),
        (["--preset", "figure-c", "--params", "neg.json"], "K[0]"),
        (["--preset", "figure-c", "--dt", "1e-9", "--t-end", "10"], "samples"),
        (["--preset", "figure-c", "--dt", "0.1", "--t-end", "0.01"], "--t-end"),
        (["--preset", "figure-c", "--dt", "1e-3", "--plot", "fig.xyz"], "--plot"),
        (["--preset", "figure-c", "--dt", "1e-3", "--plot", "fig"], "--plot"),
    ],
)
def test_cli_simulate_errors(files, capsys, monkeypatch, extra, needle: str) -> None:
    status, err = run_cli(SIM + extra, capsys, files, monkeypatch)
    assert_one_line_error(status, err, needle)
    assert not (files / "out.csv").exists()
    assert not any(p.name.startswith(".tmp-") for p in files.iterdir())


def test_cli_simulate_out_in_missing_directory(files, capsys, monkeypatch) -> None:
    blocker = files / "file"
    blocker.write_text("")
    status, err = run_cli(
        ["simulate", "--preset", "figure-c", "--dt", "1e-3", "--out", "file/sub/out.csv"],
        capsys,
        files,
        monkeypatch,
    )
    assert_one_line_error(status, err, "file")


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["bogus"],
        ["simulate"],
        ["simulate", "--preset", "figure-b", "--out", "o.csv"],
        ["simulate", "--preset", "figure-c", "--dt", "nan", "--out", "o.csv"],
        ["simulate", "--preset", "figure-c", "--dt", "inf", "--out", "o.csv"],
        ["simulate", "--preset", "figure-c", "--dt", "0", "--out", "o.csv"],
        ["simulate", "--preset", "figure-c", "--t-end", "-1", "--out", "o.csv"],
        ["simulate", "--preset", "figure-c", "--hold", "cubic", "--out", "o.csv"],
    ],
)
def test_cli_usage_errors_exit_2_without_traceback(tmp_path, capsys, monkeypatch, argv) -> None:
    """argparse refuses these: status 2, its usage, then one 'error:' line; nothing written."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("myochain")
    assert "error:" in err.strip().splitlines()[-1]
    assert os.listdir(tmp_path) == []


def test_cli_demo_unknown_step_writes_nothing(tmp_path, capsys, monkeypatch) -> None:
    status, err = run_cli(["demo", "--steps", "nope", "--out", "d"], capsys, tmp_path, monkeypatch)
    assert_one_line_error(status, err, "nope")
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["simulate", "--inputs", "unsorted.csv", "--out", "o.csv"], "strictly increasing"),
        (["simulate", "--preset", "figure-c", "--dt", "abc", "--out", "o.csv"], "--dt"),
    ],
)
def test_cli_errors_in_a_subprocess(files, argv, needle: str) -> None:
    """The installed entry point, as a user runs it: status 2, no traceback."""
    script = os.path.join(os.path.dirname(sys.executable), "myochain")
    if not os.path.exists(script):  # not installed as a script: the same entry point
        script_argv = [
            sys.executable,
            "-c",
            "import sys; from myochain.cli import main; sys.exit(main())",
        ]
    else:
        script_argv = [script]
    proc = subprocess.run(
        [*script_argv, *argv],
        cwd=files,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert needle in proc.stderr.strip().splitlines()[-1]
    assert not (files / "o.csv").exists()


@pytest.mark.parametrize(
    ("name", "read", "kind"),
    [
        ("r.csv", read_recording, RecordingError),
        ("r.trc", load_trc, RecordingError),
        ("r.json", read_json, RecordingError),
        ("p.json", MuscleParameters.load, ParameterError),
        ("m.json", RecordingMapping.load, ParameterError),
    ],
)
@pytest.mark.parametrize(("prefix", "byte"), [(b"", 7), (codecs.BOM_UTF8, 10)])
def test_text_readers_name_the_first_byte_that_is_not_utf8(
    tmp_path, name, read, kind, prefix: bytes, byte: int
) -> None:
    # Counted by hand: '{"K": ' is 6 bytes, so 0xff is byte 7 (byte 10 after the 3-byte
    # byte-order mark, which the CSV and TRC readers accept and the JSON readers do not).
    path = tmp_path / name
    path.write_bytes(prefix + b'{"K": \xff}')
    with pytest.raises(kind) as info:
        read(path)
    assert str(info.value).startswith(f"{path}, byte {byte}: not UTF-8 text")

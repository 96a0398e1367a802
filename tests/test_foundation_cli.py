"""The command line: simulate and demo; errors end with status 2 and one line."""

import numpy as np
import pytest

from myochain import figure_c, read_recording
from myochain.cli import COMMANDS, build_parser, main
from myochain.signals import INPUTS, OUTPUTS


def test_simulate_figure_c_csv_matches_python(tmp_path, capsys):
    out = tmp_path / "sim.csv"
    status = main(
        ["simulate", "--preset", "figure-c", "--dt", "1e-4", "--t-end", "0.5", "--out", str(out)]
    )
    assert status == 0
    rec = read_recording(out)
    assert rec.keys() == ["t", *INPUTS, *OUTPUTS]
    ref = figure_c(dt=1e-4, t_end=0.5)  # the same computation through the Python API
    for name in ("x0", "x3", "F_or", "P_ext"):
        np.testing.assert_array_equal(rec[name], ref[name])
    assert "wrote" in capsys.readouterr().out


def test_simulate_with_inputs_csv(tmp_path):
    inp = tmp_path / "in.csv"
    inp.write_text("t,P_ext\n0,0\n0.01,10\n0.02,10\n")
    out = tmp_path / "sim.csv"
    assert main(["simulate", "--inputs", str(inp), "--dt", "1e-3", "--out", str(out)]) == 0
    rec = read_recording(out)
    assert rec.t[-1] == pytest.approx(0.02)
    np.testing.assert_allclose(rec["P_ext"][:3], [0.0, 1.0, 2.0])  # linear resampling


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["simulate", "--out", "x.csv"], "give --preset or --inputs"),
        (
            ["simulate", "--preset", "figure-c", "--params", "missing.json", "--out", "x.csv"],
            "missing.json",
        ),
    ],
)
def test_errors_are_one_line_with_status_2(tmp_path, capsys, monkeypatch, argv, match):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()


def test_bad_dt_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--preset", "figure-c", "--dt", "-1", "--out", "x.csv"])
    assert exc.value.code == 2


@pytest.mark.parametrize("command", COMMANDS)
def test_help_on_every_command(command, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([command, "--help"])
    assert exc.value.code == 0
    assert "usage: myochain" in capsys.readouterr().out


def test_demo_figure_c_step(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--steps", "figure-c", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "x0 = +5.446" in out
    assert (tmp_path / "figure_c.png").exists() and (tmp_path / "report.html").exists()

"""verify's figures: an NRMSE that a start-up spike does not set, in a table that lines up."""

from __future__ import annotations

import numpy as np
import pytest

from myochain.cli import main
from myochain.forces.metrics import nrmse


def test_nrmse_ipr_ignores_a_spike():
    t = np.arange(100_000) / 100_000
    ref = np.sin(2 * np.pi * 10 * t)  # whole periods, amplitude 1
    ref[0] = 1e6  # the acceleration spike of a light mass at a load step
    err = 0.01 * np.cos(2 * np.pi * 37 * t)  # RMS 0.01 / sqrt(2)
    rms = 0.01 / np.sqrt(2)
    # Closed form: the 1st-99th percentile range of a sine of amplitude 1 is
    # 2 cos(0.01 pi); the spike (one sample in 1e5) is outside it. Measured within 2e-14
    # relative (rounding); the tolerance allows for percentile interpolation elsewhere.
    assert nrmse(ref, ref + err, normalizer="ipr") == pytest.approx(
        rms / (2 * np.cos(0.01 * np.pi)), rel=1e-9
    )
    # The range is set by the spike: the same error reads a million times smaller.
    assert nrmse(ref, ref + err) == pytest.approx(rms / (1e6 + 1), rel=1e-9)


def test_verify_table_columns_line_up(tmp_path, capsys):
    sim, forces = tmp_path / "sim.csv", tmp_path / "f.csv"
    assert main(["simulate", "--preset", "figure-c", "--dt", "1e-3", "--out", str(sim)]) == 0
    assert main(["invert", str(sim), "--out", str(forces)]) == 0
    capsys.readouterr()
    assert main(["verify", str(sim), "--forces", str(forces)]) == 0
    lines = capsys.readouterr().out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split()[:2] == ["signal", "RMSE"])
    rows = [line for line in lines[start:] if line.startswith("  ") and "NRMSE =" not in line]
    rows = [r for r in rows if len(r.split()) >= 6]
    assert len(rows) >= 1 + 5 + 2  # header, markers, tendon forces at least
    # Right-aligned numeric columns end at the same place on every row.
    for col in ("RMSE", "NRMSE", "R^2"):
        end = rows[0].index(col) + len(col)
        for r in rows[1:]:
            assert r[end] == " " and r[end - 1] != " ", (col, r)

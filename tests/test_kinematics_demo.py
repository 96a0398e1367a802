"""The demo step "kinematics" runs and reports calibrated uncertainties."""

from __future__ import annotations

from myochain.demo import STEPS, run_demo


def test_kinematics_demo_step(tmp_path) -> None:  # noqa: ANN001
    assert "kinematics" in dict(STEPS)
    report = run_demo(str(tmp_path), steps=["kinematics"], verbose=False)
    (section,) = report.sections
    assert (tmp_path / "kinematics.png").stat().st_size > 0
    assert "grows to" in section.text
    rows = {row["marker"]: row for row in section.table}
    assert list(rows) == ["x0", "x1", "x2", "x3", "x4"]
    # Reference: the simulated figure-C truth. The belly markers (x1..x3) move most; their
    # 2-sd bands cover the true velocity at least 90 % of the time away from the steps,
    # and the noise sd is recovered within 15 % of the 0.02 mm that was added.
    for name in ("x1", "x2", "x3"):
        assert rows[name]["2-sd cover v [%]"] >= 90.0
        assert abs(rows[name]["noise sd est. [mm]"] - 0.02) <= 0.003

"""Rounded time stamps: the uniform grid they come from (myochain.io.timegrid).

Reference: the exact grid the stamps were rounded from (known by construction), and the
estimate on the exact stamps.
"""

from __future__ import annotations

import numpy as np
import pytest

from myochain.errors import TimeGridError
from myochain.io.timegrid import rounded_grid
from myochain.kinematics import estimate_kinematics


def _sine(t: np.ndarray, seed: int = 2) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return 0.01 * np.sin(2 * np.pi * 1.1 * t) + 2e-5 * rng.standard_normal(t.size)


@pytest.mark.parametrize(
    ("fs", "decimals", "n"), [(300.0, 3, 240), (120.0, 3, 600), (2000.0, 4, 999)]
)
def test_rounded_stamps_give_back_their_grid(fs: float, decimals: int, n: int) -> None:
    t = 0.25 + np.arange(n) / fs
    found = rounded_grid(np.round(t, decimals))
    assert found is not None
    grid, dt, q = found
    assert q == pytest.approx(10.0**-decimals)
    # The least-squares line through stamps rounded to q: its error at the ends is of the
    # order of q / sqrt(N) (a few 1e-5 s here); measured 1e-6-1e-5 s. Asserted q / 10.
    assert np.max(np.abs(grid - t)) <= q / 10
    assert dt == pytest.approx(1 / fs, rel=1e-3)


@pytest.mark.parametrize(("fs", "digits"), [(300.0, 10), (300.0, 7), (3000.0, 8)])
def test_stamps_with_significant_digits_give_back_their_grid(fs: float, digits: int) -> None:
    # Written with %.<digits>g (a user's 300 Hz file with %.10g was refused: interval 3010
    # of 13 s read 0.00333334 s): each stamp rounded to half a unit of its own last
    # digit, coarser as the stamps grow.
    t = np.arange(round(13 * fs)) / fs
    printed = np.array([float(f"{v:.{digits}g}") for v in t])
    found = rounded_grid(printed)
    assert found is not None
    grid, dt, q = found
    # the coarsest step is that of the largest stamps: 10^(1 - digits + 1) s for 13 s
    assert q == pytest.approx(10.0 ** (2 - digits))
    assert np.max(np.abs(grid - t)) <= q / 10  # as for fixed decimals
    assert dt == pytest.approx(1 / fs, rel=1e-9)
    # jittered stamps printed the same way are still not a grid
    rng = np.random.default_rng(5)
    jittered = t + rng.uniform(-0.2, 0.2, t.size) / fs
    assert rounded_grid(np.array([float(f"{v:.{digits}g}") for v in jittered])) is None


def test_uneven_or_coarse_stamps_are_not_a_grid() -> None:
    rng = np.random.default_rng(4)
    jittered = np.cumsum(rng.uniform(0.7, 1.3, 500)) * 1e-3  # +-30 % intervals
    assert rounded_grid(np.round(jittered, 6)) is None
    # printed to 0.01 s at 300 Hz: the resolution is coarser than half the interval
    assert rounded_grid(np.round(np.arange(300) / 300.0, 2)) is None


def test_rounded_stamps_smooth_as_the_exact_ones() -> None:
    # 300 Hz stamps printed to 1 ms are uneven by up to 0.33 ms; taken at face value, the
    # samples sit up to a tenth of an interval off their times. Taken as the grid they
    # round, the estimate is the exact stamps' but for the rebuilt interval, which the
    # line through stamps rounded to 1 ms puts 7e-6 relative off 1/300 s: accelerations
    # scale as 1/dt^2, so they differ by about 1.4e-5 of their size (measured 7.4e-6
    # m/s^2, 1.3e-3 of the smallest sd; asserted 1e-2). The stationary models accept the
    # record, and the summary says what was done.
    t = np.arange(240) / 300.0
    z = _sine(t)
    exact = estimate_kinematics(t, z)
    rounded = estimate_kinematics(np.round(t, 3), z)
    assert np.max(np.abs(rounded.acceleration - exact.acceleration)) <= 1e-2 * np.min(
        exact.sd_acceleration
    )
    assert any("printed to 0.001 s" in n for n in rounded.notes)
    assert "taken as the uniform grid" in rounded.summary()
    assert rounded.notes and not exact.notes
    jerk = estimate_kinematics(np.round(t, 3), z, model="white-jerk")  # refused before
    assert jerk.best_model == "white-jerk"
    with pytest.raises(TimeGridError, match="takes any spacing"):
        rng = np.random.default_rng(1)
        estimate_kinematics(np.cumsum(rng.uniform(0.7, 1.3, 240)) / 300, z, model="white-jerk")


def test_select_says_why_it_chose_without_comparing() -> None:
    rng = np.random.default_rng(6)
    t = np.cumsum(rng.uniform(0.7, 1.3, 400)) * 5e-3
    res = estimate_kinematics(t, _sine(t))
    assert res.choice() == "chose the adaptive model, the one model for uneven time stamps"
    assert res.choice() in res.summary() and "median interval intensity" in res.summary()
    assert res.metadata()["chosen"].startswith("the adaptive model")


def test_the_csv_reader_rebuilds_rounded_stamps(tmp_path) -> None:  # noqa: ANN001
    # A 300 Hz record printed to 1 ms (as exporters print it): read as the uniform grid,
    # the printed stamps within half a millisecond of it, and the metadata says so; a
    # record with exact stamps is read as it is, with no note.
    from myochain.io import read_recording

    t = np.arange(240) / 300.0
    path = tmp_path / "rounded.csv"
    lines = ["t,x0"] + [f"{v:.3f},{x:.17g}" for v, x in zip(t, _sine(t), strict=True)]
    path.write_text("\n".join(lines) + "\n")
    rec = read_recording(path)
    assert rec.dt == pytest.approx(1 / 300, rel=1e-4)
    assert np.max(np.abs(rec.t - t)) <= 1e-4
    assert "printed to 0.001 s" in rec.metadata["time"]
    exact = tmp_path / "exact.csv"
    exact.write_text("\n".join(["t,x0"] + [f"{v:.17g},0" for v in t]) + "\n")
    plain = read_recording(exact)
    assert "time" not in plain.metadata and np.array_equal(plain.t, t)


def test_repeated_stamps_say_why() -> None:
    # 2 kHz printed to 1 ms: every other stamp repeats the one before (a user's file);
    # the error counts them and names the likely cause. A decreasing stamp does not get
    # that hint.
    from myochain._validation import check_time_grid

    t = np.round(0.0002 + np.arange(400) / 2000.0, 3)
    with pytest.raises(TimeGridError, match=r"199 stamps repeat the one before: printed with"):
        check_time_grid(t)
    with pytest.raises(TimeGridError) as err:
        check_time_grid(np.array([0.0, 2.0, 1.0]))
    assert "repeat" not in str(err.value)


def test_rows_left_out_say_why() -> None:
    # A user's file with 3 % of its rows deleted instead of left empty: the interval
    # where two rows are gone is three samples, and the error says what to do. A stamp
    # merely off the grid (0.3 of an interval) does not get that hint.
    from myochain._validation import check_time_grid

    t = np.delete(np.arange(200) * 1e-3, [50, 51])
    with pytest.raises(TimeGridError, match=r"3 times the usual 0.001 s: rows left out\?"):
        check_time_grid(t)
    t = np.arange(200) * 1e-3
    t[50] += 3e-4
    with pytest.raises(TimeGridError) as err:
        check_time_grid(t)
    assert "rows left out" not in str(err.value)

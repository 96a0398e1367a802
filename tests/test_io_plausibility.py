"""Markers whose scale suggests mm or absolute positions are named; clean recordings are not.

References: muscles simulated here (the paper's figure C and a muscle of our own), their
markers in m, then one marker or all of them multiplied by 1000 (a column in mm) or
shifted by lab coordinates.
"""

import numpy as np
import pytest

from myochain import Muscle, MuscleParameters, Recording, figure_c, simulate
from myochain.forces import invert, verify
from myochain.io.plausibility import (
    LOAD_FRACTION,
    MAX_DISPLACEMENT,
    RANGE_RATIO,
    marker_scale_warnings,
    reference_load_warning,
)
from myochain.presets import figure_c_recording
from myochain.signals import POSITIONS

OWN = MuscleParameters(
    K=[24000, 4500, 2000, 4000, 36000],
    L=[2400, 450, 200, 400, 3600],
    m=[5e-5, 0.01, 0.07, 0.012, 1.5e-4],
)


def _own_markers(seed: int) -> np.ndarray:
    t = np.arange(500) * 1e-3
    pulse = lambda a, b, c: c * ((t >= a) & (t < b))  # noqa: E731
    u = {"P_ext": pulse(0.05, 0.25, 20.0), "P11": pulse(0.08, 0.3, 6.0)}
    u["P12"] = u["P11"]
    res = simulate(Muscle(OWN), t, u)
    rng = np.random.default_rng(seed)
    return np.vstack([res[n] for n in POSITIONS]) + 2e-5 * rng.standard_normal((5, t.size))


@pytest.fixture(scope="module")
def clean() -> list[np.ndarray]:
    rec, _ = figure_c_recording(figure_c(), np.random.default_rng(4))
    return [rec.markers, _own_markers(1), _own_markers(2)]


def test_clean_recordings_get_no_warning(clean):
    # the nodes of one muscle move by comparable amounts: in figure C the ranges are 0.8 to
    # 24 mm (30 times apart), far from RANGE_RATIO; the largest reach 2.4 cm
    for X in clean:
        assert marker_scale_warnings(POSITIONS, X) == []
        spans = np.ptp(X, axis=1)
        assert spans.max() / np.median(spans) < RANGE_RATIO / 10
        assert np.abs(X).max() < MAX_DISPLACEMENT / 4
    # a soft muscle (1000 N/m per part) pulled by 30 N: its nodes move by up to 18 cm, as
    # its static compliance says, plausible and not named
    soft = Muscle(MuscleParameters(K=[1000.0] * 5, L=[10.0] * 5, m=[0.01] * 5))
    t = np.arange(2000) * 1e-3
    res = simulate(soft, t, {"P_ext": np.full(t.size, 30.0)})
    X = np.vstack([res[n] for n in POSITIONS])
    static = np.linalg.solve(soft.stiffness_matrix, -30.0 * np.eye(5)[0])  # x0 away from the origin
    np.testing.assert_allclose(X[:, -1], static, rtol=1e-6)  # settled by 2 s
    assert 0.1 < np.abs(X).max() < MAX_DISPLACEMENT
    assert marker_scale_warnings(POSITIONS, X) == []


@pytest.mark.parametrize("k", range(5))
def test_one_marker_in_mm_is_named(clean, k):
    for X in clean:
        Y = X.copy()
        Y[k] *= 1000.0
        lines = marker_scale_warnings(POSITIONS, Y)
        assert len(lines) == 1 and f"x{k}" in lines[0] and "in m" in lines[0]
        # the others are not named
        assert not any(f"x{j} " in lines[0] or f"x{j} (" in lines[0] for j in range(5) if j != k)


def test_all_markers_in_mm_or_absolute_positions(clean):
    for X in clean:
        (line,) = marker_scale_warnings(POSITIONS, 1000.0 * X)
        assert "mm (divide by 1000)" in line
        lab = X + np.array([1.21, 1.26, 1.31, 1.37, 1.42])[:, None]  # lab coordinates, m
        (line,) = marker_scale_warnings(POSITIONS, lab)
        assert "absolute positions" in line and "x4" in line  # the farthest one


def test_missing_samples_and_empty_markers():
    X = _own_markers(3)
    X[2, 100:150] = np.nan
    X[4] = np.nan  # a marker never seen is left out
    assert marker_scale_warnings(POSITIONS, X) == []
    X[3] *= 1000.0
    assert "x3" in marker_scale_warnings(POSITIONS, X)[0]


def test_invert_and_verify_say_it():
    X = _own_markers(5)
    t = np.arange(X.shape[1]) * 1e-3
    P = 20.0 * ((t >= 0.05) & (t < 0.25))
    cols = {n: X[i] for i, n in enumerate(POSITIONS)} | {"P_ext": P}
    clean = invert(Muscle(OWN), Recording(t, cols), "joint", kernel_residual=False)
    assert not any("out of scale" in w for w in clean.warnings)
    cols["x3"] = 1000.0 * X[3]
    rec = Recording(t, cols)
    res = invert(Muscle(OWN), rec, kernel_residual=False)  # the default model too
    assert any("x3" in w and "out of scale" in w for w in res.warnings)
    ver = verify(Muscle(OWN), rec, res)
    assert any("x3" in w for w in ver.warnings) and "warning: marker x3" in str(ver)
    assert ver.to_dict()["warnings"] == ver.warnings


def _loaded_trial(noise: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Our muscle pulled by a ramp to 12 N (0.05-0.2 s) and held: t, markers, P_ext."""
    t = np.arange(600) * 1e-3
    P = 12.0 * np.clip((t - 0.05) / 0.15, 0.0, 1.0)
    res = simulate(Muscle(OWN), t, {"P_ext": P})
    X = np.vstack([res[n] for n in POSITIONS])
    X = X + noise * np.random.default_rng(6).standard_normal(X.shape)
    return t, X, P


def test_a_zero_frame_under_load_is_named():
    t, X, P = _loaded_trial(2e-5)
    # the whole trial, or a noise-free simulation from rest: no zero frame under load
    assert reference_load_warning(t, X, P) is None
    t0, X0, P0 = _loaded_trial(0.0)
    assert np.all(X0[:, 0] == 0.0) and P0[0] == 0.0
    assert reference_load_warning(t0, X0, P0) is None
    # cropped at 0.25 s (12 N on) and zeroed at its first frame, as a reader does
    c = slice(250, None)
    Xc = X[:, c] - X[:, c][:, :1]
    line = reference_load_warning(t[c] - t[250], Xc, P[c])
    assert line is not None and "P_ext is 12 N" in line and "--reference-frame" in line
    # zeroed at a frame of 0.4 N (3 % of 12 N, below LOAD_FRACTION): not named
    k = int(np.searchsorted(P, 0.4))
    assert P[k] < LOAD_FRACTION * P.max()
    assert reference_load_warning(t, X - X[:, k : k + 1], P) is None


def test_invert_names_a_zero_frame_under_load():
    t, X, P = _loaded_trial(2e-5)
    c = slice(250, None)
    Xc = X[:, c] - X[:, c][:, :1]
    cols = {n: Xc[i] for i, n in enumerate(POSITIONS)} | {"P_ext": P[c]}
    res = invert(Muscle(OWN), Recording(t[c] - t[250], cols), kernel_residual=False)
    assert any("all zero at t = 0 s" in w for w in res.warnings)


def test_identification_names_a_marker_in_mm():
    from myochain.identification import paper_identify, simulate_protocol, stepwise_protocol
    from myochain.identification.diagnostics import IdentificationWarning

    protocol = stepwise_protocol((10.0, 20.0), step_duration=0.5, rate=500.0)
    rec = simulate_protocol(Muscle(OWN), protocol, noise_sd=2e-5, rng=np.random.default_rng(7))
    cols = dict(rec.columns)
    cols["x2"] = 1000.0 * cols["x2"]
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            paper_identify(Recording(rec.t, cols), OWN.m)
        except ValueError:  # what the fit makes of such markers is not the point here
            pass
    first = caught[0]  # said before anything else
    assert first.category is IdentificationWarning
    assert "marker x2" in str(first.message) and "out of scale" in str(first.message)


def test_long_warnings_are_printed_whole(capsys):
    # the command line cuts an error to one line of LINE_LIMIT characters; a warning is
    # printed whole (a user's warnings lost their thresholds and remedies to " ... ")
    import warnings

    from myochain._messages import LINE_LIMIT
    from myochain.cli._console import reported_warnings

    text = "the start of a long warning " + "x" * (2 * LINE_LIMIT) + " and what to do"
    with reported_warnings("invert") as printed:
        warnings.warn(text, UserWarning, stacklevel=1)
    err = capsys.readouterr().err
    assert printed == [f"myochain invert: warning: {text}"]
    assert err.strip() == printed[0]

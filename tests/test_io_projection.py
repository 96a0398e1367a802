"""3-D markers to line-of-action displacements (docs/conventions.rst sign convention)."""

from __future__ import annotations

import numpy as np
import pytest

from myochain.errors import ParameterError, RecordingError
from myochain.io import MarkerMap, project_markers


def _straight(n=4, axis=(0.0, 0.0, 1.0)):
    e = np.asarray(axis) / np.linalg.norm(axis)
    f = np.arange(n)[:, None]
    pos = {f"M{k}": (0.1 - 0.02 * k) * (-e) + (-1e-3 * (5 - k)) * f * e for k in range(5)}
    pos["O"] = np.zeros((n, 3))
    return pos


def test_displacements_positive_towards_origin():
    pos = _straight()
    x, e = project_markers(pos, MarkerMap("M0", "M1", "M2", "M3", "M4", origin="O"))
    np.testing.assert_allclose(e, [0, 0, 1], atol=1e-15)
    for k in range(5):  # exact by construction
        np.testing.assert_allclose(x[f"x{k}"], -1e-3 * (5 - k) * np.arange(4), atol=1e-15)


def test_origin_motion_cancels_and_axis_overrides():
    pos = _straight()
    drift = np.array([[0.0, 0.0, 0.0], [0.01, 0.02, 0.03], [0.02, 0.04, 0.06], [0.03, 0.0, 0.0]])
    moved = {k: v + drift for k, v in pos.items()}
    m = MarkerMap("M0", "M1", "M2", "M3", "M4", origin="O")
    a, _ = project_markers(pos, m)
    b, _ = project_markers(moved, m)
    for k in a:
        np.testing.assert_allclose(b[k], a[k], atol=1e-15)
    # Without an origin marker the drift is not removed, and axis sets the direction.
    c, e = project_markers(moved, MarkerMap("M0", "M1", "M2", "M3", "M4", axis=(0, 0, 2)))
    np.testing.assert_allclose(e, [0, 0, 1])
    np.testing.assert_allclose(c["x0"], a["x0"] + drift[:, 2], atol=1e-15)


def test_reference_frame_and_missing_samples():
    pos = _straight()
    pos["M3"][2] = np.nan
    x, _ = project_markers(
        pos, MarkerMap("M0", "M1", "M2", "M3", "M4", origin="O", reference_frame=1)
    )
    assert x["x0"][1] == 0.0
    assert np.isnan(x["x3"][2]) and np.isfinite(x["x3"][[0, 1, 3]]).all()
    with pytest.raises(RecordingError, match=r"frame 2: marker 'M3' is missing at the reference"):
        project_markers(pos, MarkerMap("M0", "M1", "M2", "M3", "M4", reference_frame=2))


def test_bad_maps_and_shapes():
    with pytest.raises(ParameterError, match="more than once"):
        MarkerMap("A", "A", "B", "C", "D")
    with pytest.raises(ParameterError, match="axis must be 3 finite numbers"):
        MarkerMap("A", "B", "C", "D", "E", axis=(0, 0, 0))
    with pytest.raises(ParameterError, match=r"lacks \['x4'\]"):
        MarkerMap.from_string("x0=A,x1=B,x2=C,x3=D")
    m = MarkerMap.from_string("x0=A,x1=B,x2=C,x3=D,x4=E,origin=O,axis=1:0:0,reference_frame=2")
    assert (m.origin, m.axis, m.reference_frame) == ("O", (1.0, 0.0, 0.0), 2)
    with pytest.raises(RecordingError, match=r"'A' must have shape \(N, 3\)"):
        project_markers({k: np.zeros((3, 2)) for k in "ABCDE"}, MarkerMap(*"ABCDE"))
    with pytest.raises(RecordingError, match="reference frame 5 is out of range"):
        project_markers(
            {k: np.zeros((3, 3)) for k in "ABCDE"}, MarkerMap(*"ABCDE", reference_frame=5)
        )

"""JSON writers and readers for parameters and analysis results: round trips."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from myochain import Muscle, MuscleParameters
from myochain.errors import ParameterError, RecordingError
from myochain.io import read_json, read_parameters, to_jsonable, write_json


def test_parameters_round_trip(tmp_path):
    p = MuscleParameters.paper().replace(extra={"lengthening": {"K": [1, 2, 3, 4, 5]}})
    path = tmp_path / "p.json"
    write_json(path, p)
    raw = json.loads(path.read_text())
    assert raw["K"] == [31000.0, 5000.0, 1500.0, 5000.0, 31000.0]  # docs/conventions.rst schema
    assert read_parameters(path) == p
    assert MuscleParameters.load(path) == p


def test_analysis_round_trip_complex_arrays_and_non_finite(tmp_path):
    poles = Muscle().poles
    data = {
        "poles": poles,
        "gain": np.array([[1.0, np.nan], [np.inf, -np.inf]]),
        "label": "figure C",
        "pole0": complex(poles[0]),
        "count": np.int64(10),
        "flags": [True, None],
    }
    path = tmp_path / "analysis.json"
    write_json(path, data)
    back = read_json(path)
    np.testing.assert_array_equal(back["poles"], poles)  # repr floats: exact
    assert back["pole0"] == complex(poles[0])
    g = np.array(back["gain"], dtype=float)
    assert np.isnan(g[0, 1]) and g[1, 0] == np.inf and g[1, 1] == -np.inf
    assert back["label"] == "figure C" and back["count"] == 10 and back["flags"] == [True, None]


def test_dataclasses_and_errors(tmp_path):
    @dataclass
    class Row:
        name: str
        value: np.ndarray

    assert to_jsonable(Row("a", np.arange(3))) == {"name": "a", "value": [0, 1, 2]}
    with pytest.raises(TypeError, match=r"obj\['x'\]: object has no JSON form"):
        to_jsonable({"x": object()})
    with pytest.raises(TypeError, match="keys must be str"):
        to_jsonable({1: 2})
    bad = tmp_path / "bad.json"
    bad.write_text('{"K": [1, 2,\n  }')
    with pytest.raises(RecordingError, match=r"bad.json, line 2, column 3"):
        read_json(bad)
    with pytest.raises(ParameterError, match=r"bad.json, line 2"):
        read_parameters(bad)


def test_failed_write_leaves_previous_file(tmp_path):
    path = tmp_path / "p.json"
    write_json(path, {"a": 1})
    with pytest.raises(TypeError):
        write_json(path, {"a": object()})
    assert read_json(path) == {"a": 1}


def test_analysis_objects_round_trip(tmp_path):
    from myochain.analysis import modes

    result = modes(Muscle())
    path = tmp_path / "modes.json"
    write_json(path, result)
    back = read_json(path)
    np.testing.assert_array_equal(back["poles"], np.asarray(result.poles))  # exact repr

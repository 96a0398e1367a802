"""MuscleParameters: validation and JSON in the schema of docs/conventions.rst."""

import json

import numpy as np
import pytest

from myochain import MuscleParameters, ParameterError


def test_paper_values():
    # The preset's values are checked through what they produce against the paper's
    # figure C (tests/test_foundation_simulate.py); here the properties the paper states
    # of them: every part has the time constant L/K = 0.1 s, and the tendons are alike.
    p = MuscleParameters.paper()
    np.testing.assert_allclose(p.time_constants, 0.1, rtol=1e-15)
    assert p.K[0] == p.K[4] and p.L[0] == p.L[4]


@pytest.mark.parametrize(
    ("field", "values", "match"),
    [
        ("K", [1, 2, 3, 4, -5], r"K\[4\].*-5"),
        ("L", [1, 0, 3, 4, 5], r"L\[1\].*0"),
        ("m", [1, 2, float("nan"), 4, 5], r"m\[2\].*nan"),
        ("K", [1, 2, 3, 4], "5 values"),
        ("L", [1, 2, 3, float("inf"), 5], r"L\[3\].*inf"),
    ],
)
def test_invalid_values_name_parameter_index_and_value(field, values, match):
    kw = {"K": [1.0] * 5, "L": [1.0] * 5, "m": [1.0] * 5}
    kw[field] = values
    with pytest.raises(ParameterError, match=match):
        MuscleParameters(**kw)


def test_wrong_type():
    with pytest.raises(TypeError, match="K must be a sequence of 5 numbers"):
        MuscleParameters(K="abc", L=[1] * 5, m=[1] * 5)


def test_json_round_trip_keeps_extra_fields(tmp_path):
    p = MuscleParameters.paper().replace(extra={"lengthening": {"K": [1, 2, 3, 4, 5]}, "note": "x"})
    path = tmp_path / "p.json"
    p.save(path)
    data = json.loads(path.read_text())
    assert set(data) == {"K", "L", "m", "lengthening", "note"}
    q = MuscleParameters.load(path)
    assert q == p
    assert q.extra["lengthening"] == {"K": [1, 2, 3, 4, 5]}


def test_json_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"K": [1, 2, 3, 4, 5], "L": [1, 2, 3, 4, 5]}')
    with pytest.raises(ParameterError, match="missing key.*m"):
        MuscleParameters.load(bad)
    bad.write_text('{"K": [1, 2, 3')
    with pytest.raises(ParameterError, match="not valid JSON"):
        MuscleParameters.load(bad)
    bad.write_text("[1, 2]")
    with pytest.raises(ParameterError, match="JSON object"):
        MuscleParameters.load(bad)


def test_parameters_are_immutable():
    p = MuscleParameters.paper()
    with pytest.raises(ValueError):
        p.K[0] = 1.0

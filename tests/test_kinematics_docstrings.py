"""numpydoc validation of the public docstrings of myochain.kinematics."""

from __future__ import annotations

import pytest
from _docstrings import docstring_errors, public_objects

pytest.importorskip("numpydoc.validate")

MODULES = (
    "myochain.kinematics.models",
    "myochain.kinematics.filter",
    "myochain.kinematics.steady_state",
    "myochain.kinematics.likelihood",
    "myochain.kinematics.result",
    "myochain.kinematics.estimate",
    "myochain.kinematics.demo_section",
)
PUBLIC = list(public_objects(MODULES))


@pytest.mark.parametrize(("qualname", "obj"), PUBLIC, ids=[q for q, _ in PUBLIC])
def test_docstring(qualname, obj) -> None:  # noqa: ANN001
    errors = docstring_errors(qualname, obj)
    assert not errors, f"{qualname}: {errors}"

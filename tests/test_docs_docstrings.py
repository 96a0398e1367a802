"""numpydoc validation of the public docstrings of the readers, batch and report modules."""

from __future__ import annotations

import pytest
from _docstrings import docstring_errors, public_objects

pytest.importorskip("numpydoc.validate")

MODULES = (
    "myochain.io.c3d",
    "myochain.io.trc",
    "myochain.io.projection",
    "myochain.io.jsonio",
    "myochain.io.readers",
    "myochain.batch.run",
    "myochain.batch.steps",
    "myochain.batch.result",
    "myochain.batch.pipeline",
    "myochain.report",
)
PUBLIC = list(public_objects(MODULES))


@pytest.mark.parametrize(("qualname", "obj"), PUBLIC, ids=[q for q, _ in PUBLIC])
def test_docstring(qualname, obj):
    errors = docstring_errors(qualname, obj)
    assert not errors, f"{qualname}: {errors}"

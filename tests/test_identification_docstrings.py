"""numpydoc validation of the public docstrings of the identification modules."""

from __future__ import annotations

import pytest
from _docstrings import docstring_errors, public_objects

pytest.importorskip("numpydoc.validate")

MODULES = (
    "myochain.identification.protocol",
    "myochain.identification.segmentation",
    "myochain.identification.paper",
    "myochain.identification.greybox",
    "myochain.identification.piecewise",
    "myochain.identification.tables",
    "myochain.identification.demo_section",
)
PUBLIC = list(public_objects(MODULES))


@pytest.mark.parametrize(("qualname", "obj"), PUBLIC, ids=[q for q, _ in PUBLIC])
def test_docstring(qualname, obj):
    errors = docstring_errors(qualname, obj)
    assert not errors, f"{qualname}: {errors}"

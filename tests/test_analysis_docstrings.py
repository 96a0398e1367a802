"""numpydoc validation of the public docstrings of myochain.analysis."""

from __future__ import annotations

import dataclasses
import importlib
import inspect

import pytest

validate = pytest.importorskip("numpydoc.validate").validate

MODULES = (
    "myochain.analysis.pairs",
    "myochain.analysis.modes",
    "myochain.analysis.frequency",
    "myochain.analysis.step",
    "myochain.analysis.clamped",
    "myochain.analysis.kernels",
    "myochain.analysis.components",
    "myochain.analysis.hermite",
    "myochain.analysis.plots",
    "myochain.analysis.protocols",
    "myochain.analysis.summary",
)
#: A docstring exists, its summary is a sentence, parameters match, returns are stated.
CHECKS = {"GL08", "SS01", "SS03", "PR01", "PR02", "PR04", "RT01"}


def _public():
    for name in MODULES:
        mod = importlib.import_module(name)
        for attr in mod.__all__:
            obj = getattr(mod, attr)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == name:
                yield f"{name}.{attr}", obj


PUBLIC = list(_public())


@pytest.mark.parametrize(("qualname", "obj"), PUBLIC, ids=[q for q, _ in PUBLIC])
def test_docstring(qualname, obj):
    checks = set(CHECKS)
    if inspect.isclass(obj) and (
        dataclasses.is_dataclass(obj) or (obj.__doc__ and "Attributes" in obj.__doc__)
    ):
        checks.discard("PR01")  # classes documenting their fields as Attributes
    errors = [(c, m) for c, m in validate(qualname)["errors"] if c in checks]
    assert not errors, f"{qualname}: {errors}"

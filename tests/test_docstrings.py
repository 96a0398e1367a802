"""numpydoc validation of every public docstring of the package (all its modules)."""

from __future__ import annotations

import pkgutil

import numpydoc.validate  # noqa: F401 - the [test] extra installs it; no skip
import pytest
from _docstrings import docstring_errors, public_objects

import myochain

MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(myochain.__path__, prefix="myochain.")
    if not m.ispkg
    and not m.name.rsplit(".", 1)[-1].startswith("_")
    # sub-command plumbing (register/run): documented by each command's --help
    and not m.name.startswith("myochain.cli.")
)
PUBLIC = list(public_objects(MODULES))


def test_every_module_is_seen():
    # Sanity check of the discovery itself: one module of each subpackage.
    for name in (
        "myochain.model",
        "myochain.analysis.kernels",
        "myochain.kinematics.estimate",
        "myochain.identification.greybox",
        "myochain.forces.joint",
        "myochain.io.c3d",
        "myochain.batch.run",
        "myochain.recursion",
    ):
        assert name in MODULES


@pytest.mark.parametrize(("qualname", "obj"), PUBLIC, ids=[q for q, _ in PUBLIC])
def test_docstring(qualname, obj):
    errors = docstring_errors(qualname, obj)
    assert not errors, f"{qualname}: {errors}"

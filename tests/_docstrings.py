"""numpydoc validation shared by the docstring tests: list a module's public objects and
check their docstrings."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from collections.abc import Iterable, Iterator

#: A docstring exists, its summary is a sentence, parameters match, returns are stated.
CHECKS = frozenset({"GL08", "SS01", "SS03", "PR01", "PR02", "PR04", "RT01"})


def public_objects(modules: Iterable[str]) -> Iterator[tuple[str, object]]:
    """``(qualified name, object)`` of every function and class in each module's
    ``__all__`` that the module defines itself."""
    for name in modules:
        mod = importlib.import_module(name)
        for attr in mod.__all__:
            obj = getattr(mod, attr)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == name:
                yield f"{name}.{attr}", obj


def docstring_errors(qualname: str, obj: object, checks: Iterable[str] = CHECKS) -> list:
    """The numpydoc validation errors of ``obj`` among ``checks``."""
    from numpydoc.validate import validate

    wanted = set(checks)
    if inspect.isclass(obj) and (
        dataclasses.is_dataclass(obj)
        or getattr(obj, "_is_protocol", False)
        or (obj.__doc__ and "Attributes" in obj.__doc__)
    ):
        wanted.discard("PR01")  # classes that document their fields as Attributes
    return [(c, m) for c, m in validate(qualname)["errors"] if c in wanted]

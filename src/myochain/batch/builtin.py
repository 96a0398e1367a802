"""The names of the built-in batch steps (a module of its own, so that listing them imports
nothing)."""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["BUILTIN_STEPS", "BUILTIN_IMPORTS", "worker_modules"]

#: Built-in steps by name, as ``"module:function"`` (imported when first used).
BUILTIN_STEPS: dict[str, str] = {
    "summary": "myochain.batch.steps:summary",
    "simulate": "myochain.batch.steps:simulate_check",
    "smooth": "myochain.batch.pipeline:smooth",
    "identify": "myochain.batch.pipeline:identify",
    "invert": "myochain.batch.pipeline:invert_forces",
}

#: Modules a built-in step imports when it runs (beyond its own module).
BUILTIN_IMPORTS: dict[str, tuple[str, ...]] = {
    "summary": (),
    "simulate": ("myochain.admissible", "myochain.simulation"),
    "smooth": ("myochain.kinematics.estimate", "myochain.io.kinematic_columns"),
    "identify": ("myochain.identification",),
    "invert": ("myochain.forces",),
}

#: Modules every trial imports: running it and reading its file (pandas parses CSV).
_TRIAL_IMPORTS = ("myochain.batch.run", "myochain.io.readers", "pandas")


def worker_modules(steps: Iterable[object]) -> list[str]:
    """The modules of myochain (and pandas) a worker imports to run ``steps``.

    Only the package's own modules are listed: a user's module is imported in each worker
    that runs its step (importing it elsewhere first might start threads, say).

    Parameters
    ----------
    steps : iterable
        Steps as :func:`~myochain.batch.process_many` takes them: a built-in name (or a
        pair ``(name, step)`` with a built-in name, such as a :func:`functools.partial`
        of a built-in step) brings its module and what it imports; other steps add
        nothing.

    Returns
    -------
    list of str
        Module names, each once, those of reading and running a trial first.
    """
    out = list(_TRIAL_IMPORTS)
    for step in steps:
        name = step[0] if isinstance(step, tuple) and len(step) == 2 else step
        if isinstance(name, str) and name in BUILTIN_STEPS:
            out += [BUILTIN_STEPS[name].partition(":")[0], *BUILTIN_IMPORTS[name]]
    return list(dict.fromkeys(out))

"""The names of the built-in batch steps (a module of its own, so that listing them imports
nothing)."""

from __future__ import annotations

__all__ = ["BUILTIN_STEPS"]

#: Built-in steps by name, as ``"module:function"`` (imported when first used).
BUILTIN_STEPS: dict[str, str] = {
    "summary": "myochain.batch.steps:summary",
    "simulate": "myochain.batch.steps:simulate_check",
    "smooth": "myochain.batch.pipeline:smooth",
    "identify": "myochain.batch.pipeline:identify",
    "invert": "myochain.batch.pipeline:invert_forces",
}

"""Every public module of the package has its page in the API reference (docs/api.rst)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _public_modules() -> set[str]:
    out = set()
    for path in (ROOT / "src" / "myochain").rglob("*.py"):
        parts = list(path.relative_to(ROOT / "src").with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not any(p.startswith("_") for p in parts):
            out.add(".".join(parts))
    return out


def _listed() -> tuple[set[str], set[str]]:
    """Modules named in the autosummary directives, and those listed recursively."""
    text = (ROOT / "docs" / "api.rst").read_text()
    listed, recursive = set(), set()
    for block in re.split(r"\n\.\. autosummary::", text)[1:]:
        lines = block.split("\n\n", 2)
        options, names = lines[0], lines[1] if len(lines) > 1 else ""
        found = set(re.findall(r"^\s+(myochain[\w.]*)\s*$", names, flags=re.M))
        listed |= found
        if ":recursive:" in options:
            recursive |= found
    return listed, recursive


def test_every_public_module_is_in_the_api_reference():
    listed, recursive = _listed()
    missing = sorted(
        m
        for m in _public_modules() - {"myochain"}
        if m not in listed and not any(m.startswith(r + ".") for r in recursive)
    )
    assert not missing, missing
    # and nothing listed that does not exist (a renamed module)
    assert listed <= _public_modules(), sorted(listed - _public_modules())

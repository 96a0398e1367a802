"""The ``myochain`` command line.

Each sub-command lives in its own module of this package with two functions:
``register(subparsers)``, which adds its parser, and ``run(args)``, which carries it out
and returns the exit status. Errors in the user's input (a :class:`ValueError`,
:class:`TypeError` or :class:`OSError`) end the command with status 2 and a one-line
message, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

__all__ = ["main", "build_parser", "COMMANDS"]

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS = ("demo", "simulate", "smooth", "analyze", "batch", "identify", "invert", "verify")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="myochain",
        description=(
            "Wojnicz & Wittbrodt's five-part muscle as a linear state-space system: "
            "simulate, analyse, identify, and recover internal forces. SI units throughout."
        ),
    )
    parser.add_argument("--version", action="version", version=f"myochain {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except (ValueError, TypeError, OSError, KeyError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"myochain {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"myochain {args.command}: error: not enough memory for this input", file=sys.stderr)
        return 2
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The ``myochain`` command line.

Each sub-command lives in its own module of this package, which declares its ``HELP``
line and ``DESCRIPTION``, adds its options in ``add_arguments(parser)`` and carries itself
out in ``run(args)``, returning the exit status; :func:`build_parser` assembles them. The modules import only the standard library and
:mod:`myochain`'s light modules at the top; the capabilities they run are imported inside
``run``, so that ``myochain --help`` starts at once.

Exit status: 0 on success; 2 with a one-line message for a mistake in the input (a
:class:`~myochain.errors.MyochainError`, a file that cannot be read or written, or a bad
option); 1 with a one-line message for an internal error, a bug in myochain, whose
traceback is written to a log file (printed too with ``--debug``). Warnings are printed as
one line each, naming the option that addresses them.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence

from .._messages import one_line
from ..errors import MyochainError

__all__ = ["main", "build_parser", "COMMANDS", "USER_ERRORS"]

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS = (
    "demo",
    "report",
    "simulate",
    "inspect",
    "smooth",
    "analyze",
    "batch",
    "identify",
    "invert",
    "verify",
)

#: Exceptions that are the user's mistake (exit status 2): myochain's own refusals of bad
#: input and files that cannot be read or written. Anything else is a bug (status 1).
USER_ERRORS: tuple[type[BaseException], ...] = (MyochainError, OSError)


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
    _add_common(parser, default=False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        command = importlib.import_module(f"{__name__}.{name}")
        p = sub.add_parser(name, help=command.HELP, description=command.DESCRIPTION)
        command.add_arguments(p)
        p.set_defaults(func=command.run)
    for p in sub.choices.values():
        _add_common(p, default=argparse.SUPPRESS)
    return parser


def _add_common(parser: argparse.ArgumentParser, default: object) -> None:
    """``--quiet`` and ``--debug``, accepted before or after the sub-command."""
    if "--quiet" not in parser._option_string_actions:
        parser.add_argument(
            "--quiet", action="store_true", default=default, help="no progress on stderr"
        )
    parser.add_argument(
        "--debug",
        action="store_true",
        default=default,
        help="print the traceback of an internal error (it is always written to a log file)",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    from ._console import report_internal_error, reported_warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    command = args.command
    try:
        with reported_warnings(command):
            status = args.func(args)
    except BrokenPipeError:  # stdout closed early (``| head``): not an error
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except USER_ERRORS as exc:
        msg = str(exc).strip() or type(exc).__name__
        if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
            # "[Errno 2] No such file or directory: 'x.csv'" -> "x.csv: no such file or directory"
            msg = f"{exc.filename}: {exc.strerror[:1].lower()}{exc.strerror[1:]}"
        print(one_line(f"myochain {command}: error: {msg}", paths=_paths(args)), file=sys.stderr)
        return 2
    except MemoryError:
        print(f"myochain {command}: error: not enough memory for this input", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"myochain {command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so, keep the traceback
        report_internal_error(command, exc, debug=args.debug)
        return 1
    return int(status or 0)


def _paths(args: argparse.Namespace) -> list[str]:
    """File names given on the command line (a long one may be shortened in a message)."""
    values = [v for v in vars(args).values() if isinstance(v, str) and os.sep in v]
    return sorted(values, key=len, reverse=True)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

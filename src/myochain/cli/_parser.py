"""The argument parser of the command line: negative numbers are values (internal)."""

from __future__ import annotations

import argparse
import re
from typing import NoReturn

__all__ = ["Parser", "NEGATIVE_NUMBER"]

#: A negative number as the numeric options take it: ``-2``, ``-0.5``, ``-.5``,
#: ``-2e-5``, ``-1E+3``, ``-inf``, ``-nan``.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.I)


class Parser(argparse.ArgumentParser):
    """:class:`argparse.ArgumentParser` that takes ``--noise-sd -2e-5`` as a value.

    argparse takes ``-1`` and ``-0.5`` for values, but ``-2e-5`` for an option, so
    ``--noise-sd -2e-5`` failed with "expected one argument" before the range check could
    say what the option accepts. Every parser of the command line (sub-commands
    included) is of this class.
    """

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        """Print the usage and ``message`` (with a hint for an option left without its
        value) and exit with status 2."""
        m = re.fullmatch(r"argument (\S+?)(?:/\S+)?: expected one argument", message)
        if m:
            option = m.group(1)
            message += f" (write a value that starts with '-' as {option}=VALUE)"
        super().error(message)

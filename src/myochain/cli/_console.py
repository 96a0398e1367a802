"""What the command line prints on standard error: warnings, progress, internal errors
(internal).

* :func:`reported_warnings` turns every warning raised while a command runs into one plain
  line, ``myochain COMMAND: warning: ...``, with the command-line option that addresses it
  (:meth:`myochain.errors.MyochainWarning.cli_text`), never Python source lines or advice
  in terms of Python keywords the command line does not have.
* :class:`Progress` shows the stage a slow command is in and the time spent, as a
  :mod:`tqdm` bar on standard error when it is a terminal (``--quiet`` turns it off);
  standard output is never touched.
* :func:`report_internal_error` writes the traceback of a bug to a log file and prints
  one line saying where it is.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import threading
import traceback
import warnings
from collections.abc import Iterator
from typing import Any

from .._messages import one_line
from ..errors import warning_text

__all__ = ["reported_warnings", "Progress", "say", "report_internal_error", "warning_text"]


def say(line: str) -> None:
    """Print one line to standard error without breaking a progress bar."""
    from tqdm import tqdm

    tqdm.write(line, file=sys.stderr)


@contextlib.contextmanager
def reported_warnings(command: str) -> Iterator[list[str]]:
    """Print each distinct warning raised inside the block as one line on standard error.

    Parameters
    ----------
    command : str
        The sub-command's name, for the prefix ``myochain COMMAND: warning:``.

    Yields
    ------
    list of str
        The lines printed so far.
    """
    printed: list[str] = []

    def show(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
        # one line, never cut: its middle holds the thresholds, its end what to do
        text = f"myochain {command}: warning: {warning_text(message)}"
        if text not in printed:
            printed.append(text)
            say(text)

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        # Deprecations inside the libraries myochain uses are not the user's business.
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        warnings.showwarning = show
        yield printed


class Progress:
    """Stages of a slow command, with the time spent, on standard error.

    Parameters
    ----------
    command : str
        The sub-command's name (the bar's label).
    stages : int
        How many stages the command goes through.
    quiet : bool
        Show nothing.

    Notes
    -----
    The bar is drawn only when standard error is a terminal (tqdm's convention); the time
    shown is refreshed twice a second while a stage runs, so a long stage is not silence.
    """

    def __init__(self, command: str, stages: int, *, quiet: bool = False) -> None:
        self._bar: Any = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if quiet or not _is_terminal(sys.stderr):
            return
        from tqdm import tqdm

        self._bar = tqdm(
            total=stages,
            desc=f"myochain {command}",
            file=sys.stderr,
            leave=False,
            bar_format="{desc}{postfix} [{n_fmt}/{total_fmt}, {elapsed}]",  # "desc, stage"
            postfix="",
        )
        self._thread = threading.Thread(target=self._tick, daemon=True)
        self._thread.start()

    def _tick(self) -> None:
        while not self._stop.wait(0.5):
            self._bar.refresh()

    def stage(self, text: str) -> None:
        """Start a stage: ``text`` says what the command is doing now."""
        if self._bar is not None:
            if self._bar.postfix:
                self._bar.update(1)
            self._bar.set_postfix_str(text)

    def close(self) -> None:
        """Remove the bar."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _is_terminal(stream: object) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # closed stream
        return False


def report_internal_error(command: str, exc: BaseException, *, debug: bool) -> None:
    """Print one line for an unexpected exception; its traceback goes to a log file (and
    to standard error with ``--debug``).

    Parameters
    ----------
    command : str
        The sub-command's name.
    exc : BaseException
        The exception.
    debug : bool
        Also print the traceback.
    """
    text = "".join(traceback.format_exception(exc))
    where = "not written (no writable temporary folder)"
    try:
        fd, path = tempfile.mkstemp(prefix=f"myochain-{command}-", suffix=".log")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(f"myochain {command}: {' '.join(sys.argv)}\n{text}")
        where = path
    except OSError:
        pass
    msg = one_line(str(exc), 80) or type(exc).__name__
    if debug:
        print(text, end="", file=sys.stderr)
    print(
        f"myochain {command}: internal error (a bug in myochain, not in your input): "
        f"{type(exc).__name__}: {msg}; traceback in {where}"
        + ("" if debug else " (run with --debug to print it)"),
        file=sys.stderr,
    )

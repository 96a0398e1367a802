"""Exceptions and warnings of myochain.

Every error raised for bad input subclasses both :class:`MyochainError` and a builtin
(:class:`ValueError` or :class:`TypeError`) and names the offending parameter, so that
callers can catch either the builtin or the myochain class. Any other exception escaping
myochain is a bug in myochain, and the command line reports it as one (exit status 1),
not as a mistake in the input (exit status 2).

Every warning of myochain subclasses :class:`MyochainWarning`, which carries the advice
that addresses it twice: in the terms of the Python API (part of the warning's text) and
in the terms of the command line (:attr:`MyochainWarning.cli_hint`), which the command
line prints instead.
"""

from __future__ import annotations

__all__ = [
    "MyochainError",
    "ParameterError",
    "ParameterTypeError",
    "SignalNameError",
    "TimeGridError",
    "RecordingError",
    "MappingError",
    "IdentificationError",
    "PrecisionError",
    "MyochainWarning",
    "warning_text",
]


class MyochainError(Exception):
    """Base class of every exception raised by myochain for bad input."""


class ParameterError(MyochainError, ValueError):
    """A value is out of its admissible range or has the wrong shape."""


class ParameterTypeError(MyochainError, TypeError):
    """An argument has the wrong type (e.g. a string where an array is expected)."""


class SignalNameError(MyochainError, ValueError):
    """A signal name (input, state or output) is not known to the model."""


class TimeGridError(MyochainError, ValueError):
    """A time vector is empty, too short, non-finite, unsorted or not uniform."""


class RecordingError(MyochainError, ValueError):
    """A recording (file or table) is malformed or lacks a required column."""


class MappingError(RecordingError):
    """A recording file lacks what its mapping names (a marker, an analog channel), or the
    mapping cannot apply to it.

    Parameters
    ----------
    message : str
        What is wrong, naming the file.
    field : str
        The part of the mapping that fixes it: ``"markers"``, ``"axis"``,
        ``"reference_frame"``, ``"analog"`` or ``"scale"`` (the command line names its
        option, ``--markers``, ...).
    """

    def __init__(self, message: str, *, field: str) -> None:
        super().__init__(message)
        self.field = field

    def __reduce__(self):  # noqa: ANN204 - keep the field through pickling (worker processes)
        return (_rebuild_mapping_error, (str(self), self.field))


def _rebuild_mapping_error(message: str, field: str) -> MappingError:
    return MappingError(message, field=field)


class IdentificationError(MyochainError, ValueError):
    """An identification step cannot be carried out on the data given."""


class PrecisionError(MyochainError, ValueError):
    """A method cannot compute its result accurately on the data given: a limit of the
    method in floating point, not a mistake in the input. The message says how far off
    it would be and which option computes the result instead."""


#: The parameters section that every subclass of MyochainWarning inherits in its docstring.
_SUBCLASS_PARAMETERS = """

    Parameters
    ----------
    message, hint, cli_hint : str
        As for :class:`~myochain.errors.MyochainWarning`: what happened, and what addresses
        it in the Python API and on the command line.
"""


class MyochainWarning(UserWarning):
    """Base class of myochain's warnings: what happened, and what addresses it.

    Parameters
    ----------
    message : str
        What happened, in one sentence without advice.
    hint : str, optional
        What addresses it in the Python API (e.g. ``"try start='paper'"``); appended to
        the text of the warning.
    cli_hint : str, optional
        What addresses it on the command line (e.g. ``"give other starting values with
        --params BASE.JSON"``); printed by the command line instead of ``hint``.

    Examples
    --------
    >>> import warnings
    >>> w = MyochainWarning("the fit did not converge", hint="try start='paper'",
    ...                     cli_hint="try --method paper")
    >>> str(w)
    "the fit did not converge; try start='paper'"
    >>> w.cli_text()
    'the fit did not converge; try --method paper'
    """

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__doc__ and "Parameters" not in cls.__doc__ and "__init__" not in vars(cls):
            cls.__doc__ = cls.__doc__.rstrip() + _SUBCLASS_PARAMETERS

    def __init__(
        self, message: str, *, hint: str | None = None, cli_hint: str | None = None
    ) -> None:
        self.message = str(message)
        self.hint = hint
        self.cli_hint = cli_hint
        super().__init__(self.message if hint is None else f"{self.message}; {hint}")

    def __reduce__(self):  # noqa: ANN204 - keep the hints through pickling (worker processes)
        return (_rebuild_warning, (type(self), self.message, self.hint, self.cli_hint))

    def cli_text(self) -> str:
        """The warning as the command line prints it: the message and the CLI hint.

        Returns
        -------
        str
            ``message`` followed by ``cli_hint`` when there is one (never the Python hint).
        """
        return self.message if self.cli_hint is None else f"{self.message}; {self.cli_hint}"


def _rebuild_warning(
    cls: type[MyochainWarning], message: str, hint: str | None, cli_hint: str | None
) -> MyochainWarning:
    return cls(message, hint=hint, cli_hint=cli_hint)


def warning_text(message: Warning | str) -> str:
    """One plain line for a warning.

    Parameters
    ----------
    message : Warning or str
        A warning (as ``warnings`` records it) or its text.

    Returns
    -------
    str
        The command-line text of myochain's warnings (:meth:`MyochainWarning.cli_text`),
        else the message, on one line.
    """
    text = message.cli_text() if isinstance(message, MyochainWarning) else str(message)
    return " ".join(text.split()) or type(message).__name__

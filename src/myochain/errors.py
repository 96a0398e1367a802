"""Exceptions raised by myochain.

Every error raised for bad input subclasses a builtin (:class:`ValueError` or
:class:`TypeError`) and names the offending parameter, so that callers can catch
either the builtin or the myochain class.
"""

from __future__ import annotations

__all__ = [
    "MyochainError",
    "ParameterError",
    "SignalNameError",
    "TimeGridError",
    "RecordingError",
    "IdentificationError",
]


class MyochainError(Exception):
    """Base class of every exception raised by myochain."""


class ParameterError(MyochainError, ValueError):
    """A value is out of its admissible range or has the wrong shape."""


class SignalNameError(MyochainError, ValueError):
    """A signal name (input, state or output) is not known to the model."""


class TimeGridError(MyochainError, ValueError):
    """A time vector is empty, too short, non-finite, unsorted or not uniform."""


class RecordingError(MyochainError, ValueError):
    """A recording (file or table) is malformed or lacks a required column."""


class IdentificationError(MyochainError, ValueError):
    """An identification step cannot be carried out on the data given."""

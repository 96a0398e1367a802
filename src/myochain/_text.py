"""The text of a file that must be UTF-8, or an error that says where it is not (internal)."""

from __future__ import annotations

import codecs
from typing import Literal

__all__ = ["decode_utf8"]


def decode_utf8(
    raw: bytes,
    where: str,
    error: type[Exception],
    expected: str,
    *,
    encoding: Literal["utf-8", "utf-8-sig"] = "utf-8",
) -> str:
    """Decode the bytes of a text file.

    Parameters
    ----------
    raw : bytes
        The file's content.
    where : str
        The file, for the message.
    error : type of Exception
        What to raise when the bytes are not UTF-8 (a :mod:`myochain.errors` class).
    expected : str
        What the file should be, for the message (e.g. ``"a CSV recording"``).
    encoding : {"utf-8", "utf-8-sig"}
        ``"utf-8-sig"`` drops a leading byte-order mark (spreadsheet programs write one).

    Returns
    -------
    str
        The text.

    Raises
    ------
    Exception
        ``error``, naming the file and the first byte (counted from 1) that is not UTF-8.
    """
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError as exc:
        # The "utf-8-sig" decoder counts from after the byte-order mark it drops.
        mark = encoding == "utf-8-sig" and raw.startswith(codecs.BOM_UTF8)
        byte = exc.start + 1 + (len(codecs.BOM_UTF8) if mark else 0)
        raise error(
            f"{where}, byte {byte}: not UTF-8 text ({exc.reason}); expected {expected}"
        ) from None

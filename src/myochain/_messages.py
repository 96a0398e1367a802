"""Error messages that stay one readable line (internal).

A file can hold hundreds of columns, markers or channels. A message that names what the
file has shows the first few and counts the rest (:func:`listing`), and the command line
keeps every error it prints within one line of at most :data:`LINE_LIMIT` characters
(:func:`one_line`). Warnings are printed on one line each, whole: a warning is read
after a run that went through, and its thresholds and remedy are its point.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

__all__ = ["LINE_LIMIT", "listing", "one_line"]

#: The longest line the command line prints for an error, in characters.
LINE_LIMIT = 200

#: Characters of one item kept in a listing (a longer item is cut, with "...").
_ITEM_CHARS = 32


def _item(value: object) -> str:
    text = str(value)
    if len(text) > _ITEM_CHARS:
        return repr(text[: _ITEM_CHARS - 3]) + "..."
    return repr(text)


def listing(items: Iterable[object], keep: int = 3) -> str:
    """The first ``keep`` items, quoted, and a count of the others.

    Parameters
    ----------
    items : iterable
        Names (labels, columns, fields); each is quoted, and one longer than 32 characters
        is cut.
    keep : int
        How many to show.

    Returns
    -------
    str
        ``"'a', 'b', 'c', ... (150 more)"``; ``"'a', 'b'"`` when there are no more than
        ``keep`` (one more than ``keep`` is shown rather than counted); ``"none"`` when
        there are none.

    Examples
    --------
    >>> listing(["PathFileType", "4", "(X/Y/Z)", "a", "b"])
    "'PathFileType', '4', '(X/Y/Z)', ... (2 more)"
    >>> listing(["t", "x0"])
    "'t', 'x0'"
    """
    values = list(items)
    if not values:
        return "none"
    if len(values) <= keep + 1:
        return ", ".join(_item(v) for v in values)
    shown = ", ".join(_item(v) for v in values[:keep])
    return f"{shown}, ... ({len(values) - keep} more)"


def one_line(text: str, limit: int = LINE_LIMIT, *, paths: Iterable[str] = ()) -> str:
    """``text`` on one line of at most ``limit`` characters.

    Parameters
    ----------
    text : str
        The message (line breaks and runs of blanks become one blank).
    limit : int
        Longest result, in characters.
    paths : iterable of str
        File names in the message that may be shortened to their base name when the line
        is too long (the user knows which file they gave).

    Returns
    -------
    str
        The text; if still too long, its start and end joined by ``" ... "`` (the end of
        a message says what fixes the problem, the start where it is).
    """
    line = " ".join(str(text).split())
    for path in paths:
        if len(line) <= limit:
            break
        base = os.path.basename(os.fspath(path))
        if path and base and base != path:
            line = line.replace(path, base)
    if len(line) <= limit:
        return line
    tail = max(limit // 3, 1)
    head = max(limit - tail - 5, 0)
    start, end = line[:head], line[-tail:]
    # Cut at blanks, so that no word is cut in two.
    if " " in start[head // 2 :]:
        start = start[: start.rindex(" ")]
    if " " in end[: tail // 2]:
        end = end[end.index(" ") + 1 :]
    return f"{start} ... {end}"

"""What a user gave, described for an error message: a value quoted short, a path's kind.

:func:`quote` writes a value like ``repr`` but stops after :data:`QUOTE_LIMIT`
characters, reading only what it writes; :func:`not_a_file` says what a path
is instead of a file, from ``os.stat`` alone.  Standard library only.
"""

from __future__ import annotations

import itertools
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: At most this many characters of a value are quoted (then its size is given).
QUOTE_LIMIT = 200


def _size(value: Any) -> str:
    """What a cut-off value is, with its size: ``a list of 12 items``, ``12345 characters``."""
    if isinstance(value, str):
        return f"{len(value)} characters"
    if isinstance(value, dict):
        return f"a mapping of {len(value)} key{'s' if len(value) != 1 else ''}"
    shape = getattr(value, "shape", None)
    if shape is not None and not isinstance(value, (list, tuple)):
        return f"an array of shape {tuple(shape)}"
    try:
        count = len(value)
        return f"a {type(value).__name__} of {count} item{'s' if count != 1 else ''}"
    except TypeError:
        return f"a {type(value).__name__}"


def _pieces(value: Any, limit: int) -> Iterator[str]:
    """The ``repr`` of ``value`` in pieces, reading nested containers lazily."""
    if isinstance(value, (list, tuple)) or (hasattr(value, "tolist") and getattr(value, "ndim", 0)):
        is_tuple = isinstance(value, tuple)
        yield "(" if is_tuple else "["
        for i, item in enumerate(itertools.islice(value, limit)):
            if i:
                yield ", "
            yield from _pieces(item, limit)
        yield ")" if is_tuple else "]"
    elif isinstance(value, dict):
        yield "{"
        for i, (key, item) in enumerate(itertools.islice(value.items(), limit)):
            if i:
                yield ", "
            yield from _pieces(key, limit)
            yield ": "
            yield from _pieces(item, limit)
        yield "}"
    elif isinstance(value, str):
        yield repr(value[: limit + 1])
    elif hasattr(value, "item") and getattr(value, "ndim", None) == 0:
        yield repr(value.item())  # a NumPy scalar, written as the Python number
    else:
        yield repr(value)[: limit + 1]


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)``, cut after ``limit`` characters and then followed by the value's size.

    Parameters
    ----------
    value : Any
        The value to quote: a scalar, string, list, tuple, mapping or NumPy array
        (nested in any way; only the quoted part is read).
    limit : int
        The most characters of the value's ``repr`` to write.

    Returns
    -------
    str
        The ``repr`` when it has at most ``limit`` characters (NumPy scalars and
        arrays written as Python numbers and lists); else its first ``limit``
        characters, ``...`` and the size, e.g. ``[0.5, 0.5, ... (a list of
        2000000 items)`` or ``'abc... (12345 characters)``.
    """
    out: list[str] = []
    length = 0
    for piece in _pieces(value, limit):
        out.append(piece)
        length += len(piece)
        if length > limit:
            return "".join(out)[:limit] + f"... ({_size(value)})"
    return "".join(out)


#: What a path is, by its ``stat`` file type, for :func:`not_a_file`.
_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"))


def not_a_file(path: str | Path) -> str | None:
    """What ``path`` is when it exists but is not a regular file, else None.

    Parameters
    ----------
    path : str or Path
        The path; symbolic links are followed.  Only ``os.stat`` looks at it.

    Returns
    -------
    str or None
        ``"a directory"``, ``"a FIFO (named pipe)"``, ``"a socket"``, ``"a
        character device"``, ``"a block device"`` or ``"not a regular file"``; None
        for a regular file, or for a path that does not exist or cannot be looked at
        (the caller's read reports that).
    """
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISREG(mode):
        return None
    return next((kind for test, kind in _KINDS if test(mode)), "not a regular file")


class UnreadableTextError(ValueError):
    """A file that should hold UTF-8 text cannot be read as such; the message says why."""


def read_text_file(path: str | Path, what: str) -> str:
    """The UTF-8 text of the regular file ``path``, or an :class:`UnreadableTextError`.

    Parameters
    ----------
    path : str or Path
        The file.  It is looked at with ``os.stat`` before it is opened, so a
        FIFO or a directory is refused without blocking.
    what : str
        How the message names the file, e.g. ``"config file 'x.yaml'"``.

    Raises
    ------
    UnreadableTextError
        If ``path`` is not a regular file, cannot be read, or is not UTF-8; the
        message starts with ``what``.
    """
    kind = not_a_file(path)
    if kind is not None:
        raise UnreadableTextError(f"{what} is {kind}, not a text file; give a YAML file")
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise UnreadableTextError(f"cannot read {what}: {e.strerror or e}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise UnreadableTextError(f"{what} is not UTF-8 YAML text (byte 0x{data[e.start]:02x} at "
                             f"offset {e.start} is not UTF-8); give a YAML file") from None

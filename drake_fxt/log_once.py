"""Log a warning once per process: a ``logging.Filter`` that drops repeats of a key.

A record logged with ``extra={ONCE: key}`` passes the first time its logger
sees ``key`` and is dropped afterwards; records without the key always pass.
The keys seen live in the filter, which :func:`once_filter` attaches to the
logger (so they last as long as the logger, i.e. the process).
Standard library only.
"""

from __future__ import annotations

import logging

#: The ``extra`` attribute of a record that names its once-per-process key.
ONCE = "drake_fxt_once"


class OncePerKey(logging.Filter):
    """Drop a record whose :data:`ONCE` key this filter has already passed."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        """Pass a record without a key, or with a key not seen before (and remember it)."""
        key = getattr(record, ONCE, None)
        if key is None:
            return True
        if key in self.seen:
            return False
        self.seen.add(key)
        return True


def once_filter(logger: logging.Logger) -> OncePerKey:
    """The :class:`OncePerKey` filter of ``logger``, attached on the first call."""
    for f in logger.filters:
        if isinstance(f, OncePerKey):
            return f
    f = OncePerKey()
    logger.addFilter(f)
    return f

"""Helper processes that end with the process that started them.

:func:`exit_with_parent` asks the kernel (``prctl(PR_SET_PDEATHSIG)``) to
signal a helper when its parent dies; where there is no ``prctl``,
:func:`while_parent_lives` guards each file a helper writes.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import signal
import sys
from collections.abc import Iterator

#: ``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``.
PR_SET_PDEATHSIG = 1
#: Exit status of a helper that found its parent gone.
ORPHANED = 70


def _prctl_death_signal(sig: int) -> bool:
    """Ask Linux to send ``sig`` to this process when its parent dies; whether it could."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        return _libc().prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


@functools.cache
def _libc() -> ctypes.CDLL:
    """The C library of this process (its own symbols: no search, no subprocess)."""
    return ctypes.CDLL(None, use_errno=True)


def exit_with_parent(parent: int, sig: int = signal.SIGTERM) -> bool:
    """Make this helper end when its parent ``parent`` (a pid) does.

    Call it first thing in a forked helper, with the pid the parent had before
    it forked (``os.getpid()`` there).  ``sig`` must end the helper (its
    action the default one).  A parent that already died is found by
    ``os.getppid()`` and the helper exits at once (status :data:`ORPHANED`).

    Note that Linux sends ``sig`` when the *thread* that forked the helper
    ends, so fork helpers from a thread that lives as long as they should.

    Returns
    -------
    bool
        Whether the kernel will send the signal (False where there is no
        ``prctl``; then only :func:`while_parent_lives` guards the writes).
    """
    armed = _prctl_death_signal(sig)
    if os.getppid() != parent:  # died before prctl took effect
        os._exit(ORPHANED)
    return armed


@contextlib.contextmanager
def while_parent_lives(parent: int | None, sig: int = signal.SIGTERM) -> Iterator[None]:
    """Run the body (one file write) only if the parent ``parent`` lives; None: always.

    ``sig`` (the parent-death signal of :func:`exit_with_parent`) is blocked
    during the body, so the write completes and the helper ends right after
    it if the parent dies meanwhile; a helper whose parent is already gone
    exits (status :data:`ORPHANED`) without running the body.
    """
    if parent is None:
        yield
        return
    block = hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {sig}) if block else None
    try:
        if os.getppid() != parent:
            os._exit(ORPHANED)
        yield
    finally:
        if block:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

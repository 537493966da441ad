"""Read a run folder's ``trajectory.npz`` whole, and check the arrays a command needs.

:func:`read_trajectory` decompresses every array, so a damaged member is found
at once, and checks the shapes a run writes; any problem is one
:class:`TrajectoryFileError` line naming the file and the arrays.
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .run import PER_JOINT, SCALAR, START_SUFFIX

#: What to do about a damaged or incomplete file.
RERUN = "run 'drake-fxt simulate' again to write the run anew"
#: Exceptions that a damaged, truncated or foreign file raises in NumPy's and zipfile's readers.
_DAMAGED = (zipfile.BadZipFile, zlib.error, OSError, ValueError, EOFError, KeyError,
            RuntimeError, NotImplementedError, MemoryError)
#: Array kinds accepted: floats and integers.
_NUMERIC = "fiu"


class TrajectoryFileError(ValueError):
    """A ``trajectory.npz`` that cannot be read or lacks what a command needs (exit code 2)."""


def read_trajectory(path: str | Path, n: int, needs: Sequence[str] = (),
                    command: str = "this command") -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` at ``path``, read and checked.

    Parameters
    ----------
    path : str or Path
        The file (a run folder's ``trajectory.npz``).
    n : int
        The number of controlled joints of the run's model (``Config.n``).
    needs : sequence of str
        The signals the caller reads unconditionally, besides ``t``.
    command : str
        Who needs them, for the message (e.g. ``"verify"``).

    Returns
    -------
    dict of str to numpy.ndarray
        The arrays by name, all in memory.

    Raises
    ------
    TrajectoryFileError
        The file cannot be read or is damaged (with the reader's error), holds
        object arrays, or lacks or misshapes an array (each one named).
    """
    path = Path(path)
    arrays = _load(path)
    problems = trajectory_problems(arrays, n, needs, command)
    if problems:
        raise TrajectoryFileError(f"{path}: {'; '.join(problems)}; {RERUN}")
    return arrays


def _load(path: Path) -> dict[str, np.ndarray]:
    """The arrays of ``path``, each decompressed (and its CRC checked) here."""
    try:
        with open(path, "rb") as f:  # ours to close, also when np.load fails half-way
            loaded = np.load(f, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):
                raise TrajectoryFileError(f"{path}: a single .npy array, not an .npz archive "
                                          f"of named arrays; {RERUN}")
            with loaded as d:
                return {k: np.asarray(d[k]) for k in d.files}
    except (PermissionError, IsADirectoryError, FileNotFoundError) as e:
        raise TrajectoryFileError(f"{path}: cannot be read ({e.strerror})") from None
    except TrajectoryFileError:
        raise
    except _DAMAGED as e:
        detail = " ".join(str(e).split())[:200]
        raise TrajectoryFileError(f"{path}: damaged or not an .npz file that drake-fxt wrote "
                                  f"({type(e).__name__}: {detail}); {RERUN}") from None


def _expected(key: str, rows: int, n: int) -> tuple[int, ...] | None:
    """The shape of array ``key`` (one of ``rows`` samples); None for a name not ours."""
    base = key[:-len(START_SUFFIX)] if key.endswith(START_SUFFIX) else key
    if base in PER_JOINT:
        return (rows, n)
    if base == "t" or base in SCALAR:
        return (rows,)
    return None


def trajectory_problems(arrays: dict[str, np.ndarray], n: int, needs: Sequence[str] = (),
                        command: str = "this command") -> list[str]:
    """What is missing or misshapen in ``arrays`` (see :func:`read_trajectory`); empty if none.

    Each problem is a short phrase that names the arrays, with their shapes and
    the ones expected.
    """
    wanted = ["t", *needs]
    problems = []
    missing = [k for k in wanted if k not in arrays]
    if missing:
        problems.append(f"no array {', '.join(missing)} ({command} needs {', '.join(wanted)})")
    ours = [k for k in arrays if _expected(k, 0, n) is not None]
    not_numbers = [f"{k} ({arrays[k].dtype})" for k in ours
                   if arrays[k].dtype.kind not in _NUMERIC]
    if not_numbers:
        problems.append(f"not numbers: {', '.join(not_numbers)}")
    t_start = "t" + START_SUFFIX
    rows: dict[str, int] = {}  # the samples of each time grid present and 1-D
    for grid in ("t", t_start):
        if grid in arrays and arrays[grid].ndim == 1:
            rows[grid] = len(arrays[grid])
        elif grid in arrays:
            problems.append(f"{grid} has shape {arrays[grid].shape}, expected (N,): one time "
                            f"per sample")
    if rows.get("t") == 0:
        problems.append("t holds no samples")
    if t_start not in arrays and any(k.endswith(START_SUFFIX) for k in ours):
        problems.append(f"{', '.join(k for k in ours if k.endswith(START_SUFFIX))} without "
                        f"{t_start}")
    misshapen = []
    for k in ours:
        grid = t_start if k.endswith(START_SUFFIX) else "t"
        if k != grid and grid in rows and arrays[k].shape != _expected(k, rows[grid], n):
            misshapen.append(f"{k} has shape {arrays[k].shape}, expected "
                             f"{_expected(k, rows[grid], n)}")
    if misshapen:
        sizes = ", ".join(f"{rows[g]} samples of {g}" for g in rows)
        problems.append(f"{', '.join(misshapen)} ({sizes}; {n} joints in the run's model)")
    return problems

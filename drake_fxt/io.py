"""Atomic file writers, the manifest and the folder rule of every command.

Every file is written to a temporary file in the same folder and then renamed
over the target, so a reader never sees half a file and a crash never leaves
one behind.

The folder rule (``simulate``, ``verify``, ``compare``): a folder *holds
results* when it has a ``manifest.json`` written by drake-fxt
(:func:`read_manifest`).  Without ``--out`` a command writes to a new folder
(:func:`new_folder`: ``runs/paper``, ``runs/paper-2``, ...).  An explicit
folder that holds results is refused unless ``force`` is given; then
:func:`clear_results` deletes only what its manifest lists plus the
subfolders that hold a manifest of ours (``verification/``, the per-controller
folders of ``compare``), and never anything else.  A non-empty folder without
a manifest of ours is refused even with ``force`` (:func:`prepare_folder`).
Whatever a command later adds to a folder is added to its manifest
(:func:`register_files`).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import platform
import tempfile
from collections.abc import Callable
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic(path: Path, write: Callable[[io.BufferedWriter], None]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return _atomic(path, lambda f: f.write(data))


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if np.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON atomically (NaN and inf become null)."""
    return write_text(path, json.dumps(_jsonable(obj), indent=2, allow_nan=False) + "\n")


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    """Write a compressed ``.npz`` atomically."""
    def w(f: io.BufferedWriter) -> None:
        np.savez_compressed(f, **arrays)
    return _atomic(path, w)


def write_figure(path: Path, fig: Any, dpi: int = 120) -> Path:
    """Save a matplotlib figure atomically (format from the suffix)."""
    fmt = Path(path).suffix.lstrip(".")
    return _atomic(path, lambda f: fig.savefig(f, format=fmt, dpi=dpi, bbox_inches="tight"))


def sha256_text(text: str) -> str:
    """Hex SHA-256 of a text (used for the config hash)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def versions() -> dict[str, str]:
    """Versions of this package, Drake, NumPy and Python."""
    out = {"python": platform.python_version()}
    for dist in ("drake-fxt", "drake", "numpy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "unknown"
    return out


#: The manifest's marker key and value: a folder with this manifest holds drake-fxt results.
GENERATOR = ("generator", "drake-fxt")
MANIFEST = "manifest.json"
#: Keys of the manifests drake-fxt wrote before :data:`GENERATOR` existed.
_LEGACY_KEYS = frozenset({"status", "config_sha256", "files"})


def write_manifest(out_dir: Path, *, status: str, reason: str | None, config_text: str,
                   files: list[str], content: str = "run",
                   extra: dict[str, Any] | None = None) -> Path:
    """Write ``manifest.json``: marker, status, reason, versions, config hash, files written.

    Parameters
    ----------
    out_dir : Path
        The folder.
    status : str
        ``complete``, ``incomplete`` or ``failed``.
    reason : str or None
        Why the status is not ``complete``.
    config_text : str
        The config as run (its SHA-256 is recorded).
    files : list of str
        The folder's entries written by drake-fxt; a subfolder ends with ``/``.
        ``manifest.json`` is added.
    content : str
        What the folder holds: ``run``, ``verification`` or ``comparison``.
    extra : dict, optional
        More keys.
    """
    if status not in ("complete", "incomplete", "failed"):
        raise ValueError(f"status must be complete, incomplete or failed, got {status!r}")
    man = {
        GENERATOR[0]: GENERATOR[1],
        "content": content,
        "status": status,
        "reason": reason,
        "written_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
        "config_sha256": sha256_text(config_text),
        "files": sorted(set(files) | {MANIFEST}),
    }
    man.update(extra or {})
    return write_json(Path(out_dir) / MANIFEST, man)


def is_our_manifest(man: Any) -> bool:
    """Whether a parsed ``manifest.json`` was written by drake-fxt (this or an older version)."""
    if not isinstance(man, dict) or not isinstance(man.get("files"), list):
        return False
    return man.get(GENERATOR[0]) == GENERATOR[1] or _LEGACY_KEYS <= set(man)


def _read_json(path: Path) -> Any:
    if path.is_symlink() or not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None


#: Keys of ``verification.json``; a report folder of a version without its own
#: manifest is recognised by them, and its ``figures`` list says what it wrote.
_LEGACY_REPORT_KEYS = frozenset({"run", "bounds", "decrease_trajectory", "figures"})


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of ``folder`` if drake-fxt wrote it, else None (absent, unreadable, other).

    A ``verify`` report written before reports had a manifest stands in for
    one: ``verification.json`` lists its figures, so its files are known.
    """
    folder = Path(folder)
    man = _read_json(folder / MANIFEST)
    if man is not None:
        return man if is_our_manifest(man) else None
    rep = _read_json(folder / "verification.json")
    if (isinstance(rep, dict) and _LEGACY_REPORT_KEYS <= set(rep)
            and isinstance(rep["figures"], list)):
        return {"content": "verification", "status": rep["run"].get("status")
                if isinstance(rep["run"], dict) else None,
                "files": ["verification.json", "verification.md", *rep["figures"]]}
    return None


def holds_results(folder: Path) -> bool:
    """Whether ``folder`` holds drake-fxt results: a ``manifest.json`` that drake-fxt wrote."""
    return read_manifest(folder) is not None


class FolderError(Exception):
    """A folder the folder rule does not let a command write into; the message says why."""


def new_folder(base: Path) -> Path:
    """Create and return the first of ``base``, ``base-2``, ``base-3``, ... that does not exist.

    The folder is created with ``exist_ok=False``, so two commands started at
    the same moment never share one.
    """
    base = Path(base)
    base.parent.mkdir(parents=True, exist_ok=True)
    k = 1
    while True:
        path = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir()
        except FileExistsError:
            k += 1
            continue
        return path


def _listed_path(folder: Path, name: Any) -> Path | None:
    """``folder / name`` for a manifest entry that names a direct or deeper child, else None."""
    if not isinstance(name, str) or not name.strip("/"):
        return None
    rel = Path(name.rstrip("/"))
    if rel.is_absolute() or ".." in rel.parts:
        return None
    return folder / rel


def _our_manifest(folder: Path, refusal: str = "") -> dict[str, Any]:
    """The manifest of ``folder`` that drake-fxt wrote, or a :class:`FolderError`.

    Parameters
    ----------
    folder : Path
        The folder whose manifest to read (:func:`read_manifest`).
    refusal : str, optional
        What the error message adds after ``"<folder> holds no drake-fxt
        manifest"``, e.g. ``"; nothing in it is deleted"``.

    Returns
    -------
    dict
        The manifest.

    Raises
    ------
    FolderError
        If ``folder`` holds no manifest of ours.
    """
    man = read_manifest(folder)
    if man is None:
        raise FolderError(f"{folder} holds no drake-fxt manifest{refusal}")
    return man


def clear_results(folder: Path) -> list[Path]:
    """Delete what the manifest of ``folder`` lists and the subfolders that hold our manifest.

    A listed entry that is a folder is cleared only if it holds a manifest of
    ours (and removed if that leaves it empty); files nobody listed stay.  The
    manifest goes last, so an interrupted clear can be repeated.  Returns what
    was deleted.

    Raises
    ------
    FolderError
        If ``folder`` holds no manifest of ours.
    """
    folder = Path(folder)
    man = _our_manifest(folder, "; nothing in it is deleted")
    deleted: list[Path] = []
    children: list[Path] = []
    for name in man["files"]:
        path = _listed_path(folder, name)
        if path is None or path == folder / MANIFEST:
            continue
        if not path.parent.resolve().is_relative_to(folder.resolve()):
            continue  # reached through a symbolic link out of the folder: not ours
        if path.is_symlink() or path.is_file():
            path.unlink()
            deleted.append(path)
        elif path.is_dir():
            children.append(path)
    children += [p for p in sorted(folder.iterdir())
                 if p.is_dir() and not p.is_symlink() and p not in children]
    for child in children:
        if holds_results(child):
            deleted += clear_results(child)
            if not any(child.iterdir()):
                child.rmdir()
                deleted.append(child)
    if (folder / MANIFEST).exists():  # absent in a report of an earlier version
        (folder / MANIFEST).unlink()
        deleted.append(folder / MANIFEST)
    return deleted


def kept_by_clear(folder: Path) -> list[Path]:
    """What :func:`clear_results` would leave in ``folder``: files no manifest of ours lists.

    ``folder`` must hold a manifest of ours.  A subfolder holding our manifest
    is kept (with what it keeps) if anything in it would be kept.
    """
    folder = Path(folder)
    man = _our_manifest(folder)
    listed = {p for p in (_listed_path(folder, n) for n in man["files"]) if p is not None}
    kept: list[Path] = []
    for p in sorted(folder.iterdir()):
        if p.is_dir() and not p.is_symlink() and holds_results(p):
            kept += kept_by_clear(p)
        elif p not in listed or p.is_dir() and not p.is_symlink():
            kept.append(p)
    return kept


def check_folder(folder: Path, *, force: bool = False) -> bool:
    """Whether the folder rule lets a command write into ``folder``; changes nothing.

    Returns whether ``folder`` holds results (which ``force`` will replace).

    Raises
    ------
    FolderError
        If the rule refuses ``folder``; the message says what to do instead.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise FolderError(f"{folder} exists and is not a folder; choose another folder")
    if not folder.exists():
        return False
    if holds_results(folder):
        if not force:
            raise FolderError(
                f"{folder} already holds drake-fxt results (its manifest.json); use --force "
                "to replace them (only the files its manifest lists and drake-fxt's own "
                "subfolders are deleted), or choose another folder")
        return True
    if any(folder.iterdir()):
        raise FolderError(
            f"{folder} is not empty and holds no drake-fxt manifest.json; drake-fxt never "
            "writes into or deletes a folder of other files, even with --force: choose "
            "another folder")
    return False


def prepare_folder(folder: Path, *, force: bool = False) -> Path:
    """Make ``folder`` ready for a command's results under the folder rule; return it.

    A folder that does not exist is created; an empty one is used as it is.
    One that holds results is cleared by :func:`clear_results` if ``force``
    (files of others in it stay, and the new results are written beside them),
    else refused.  A non-empty folder without a manifest of ours is refused
    even with ``force`` (:func:`check_folder`).

    Raises
    ------
    FolderError
        If the rule refuses ``folder``; the message says what to do instead.
    """
    folder = Path(folder)
    if check_folder(folder, force=force):
        clear_results(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def register_files(folder: Path, names: list[str]) -> Path:
    """Add ``names`` (a subfolder ends with ``/``) to the manifest of ``folder``, atomically.

    Raises
    ------
    FolderError
        If ``folder`` holds no manifest of ours.
    """
    folder = Path(folder)
    man = _our_manifest(folder, f" to add {', '.join(names)} to")
    man["files"] = sorted(set(man["files"]) | set(names))
    man[GENERATOR[0]] = GENERATOR[1]
    return write_json(folder / MANIFEST, man)

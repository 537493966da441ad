"""Atomic file writers and the run manifest.

Every file is written to a temporary file in the same folder and then renamed
over the target, so a reader never sees half a file and a crash never leaves
one behind.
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


def write_manifest(out_dir: Path, *, status: str, reason: str | None, config_text: str,
                   files: list[str], extra: dict[str, Any] | None = None) -> Path:
    """Write ``manifest.json``: status, reason, versions, config hash, files written."""
    if status not in ("complete", "incomplete", "failed"):
        raise ValueError(f"status must be complete, incomplete or failed, got {status!r}")
    man = {
        "status": status,
        "reason": reason,
        "written_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": versions(),
        "config_sha256": sha256_text(config_text),
        "files": sorted(set(files) | {"manifest.json"}),
    }
    man.update(extra or {})
    return write_json(Path(out_dir) / "manifest.json", man)

"""The sweep folder: ``spec.yaml``, ``sweep.csv``, ``cases/<case_id>/``, plots, manifests.

A case folder is written beside its place and renamed into it
(:func:`write_case`), so a case is done iff its folder is there and complete
(:func:`read_case`).
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..io import (
    SUBFOLDERS_BY,
    FolderError,
    check_folder,
    new_folder,
    prepare_folder,
    read_manifest,
    refuse_symlink,
    write_json,
    write_manifest,
    write_npz,
    write_text,
)
from ..outputs import kept_files_warning

#: The manifest's ``content`` of a sweep folder.
SWEEP_CONTENT = "sweep"
#: The manifest key holding the spec's identity (:meth:`SweepSpec.identity`).
IDENTITY_KEY = "sweep_identity"
CASES = "cases"
CSV = "sweep.csv"
SPEC_COPY = "spec.yaml"
#: Statuses of a row: a simulation's, or ``pending`` (not run yet).
PENDING = "pending"
#: Flattened metric keys left out of ``sweep.csv``: the simulator settings are config, and
#: the limit warnings are text (``limits_held`` and the per-joint columns say it in numbers).
SKIPPED_METRICS = ("integrator.simulator_config", "limit_warnings")

_TEMP = re.compile(r"\.[0-9a-f]{64}\..*\.tmp")


def _holds_sweep(folder: Path, identity: str) -> bool:
    man = read_manifest(folder)
    return man is not None and man.get(IDENTITY_KEY) == identity


def sweep_folder(out: Path | None, default: Path, identity: str, *, force: bool = False,
                 warn: Callable[[str], None] | None = None) -> tuple[Path, bool]:
    """The folder a sweep writes to, and whether it resumes results already there.

    Without ``out``: the first of ``default``, ``default-2``, ... that holds
    this same sweep (resumed, or extended if ``count`` grew), else a new one
    (:func:`drake_fxt.io.new_folder`).  With ``out``: resumed if it holds this
    sweep; otherwise the folder rule of :func:`drake_fxt.io.prepare_folder`
    (results of another spec are refused unless ``force``, those of another
    command even with it, and so is anything ``force`` would keep in
    ``cases/``).  ``force`` on a folder holding this sweep starts it again; what
    it keeps (what its manifest does not register) is passed to ``warn``, as
    ``simulate --force`` warns.

    Raises
    ------
    FolderError
        If the folder rule refuses ``out``.
    """
    if out is None:
        k = 1
        while True:
            cand = default if k == 1 else default.with_name(f"{default.name}-{k}")
            if not cand.exists():
                break
            if _holds_sweep(cand, identity):
                out = cand
                break
            k += 1
        if out is None:
            return new_folder(default), False
    out = Path(out)
    if _holds_sweep(out, identity) and not force:
        return out, True
    man = read_manifest(out) if out.is_dir() else None
    if man is not None and man.get("content") == SWEEP_CONTENT and not force:
        raise FolderError(f"{out} holds a different sweep spec's results; use --force to "
                          f"replace them (only the files its manifest lists and the "
                          f"subfolders it registered are deleted), or choose another folder")
    rule = {"force": force, "content": SWEEP_CONTENT, "writes": (CASES,)}
    check_folder(out, **rule)  # before the warning of what --force keeps
    if force and warn is not None:
        for text in kept_files_warning(out):
            warn(text)
    return prepare_folder(out, **rule), False


def start_folder(folder: Path, spec_text: str, extra: dict[str, Any] | None = None) -> None:
    """Write ``spec.yaml`` and ``cases/`` with its manifest; remove temporary case folders.

    A folder whose manifest does not register ``cases/`` yet (a new one) first
    gets an ``incomplete`` sweep manifest (with ``extra``) that does.  The
    manifest of ``cases/`` registers every case folder by its ``case_id``
    (:data:`drake_fxt.io.SUBFOLDERS_BY`).  A temporary folder
    (``cases/.<case_id>.*.tmp``) is what a killed sweep left while writing a
    case; the case is run again.

    Raises
    ------
    FolderError
        If ``cases`` is a symbolic link.
    """
    cases = folder / CASES
    refuse_symlink(cases, folder)
    if f"{CASES}/" not in (read_manifest(folder) or {}).get("files", []):
        write_sweep_manifest(folder, status="incomplete", reason="started; the sweep has not "
                             "finished", spec_text=spec_text, files=[], extra=extra or {})
    write_text(folder / SPEC_COPY, spec_text)
    cases.mkdir(exist_ok=True)
    for p in cases.iterdir():
        if p.is_dir() and _TEMP.fullmatch(p.name):
            shutil.rmtree(p)
    if (read_manifest(cases) or {}).get(SUBFOLDERS_BY) != "case_id":
        write_manifest(cases, status="complete", reason=None, config_text=spec_text, files=[],
                       content="sweep cases",
                       extra={"about": "one folder per case, named by its case_id",
                              SUBFOLDERS_BY: "case_id"})


def write_sweep_manifest(folder: Path, *, status: str, reason: str | None, spec_text: str,
                         files: list[str], extra: dict[str, Any],
                         last_resort: bool = False) -> None:
    """The sweep folder's manifest (content ``sweep``), with ``extra`` (identity, counts).

    ``last_resort`` is that of :func:`drake_fxt.io.write_manifest` (after a failed write).
    """
    write_manifest(folder, status=status, reason=reason, config_text=spec_text,
                   files=[SPEC_COPY, CSV, f"{CASES}/", *files], content=SWEEP_CONTENT,
                   extra=extra, last_resort=last_resort)


def case_dir(folder: Path, cid: str) -> Path:
    """``<folder>/cases/<case_id>``."""
    return Path(folder) / CASES / cid


def write_case(folder: Path, cid: str, config_text: str, outcome: dict[str, Any],
               arrays: dict[str, Any] | None, extra: dict[str, Any]) -> None:
    """Write ``cases/<cid>/`` atomically: into a temporary folder, then renamed into place.

    ``outcome`` has ``status``, ``reason`` and ``metrics`` (None if the run
    logged no sample or could not be built); ``arrays`` (or None) goes to
    ``trajectory.npz``.  An existing folder of the case (say one without the
    ``trajectory.npz`` now asked for) is replaced.
    """
    final = case_dir(folder, cid)
    tmp = Path(tempfile.mkdtemp(prefix=f".{cid}.", suffix=".tmp", dir=final.parent))
    try:
        write_text(tmp / "config.yaml", config_text)
        files = ["config.yaml"]
        if outcome["metrics"] is not None:
            write_json(tmp / "metrics.json", outcome["metrics"])
            files.append("metrics.json")
        if arrays is not None:
            write_npz(tmp / "trajectory.npz", arrays)
            files.append("trajectory.npz")
        write_manifest(tmp, status=outcome["status"], reason=outcome["reason"],
                       config_text=config_text, files=files,
                       extra={"case_id": cid, "num_samples": outcome.get("num_samples", 0),
                              **extra})
        if final.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{cid}.", suffix=".old.tmp", dir=final.parent))
            os.rename(final, old / "case")
            os.rename(tmp, final)
            shutil.rmtree(old)
        else:
            os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def read_case(folder: Path, cid: str, trajectories: bool) -> dict[str, Any] | None:
    """The outcome of a finished case (``status``, ``reason``, ``metrics``), or None.

    None when the case must run (again): no folder, no manifest of ours, or
    ``trajectories`` asked for and the run logged samples but its folder has
    no ``trajectory.npz``.
    """
    d = case_dir(folder, cid)
    man = read_manifest(d)
    if man is None or man.get("case_id") != cid:
        return None
    if trajectories and man.get("num_samples", 0) > 0 and not (d / "trajectory.npz").is_file():
        return None
    metrics = None
    if (d / "metrics.json").is_file():
        try:
            metrics = json.loads((d / "metrics.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
    return {"status": man["status"], "reason": man.get("reason"), "metrics": metrics}


# ----------------------------------------------------------------------------
# sweep.csv


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Scalar leaves of nested dicts and lists: ``a.b`` for keys, ``a[i]`` for list entries.

    ``None`` gives no column (an empty cell), so a metric that is absent for one
    case (a window never reached) does not change the columns of the others.
    """
    out: dict[str, Any] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if key not in SKIPPED_METRICS:
                out.update(flatten(v, key))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}[{i}]"))
    elif obj is not None:
        out[prefix] = obj
    return out


def merge_columns(rows: list[dict[str, Any]]) -> list[str]:
    """The union of the rows' keys, each new key placed right after its predecessor in its row."""
    cols: list[str] = []
    for row in rows:
        prev = None
        for key in row:
            if key not in cols:
                cols.insert(cols.index(prev) + 1 if prev is not None else len(cols), key)
            prev = key
    return cols


def csv_table(rows: list[dict[str, Any]], leading: list[str]) -> str:
    """``rows`` as CSV text: the ``leading`` columns first, then every other in merged order."""
    rest = [c for c in merge_columns(rows) if c not in leading]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[*leading, *rest], lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: _cell(v) for k, v in row.items()})
    return buf.getvalue()


def _cell(v: Any) -> Any:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return repr(v)
    return v


def read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of a ``sweep.csv`` (values as text, empty cells as '')."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


__all__ = ["CASES", "CSV", "FolderError", "IDENTITY_KEY", "PENDING", "SPEC_COPY",
           "SWEEP_CONTENT", "case_dir", "csv_table", "flatten", "merge_columns", "read_case",
           "read_csv", "start_folder", "sweep_folder", "write_case", "write_sweep_manifest"]

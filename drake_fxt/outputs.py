"""Write a run folder: trajectory.npz, metrics.json, config.yaml, manifest.json, figures, diagram.

``run_and_write`` writes ``config.yaml`` and an ``incomplete`` manifest before
the simulation starts, so an interrupted or crashed run still leaves a folder
that says what it was and that it did not finish.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .closed_loop import make_closed_loop
from .config import Config, dump_config
from .diagram import GraphvizMissingError, write_diagram
from .figures import write_figures
from .io import write_json, write_manifest, write_npz, write_text
from .metrics import compute_metrics
from .run import RunResult, simulate, split_arrays


def write_run(res: RunResult, out_dir: Path, files: list[str], config_text: str,
              diagram: Any = None) -> tuple[dict[str, Any], list[str]]:
    """Write the result files of ``res``; return the metrics and the warnings."""
    out_dir = Path(out_dir)
    warnings: list[str] = []
    write_npz(out_dir / "trajectory.npz", res.arrays())
    files.append("trajectory.npz")
    metrics = compute_metrics(res)
    write_json(out_dir / "metrics.json", metrics)
    files.append("metrics.json")
    if len(res.t) > 0:
        files.extend(write_figures(res, out_dir))
    else:
        warnings.append("no samples were logged; figures skipped")
    if diagram is not None:
        try:
            write_diagram(diagram, out_dir / "diagram.svg")
            files.append("diagram.svg")
        except GraphvizMissingError as e:
            warnings.append(str(e))
    return metrics, warnings


def run_and_write(config: Config, out_dir: Path, *, progress: bool = False
                  ) -> tuple[RunResult, dict[str, Any]]:
    """Simulate ``config`` and write the whole run folder ``out_dir``.

    Returns the result and the metrics.  The manifest's status is the run's.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    config_text = dump_config(config)
    write_text(out_dir / "config.yaml", config_text)
    files = ["config.yaml"]
    write_manifest(out_dir, status="incomplete", reason="started; the run has not finished",
                   config_text=config_text, files=files)
    loop = make_closed_loop(config)
    try:
        res = simulate(config, progress=progress, loop=loop)
    except KeyboardInterrupt:
        write_manifest(out_dir, status="incomplete",
                       reason="interrupted by the user before the simulation started",
                       config_text=config_text, files=files)
        raise
    except BaseException as e:  # keep the folder honest on any crash, then re-raise
        write_manifest(out_dir, status="failed", reason=f"{type(e).__name__}: {e}",
                       config_text=config_text, files=files)
        raise
    metrics, warnings = write_run(res, out_dir, files, config_text, diagram=loop.diagram)
    write_manifest(out_dir, status=res.status, reason=res.reason, config_text=config_text,
                   files=files, extra={"t_end": res.t_end, "t_final": config.scenario.t_final,
                                       "wall_time_s": res.wall_time, "warnings": warnings})
    return res, metrics


def read_run(run_dir: Path) -> RunResult:
    """Rebuild the :class:`RunResult` of a run folder written by :func:`run_and_write`."""
    import json

    import numpy as np

    from .config import load_config

    run_dir = Path(run_dir)
    for f in ("trajectory.npz", "config.yaml", "manifest.json"):
        if not (run_dir / f).exists():
            raise FileNotFoundError(f"{run_dir}: no {f}; is this a 'drake-fxt simulate' folder?")
    cfg = load_config(run_dir / "config.yaml")
    man = json.loads((run_dir / "manifest.json").read_text())
    with np.load(run_dir / "trajectory.npz") as d:
        arrays = {k: d[k] for k in d.files}
    t, arrays, t_start, start = split_arrays(arrays)
    metrics = {}
    if (run_dir / "metrics.json").exists():
        metrics = json.loads((run_dir / "metrics.json").read_text())
    t_end = float(man.get("t_end", t[-1] if len(t) else 0.0))
    return RunResult(config=cfg, t=t, signals=arrays, status=man["status"],
                     reason=man.get("reason"), t_end=t_end,
                     wall_time=float(man.get("wall_time_s", 0.0)),
                     stats=metrics.get("integrator", {}), t_start=t_start, start=start)

"""Every controller on equal terms: ``compare(config, names, out_dir)``.

Each controller runs on the same arm, saturation, disturbance and desired
trajectory and is judged by the same metrics.  The baselines share one diagram
with the MultibodyPlant and the ``Saturation`` block; the paper's controller and
its ablations run as the config's ``controller.implementation`` (by default the
fused loop, whose arm is the closed form read off that MultibodyPlant and whose
saturation is the same law; ``compiled`` or ``reference`` put them in the shared
diagram).  A
controller that fails (leaves its envelope, diverges, raises) is recorded as
such and the others still run.  Each gets a run folder in the layout of
``drake-fxt simulate``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .config import AblationConfig, Config, ConfigError, dump_config  # noqa: E402
from .io import (  # noqa: E402
    FolderError,
    holds_results,
    kept_by_clear,
    prepare_folder,
    register_files,
    write_figure,
    write_manifest,
    write_text,
)
from .math.envelope import envelope_bounds  # noqa: E402
from .metrics import T_STEADY  # noqa: E402
from .names import ABLATIONS, CONTROLLER_NAMES  # noqa: E402
from .outputs import kept_files_warning, run_and_write  # noqa: E402
from .run import RunResult  # noqa: E402

# ABLATIONS (name -> the switch turned off) and CONTROLLER_NAMES (every name
# ``--controllers`` accepts) live in drake_fxt.names, read by the CLI's parser.

#: The plant mismatch of ``--mismatch``: heavier links and a payload at the tip.
MISMATCH = {"link_mass_scale": [1.1, 1.1], "payload_mass": 0.1}


def variant(config: Config, name: str) -> Config:
    """``config`` with controller ``name`` (a kind or an ablation of the paper's).

    The name decides the controller entirely: ``paper`` is the whole paper
    controller and each ablation switches off exactly one part, whatever
    ``controller.ablation`` says in ``config``; gains and the other blocks are kept.
    """
    if name not in CONTROLLER_NAMES:
        raise ConfigError(f"--controllers: unknown controller {name!r}; valid names are "
                          f"{', '.join(CONTROLLER_NAMES)}")
    c = config.controller
    if name in ABLATIONS:
        ablation = dataclasses.replace(AblationConfig(), **{ABLATIONS[name]: False})
        c = dataclasses.replace(c, kind="paper", ablation=ablation)
    else:
        c = dataclasses.replace(c, kind=name, ablation=AblationConfig())
    return dataclasses.replace(config, controller=c)


def with_mismatch(config: Config) -> Config:
    """``config`` with the plant of :data:`MISMATCH`."""
    pm = dataclasses.replace(config.scenario.plant_mismatch, **MISMATCH)
    return dataclasses.replace(config,
                               scenario=dataclasses.replace(config.scenario, plant_mismatch=pm))


def comparison_row(name: str, res: RunResult, metrics: dict[str, Any]) -> dict[str, Any]:
    """One row of ``comparison.csv`` from a run's result and metrics."""
    t, u = res.t, res.signals["u"]
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    u2 = float(np.trapezoid(np.sum(u * u, axis=1), t)) if len(t) > 1 else 0.0
    tv = float(np.sum(np.abs(np.diff(u, axis=0)))) / span if span > 0 else math.nan
    row = {"controller": name, "status": res.status,
           "envelope_held": metrics["envelope_held"],
           "envelope_first_exit_s": metrics["envelope_first_exit_time"],
           "int_u2_dt": u2, "u_total_variation_per_s": tv, "wall_time_s": res.wall_time,
           "reason": res.reason or ""}
    n = u.shape[1]
    for i in range(n):
        j = i + 1
        mz = metrics["max_abs_z1_window"]
        rz = metrics["rms_z1_window"]
        row[f"max_abs_z1_j{j}"] = mz[i] if mz else None
        row[f"rms_z1_j{j}"] = rz[i] if rz else None
        row[f"settle_0.05_j{j}"] = metrics["settling_time"]["0.05"][i]
        row[f"settle_0.02_j{j}"] = metrics["settling_time"]["0.02"][i]
        row[f"saturated_fraction_j{j}"] = metrics["saturated_fraction"][i]
        row[f"max_abs_v_j{j}"] = metrics["max_abs_v"][i]
    return row


def _failed_row(name: str, err: BaseException) -> dict[str, Any]:
    return {"controller": name, "status": "failed", "envelope_held": False,
            "reason": f"{type(err).__name__}: {err}"}


COLUMNS = ("controller", "status", "max_abs_z1_j1", "max_abs_z1_j2", "rms_z1_j1", "rms_z1_j2",
           "settle_0.05_j1", "settle_0.05_j2", "settle_0.02_j1", "settle_0.02_j2",
           "envelope_held", "envelope_first_exit_s", "saturated_fraction_j1",
           "saturated_fraction_j2", "int_u2_dt", "u_total_variation_per_s", "max_abs_v_j1",
           "max_abs_v_j2", "wall_time_s", "reason")


def _fmt(x: Any) -> str:
    if x is None or x == "":
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.4g}"
    return str(x)


def render_csv(rows: list[dict[str, Any]]) -> str:
    """The rows as CSV with :data:`COLUMNS`."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in COLUMNS})
    return buf.getvalue()


def render_markdown(rows: list[dict[str, Any]], title: str) -> str:
    """The rows as a Markdown table (times in s, torques in N m, errors in rad)."""
    cols = [c for c in COLUMNS if c != "reason"]
    lines = [f"# {title}", "", f"Window of max/RMS |z1|: [{T_STEADY:g}, t_final] s.", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    notes = [f"- {r['controller']}: {r['reason']}" for r in rows if r.get("reason")]
    if notes:
        lines += ["", "Stopped early or failed:", *notes]
    return "\n".join(lines) + "\n"


def _per_joint_overlay(results: dict[str, RunResult], key: str, ylabel: str,
                       path: Path, envelope: bool = False) -> None:
    any_res = next(iter(results.values()))
    n = any_res.signals["q"].shape[1]
    c = any_res.config.controller
    fig, axes = plt.subplots(n, 1, figsize=(9, 3.2 * n), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        for k, (name, res) in enumerate(results.items()):
            ax.plot(res.t, res.signals[key][:, i], color=f"C{k % 10}", lw=0.9, label=name)
        if envelope:
            lo, hi = envelope_bounds(any_res.signals["sigma_joints"][:, i], c.k1[i], c.k2[i])
            ax.plot(any_res.t, hi, "k--", lw=0.8)
            ax.plot(any_res.t, lo, "k--", lw=0.8, label="envelope (16)")
            ax.set_yscale("symlog", linthresh=1e-2)
        ax.set_ylabel(ylabel.format(i + 1))
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel("t (s)")
    try:
        write_figure(path, fig)
    finally:
        plt.close(fig)


def overlay_plots(results: dict[str, RunResult], out_dir: Path) -> list[str]:
    """z1 with the envelope, u, and ||s|| for every controller, one colour each."""
    if not results:
        return []
    _per_joint_overlay(results, "z1", "z1{} (rad)", out_dir / "overlay_z1.png", envelope=True)
    _per_joint_overlay(results, "u", "u{} (N m)", out_dir / "overlay_u.png")
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for k, (name, res) in enumerate(results.items()):
        ax.semilogy(res.t, np.linalg.norm(res.signals["s"], axis=1) + 1e-12,
                    color=f"C{k % 10}", lw=0.8, label=name)
    ax.set_ylabel("||s|| (own surface, or e_dot + 5 e)")
    ax.set_xlabel("t (s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    try:
        write_figure(out_dir / "overlay_s.png", fig)
    finally:
        plt.close(fig)
    return ["overlay_z1.png", "overlay_u.png", "overlay_s.png"]


def compare(config: Config, names: list[str], out_dir: Path, *, title: str = "Comparison",
            progress: bool = False, force: bool = False) -> list[dict[str, Any]]:
    """Run each named controller on ``config`` and write the comparison into ``out_dir``.

    ``out_dir`` follows the folder rule of :func:`drake_fxt.io.prepare_folder`
    (``force`` replaces the results it holds, the per-controller folders
    included).  It gets its own ``manifest.json`` (content ``comparison``)
    listing ``comparison.csv``, ``comparison.md``, the overlays and one run
    folder ``<out_dir>/<controller>/`` per name.

    Raises
    ------
    drake_fxt.io.FolderError
        If the folder rule refuses ``out_dir`` or a controller's folder in it
        (checked before anything runs).
    """
    out_dir = Path(out_dir)
    configs = {name: variant(config, name) for name in names}  # bad names fail first
    if force and holds_results(out_dir):  # refuse before deleting anything
        for name in configs:
            child = out_dir / name
            empty = child.is_dir() and not any(child.iterdir())
            if child.exists() and not empty and (not holds_results(child)
                                                 or kept_by_clear(child)):
                raise FolderError(f"{child} holds files that drake-fxt did not write; compare "
                                  f"writes the run of {name} there: move them or choose "
                                  "another folder")
    kept = kept_files_warning(out_dir) if force else []
    out_dir = prepare_folder(out_dir, force=force)
    config_text = dump_config(config)
    files: list[str] = []
    write_manifest(out_dir, status="incomplete", reason="started; the comparison has not "
                   "finished", config_text=config_text, files=files, content="comparison")
    rows, results = [], {}
    interrupted = False
    for name, cfg in configs.items():
        if progress:
            print(f"compare: {name}", flush=True)
        try:
            res, metrics = run_and_write(cfg, out_dir / name, progress=progress)
        except KeyboardInterrupt:  # keep what has finished, then stop
            rows.append({"controller": name, "status": "incomplete", "envelope_held": False,
                         "reason": "interrupted by the user"})
            interrupted = True
        except Exception as e:  # record the failure; the others still run
            print(f"compare: {name} failed: {type(e).__name__}: {e}", file=sys.stderr)
            rows.append(_failed_row(name, e))
        else:
            if metrics is None:
                rows.append({"controller": name, "status": res.status, "envelope_held": False,
                             "reason": f"{res.reason}; no samples were logged"})
            else:
                results[name] = res
                rows.append(comparison_row(name, res, metrics))
        if (out_dir / name).is_dir():
            files.append(f"{name}/")
            register_files(out_dir, files)
        if interrupted:
            break
    write_text(out_dir / "comparison.csv", render_csv(rows))
    write_text(out_dir / "comparison.md", render_markdown(rows, title))
    files += ["comparison.csv", "comparison.md", *overlay_plots(results, out_dir)]
    failed = [r["controller"] for r in rows if r["status"] == "failed"]
    status, reason = "complete", None
    if interrupted:
        status, reason = "incomplete", "interrupted by the user"
    elif failed:
        status, reason = "failed", f"these controllers raised: {', '.join(failed)}"
    write_manifest(out_dir, status=status, reason=reason, config_text=config_text, files=files,
                   content="comparison",
                   extra={"controllers": {r["controller"]: r["status"] for r in rows},
                          "warnings": kept})
    if interrupted:
        raise KeyboardInterrupt(f"compare interrupted; partial results in {out_dir}")
    return rows

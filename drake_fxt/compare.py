"""Every controller on equal terms: ``compare(config, names, out_dir)``.

Each controller runs on the same arm, saturation, disturbance and desired
trajectory, is judged by the same metrics and gets a run folder in the layout
of ``drake-fxt simulate``; one that fails is recorded and the others still run.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import statistics
import sys
import time
import typing
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .config import Config, ConfigError, OutputConfig, dump_config, with_kind
from .controllers import REGISTRY
from .figures import legend_outside, minmax_decimate, write_in_formats
from .io import (
    FolderWriter,
    WriteError,
    prepare_folder,
    write_text,
)
from .math.envelope import envelope_bounds
from .metrics import T_STEADY
from .outputs import kept_files_warning, run_and_write
from .run import RunResult

#: The plant mismatch of ``--mismatch``: heavier links and a payload at the tip.
MISMATCH = {"link_mass_scale": 1.1, "payload_mass": 0.1}


def mismatch_text(config: Config) -> str:
    """What ``--mismatch`` simulates on ``config``'s model, in words."""
    info = config.arm
    return (f"the child link of each of the {info.n} controlled joints "
            f"({', '.join(info.joint_names)}) x{MISMATCH['link_mass_scale']:g} in mass and "
            f"inertia, and a {MISMATCH['payload_mass']:g} kg point mass at tip frame "
            f"'{info.tip_frame}' of {info.label}; the controllers keep the nominal model")


def left_out(config: Config) -> str | None:
    """Why the controller of ``config`` does not run on its model, or None if it does.

    The controller's own rule (:attr:`Controller.left_out`); rbf_smc's: its
    grid of ``len(rbf_centers) ** (2 n)`` nodes is capped.
    """
    ctrl = REGISTRY.get(config.controller.kind)
    return None if ctrl.left_out is None else ctrl.left_out(config.controller.params, config.n)


def controller_names() -> list[str]:
    """The default ``--controllers``: each built-in kind, then its variants (today's set)."""
    names = []
    for kind in REGISTRY.builtin_kinds():
        names.append(kind)
        names += list(REGISTRY.get(kind).variants)
    return names


def _variant_owner(name: str) -> tuple[str, typing.Any] | None:
    for kind in REGISTRY.kinds():
        ctrl = REGISTRY.get(kind)
        if name in ctrl.variants:
            return kind, ctrl.variants[name]
    return None


def variant(config: Config, name: str) -> Config:
    """``config`` with controller ``name``: a registered kind or a kind's named variant.

    The name decides the controller entirely: a kind runs its config block
    with its variants' switches reset (the paper's ``ablation`` all on), and a
    variant (``paper_no_auxiliary``, ...) is that block with exactly its one
    change; the other blocks are kept.
    """
    owner = _variant_owner(name)
    if owner is None and name not in REGISTRY.kinds():
        valid = [*REGISTRY.kinds(),
                 *(v for k in REGISTRY.kinds() for v in REGISTRY.get(k).variants)]
        raise ConfigError(f"--controllers: unknown controller {name!r}; valid names are "
                          f"{', '.join(valid)}")
    kind = owner[0] if owner else name
    ctrl = REGISTRY.get(kind)
    if kind not in config.controller.blocks:
        config = with_kind(config, kind)  # the kind's defaults, fitted to the model
    c = config.controller
    params = c.blocks[kind]
    if ctrl.reset is not None:
        params = ctrl.reset(params)
    if owner:
        params = owner[1](params)
    if ctrl.left_out is not None and ctrl.left_out(params, config.n) is not None:
        # not run at this n (compare writes the reason): not prepared for it either
        return dataclasses.replace(config, controller=dataclasses.replace(
            c, kind=kind, blocks={**c.blocks, kind: params}))
    return with_kind(config, kind, params)


def with_mismatch(config: Config) -> Config:
    """``config`` with the plant of :data:`MISMATCH`, on any model.

    The child link of every controlled joint is 1.1 times heavier (its inertia
    scaled with it) and a 0.1 kg point mass sits at ``scenario.model.tip_frame``
    (:func:`mismatch_text` says so in words); the controllers keep the nominal model.
    """
    pm = dataclasses.replace(config.scenario.plant_mismatch,
                             link_mass_scale=[MISMATCH["link_mass_scale"]] * config.n,
                             payload_mass=MISMATCH["payload_mass"])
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


def _eta(times: list[float], left: int) -> str:
    """``" (last row 12 s, about 2 min left)"`` from the rows run so far; empty before any."""
    if not times:
        return ""
    eta = statistics.median(times) * left
    when = f"{eta:.0f} s" if eta < 120 else f"{eta / 60:.0f} min"
    return f" (last row {times[-1]:.0f} s, about {when} left)"


def _failed_row(name: str, err: BaseException) -> dict[str, Any]:
    return {"controller": name, "status": "failed", "envelope_held": False,
            "reason": f"{type(err).__name__}: {err}"}


def _per_joint(key: str, n: int) -> list[str]:
    return [f"{key}_j{j}" for j in range(1, n + 1)]


def columns(n: int = 2) -> tuple[str, ...]:
    """The columns of ``comparison.csv`` for ``n`` joints (seconds, radians, newton metres)."""
    return ("controller", "status", *_per_joint("max_abs_z1", n), *_per_joint("rms_z1", n),
            *_per_joint("settle_0.05", n), *_per_joint("settle_0.02", n), "envelope_held",
            "envelope_first_exit_s", *_per_joint("saturated_fraction", n), "int_u2_dt",
            "u_total_variation_per_s", *_per_joint("max_abs_v", n), "wall_time_s", "reason")


#: The columns of ``comparison.csv`` for the shipped 2-joint arm.
COLUMNS = columns(2)


def _joints(rows: list[dict[str, Any]]) -> int:
    """Number of joints the rows describe (2 if no row has per-joint values)."""
    n = max((sum(k.startswith("max_abs_z1_j") for k in r) for r in rows), default=0)
    return n or 2


def _fmt(x: Any) -> str:
    if x is None or x == "":
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.4g}"
    return str(x)


def render_csv(rows: list[dict[str, Any]]) -> str:
    """The rows as CSV with :func:`columns` (machine-friendly snake_case names, SI units)."""
    cols = columns(_joints(rows))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    return buf.getvalue()


def markdown_tables(n: int) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """The tables of ``comparison.md``: title, note, and (row key, header with unit) columns."""
    def joints(key: str, header: str) -> list[tuple[str, str]]:
        return [(f"{key}_j{j}", header.format(j=j)) for j in range(1, n + 1)]

    return [
        ("Tracking", f"Max and RMS over the window [min({T_STEADY:g} s, t_final / 2), "
                     f"t_final]; the envelope "
         "(16) over the whole run.",
         [("status", "status"), *joints("max_abs_z1", "max \\|z1\\| j{j} (rad)"),
          *joints("rms_z1", "RMS z1 j{j} (rad)"), ("envelope_held", "envelope (16) held"),
          ("envelope_first_exit_s", "first left the envelope at (s)")]),
        ("Settling", "The time after which \\|z1\\| stays below the threshold; — if it is "
         "not below it at t_final or the run stopped early.",
         [*joints("settle_0.05", "\\|z1\\| < 0.05 rad j{j} from (s)"),
          *joints("settle_0.02", "\\|z1\\| < 0.02 rad j{j} from (s)")]),
        ("Effort", "Saturated: the fraction of samples with \\|v\\| >= u_max.  "
         "∫‖u‖² dt and the total variation of u are summed over the joints.",
         [*joints("saturated_fraction", "saturated j{j} (fraction of samples)"),
          *joints("max_abs_v", "max \\|v\\| j{j} (N m)"),
          ("int_u2_dt", "∫‖u‖² dt (N² m² s)"),
          ("u_total_variation_per_s", "total variation of u (N m / s)"),
          ("wall_time_s", "wall time (s)")]),
    ]


def render_markdown(rows: list[dict[str, Any]], title: str) -> str:
    """The rows as three Markdown tables, tracking, settling and effort, with units."""
    lines = [f"# {title}", ""]
    for name, note, cols in markdown_tables(_joints(rows)):
        lines += [f"## {name}", "", note, "",
                  "| controller | " + " | ".join(h for _, h in cols) + " |",
                  "|---|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(_fmt(r.get(k)) for k in ("controller", *[k for k, _ in cols]))
                  + " |" for r in rows]
        lines.append("")
    notes = [f"- {r['controller']}: {r['reason']}" for r in rows if r.get("reason")]
    if notes:
        lines += ["Stopped early or failed:", "", *notes, ""]
    return "\n".join(lines)


#: The zoom panels of the overlays show the first ``ZOOM_S`` seconds (or the run's first quarter).
ZOOM_S = 1.0
#: Overlay figure width, the margins around the axes and the height per row (inches).
_OW, _OLEFT, _ORIGHT, _OTOP, _OBOTTOM, _OROW = 11.0, 0.9, 2.5, 0.5, 0.5, 2.8


def _overlay_figure(rows: int, cols: int = 1, widths: tuple[float, ...] = (1.0,)
                    ) -> tuple[Figure, np.ndarray]:
    height = _OTOP + _OBOTTOM + _OROW * rows
    fig = Figure(figsize=(_OW, height))
    fig.subplots_adjust(left=_OLEFT / _OW, right=1 - _ORIGHT / _OW, bottom=_OBOTTOM / height,
                        top=1 - _OTOP / height, hspace=0.3, wspace=0.25)
    axes = fig.subplots(rows, cols, squeeze=False, sharex="col",
                        gridspec_kw={"width_ratios": list(widths)})
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("$t$ (s)")
    return fig, axes


def _zoom_end(results: dict[str, RunResult]) -> float:
    t_end = max(float(r.t[-1]) for r in results.values() if len(r.t))
    return min(ZOOM_S, 0.25 * t_end)


#: Line styles that, with the ten default colours, tell up to 40 controllers apart.
LINE_STYLES = ("-", "--", "-.", ":")


def line_style(k: int) -> dict[str, object]:
    """The style of the k-th controller of an overlay: its own colour and dash.

    The first (the controller ``compare`` names first, the paper's by
    default) is drawn thicker and on top, so no other hides it.
    """
    return {"color": f"C{k % 10}", "ls": LINE_STYLES[(k + k // 10) % len(LINE_STYLES)],
            "lw": 1.5 if k == 0 else 0.9, "zorder": 3 if k == 0 else 2}


def _draw(ax: Axes, t: np.ndarray, y: np.ndarray, k: int, label: str | None = None) -> None:
    ax.plot(*minmax_decimate(t, y), label=label, **line_style(k))


def overlay_z1_figure(results: dict[str, RunResult]) -> Figure:
    """z1 of every controller in the paper's envelope (16), one row per joint (symlog)."""
    any_res = next(iter(results.values()))
    n = any_res.signals["q"].shape[1]
    env = any_res.config.scenario.envelope
    fig, axes = _overlay_figure(n)
    for i, ax in enumerate(axes[:, 0]):
        for k, (name, res) in enumerate(results.items()):
            _draw(ax, res.t, res.signals["z1"][:, i], k, name)
        lo, hi = envelope_bounds(any_res.signals["sigma_joints"][:, i], env.k1[i], env.k2[i])
        ax.plot(*minmax_decimate(any_res.t, hi), "k--", lw=0.8, label="envelope (16)")
        ax.plot(*minmax_decimate(any_res.t, lo), "k--", lw=0.8)
        ax.set_yscale("symlog", linthresh=1e-2)
        ax.set_ylabel(f"$z_{{1,{i + 1}}}$ (rad, symlog)")
    axes[0, 0].set_title("Tracking error of every controller in the prescribed envelope (16)")
    legend_outside(axes[0, 0])
    return fig


def overlay_u_figure(results: dict[str, RunResult]) -> Figure:
    """The applied u of every controller with +-u_max, per joint; right: a zoom on the start."""
    any_res = next(iter(results.values()))
    n = any_res.signals["q"].shape[1]
    u_max = any_res.config.u_max()
    t_zoom = _zoom_end(results)
    fig, axes = _overlay_figure(n, 2, (2.2, 1.0))
    for i in range(n):
        for col, ax in enumerate(axes[i]):
            for k, (name, res) in enumerate(results.items()):
                sel = slice(None) if col == 0 else res.t <= t_zoom
                _draw(ax, res.t[sel], res.signals["u"][sel, i], k, name)
            ax.axhline(u_max[i], color="r", ls="--", lw=1,
                       label=f"$\\pm u_{{\\max}}$ = {u_max[i]:g} N m")
            ax.axhline(-u_max[i], color="r", ls="--", lw=1)
        axes[i, 0].set_ylabel(f"$u_{{{i + 1}}}$ (N m)")
        axes[i, 1].set_xlim(0.0, t_zoom)
    axes[0, 0].set_title("Applied torque of every controller")
    axes[0, 1].set_title(f"zoom: first {t_zoom:g} s")
    legend_outside(axes[0, 1])
    return fig


def overlay_s_figure(results: dict[str, RunResult]) -> Figure | None:
    """||s|| of every controller that has a sliding surface (log scale); None if none has."""
    with_s = {k: r for k, r in results.items() if "s" in r.signals}
    if not with_s:
        return None
    fig, axes = _overlay_figure(1)
    ax = axes[0, 0]
    for k, (name, res) in enumerate(results.items()):
        if name in with_s:
            _draw(ax, res.t, np.linalg.norm(res.signals["s"], axis=1) + 1e-12, k, name)
    ax.set_yscale("log")
    ax.set_ylabel("$\\|s\\|$ (log)")
    without = [k for k in results if k not in with_s]
    ax.set_title("Norm of each controller's own sliding surface: the paper's (29), "
                 "the baselines' $\\dot e + \\Lambda e$"
                 + (f"\n(no surface, not drawn: {', '.join(without)})" if without else ""),
                 fontsize=9)
    legend_outside(ax)
    return fig


def overlay_plots(results: dict[str, RunResult], out_dir: Path,
                  output: OutputConfig | None = None) -> list[str]:
    """Write overlay_z1, overlay_u and overlay_s in ``output``'s formats; return the names."""
    if not results:
        return []
    output = OutputConfig() if output is None else output
    makers = {"overlay_z1.png": overlay_z1_figure, "overlay_u.png": overlay_u_figure,
              "overlay_s.png": overlay_s_figure}
    return [file for name, make in makers.items()
            for file in write_in_formats(lambda m=make: m(results), name, out_dir, output)]


def compare(config: Config, names: list[str], out_dir: Path, *, title: str = "Comparison",
            progress: bool = False, force: bool = False,
            wall_budget: float | None = None) -> list[dict[str, Any]]:
    """Run each named controller on ``config`` and write the comparison into ``out_dir``.

    ``wall_budget`` (s), if given, stops each controller's run after that much
    wall time; its row is then ``incomplete`` with the time reached.

    ``out_dir`` follows the folder rule of :func:`drake_fxt.io.prepare_folder`
    (``force`` replaces the results it holds, the per-controller folders it
    registered included).  It gets its own ``manifest.json`` (content
    ``comparison``) listing ``comparison.csv``, ``comparison.md``, the overlays
    and one run folder ``<out_dir>/<controller>/`` per name, each registered
    before it is created.

    Raises
    ------
    drake_fxt.io.FolderError
        If the folder rule refuses ``out_dir`` or a controller's folder in it
        (checked before anything runs or is deleted).
    drake_fxt.io.WriteError
        If writing fails (a full disk): the comparison stops, and its manifest
        says ``failed`` and what was written.
    """
    out_dir = Path(out_dir)
    configs = {name: variant(config, name) for name in names}  # bad names fail first
    kept = kept_files_warning(out_dir) if force else []
    out_dir = prepare_folder(out_dir, force=force, content="comparison", writes=tuple(configs))
    writer = FolderWriter(out_dir, config_text=dump_config(config), content="comparison")
    started = "started; the comparison has not finished"
    files: list[str] = []
    rows, results = [], {}
    interrupted = False
    try:
        writer.manifest("incomplete", started, files)
        times: list[float] = []
        for k, (name, cfg) in enumerate(configs.items(), start=1):
            row = f"row {k} of {len(configs)}"
            why = left_out(cfg)
            if why is not None:  # a controller that cannot run at this n: a row that says why
                rows.append({"controller": name, "status": "left out", "envelope_held": None,
                             "reason": why})
                if progress:
                    print(f"compare: {row}, {name} left out: {why}", flush=True)
                continue
            if progress:
                print(f"compare: {row}, {name}" + _eta(times, len(configs) - k + 1), flush=True)
            row_start = time.perf_counter()
            files.append(f"{name}/")
            writer.manifest("incomplete", started, files)  # registered before it exists
            try:
                res, metrics = run_and_write(cfg, out_dir / name, progress=progress,
                                             wall_budget=wall_budget)
            except KeyboardInterrupt:  # keep what has finished, then stop
                rows.append({"controller": name, "status": "incomplete",
                             "envelope_held": False, "reason": "interrupted by the user"})
                interrupted = True
            except WriteError:  # the disk, not the controller: the others would fail too
                raise
            except Exception as e:  # record the failure; the others still run
                print(f"compare: {name} failed: {type(e).__name__}: {e}", file=sys.stderr)
                rows.append(_failed_row(name, e))
            else:
                times.append(time.perf_counter() - row_start)
                if metrics is None:
                    rows.append({"controller": name, "status": res.status,
                                 "envelope_held": False,
                                 "reason": f"{res.reason}; no samples were logged"})
                else:
                    results[name] = res
                    rows.append(comparison_row(name, res, metrics))
                # simulate returns what ran until Ctrl-C: keep it, then stop like the except
                interrupted = res.interrupted
            if not (out_dir / name).is_dir():
                files.remove(f"{name}/")
            if interrupted:
                break
        write_text(out_dir / "comparison.csv", render_csv(rows))
        write_text(out_dir / "comparison.md", render_markdown(rows, title))
        files += ["comparison.csv", "comparison.md",
                  *overlay_plots(results, out_dir, config.output)]
        failed = [r["controller"] for r in rows if r["status"] == "failed"]
        status, reason = "complete", None
        if interrupted:
            status, reason = "incomplete", "interrupted by the user"
        elif failed:
            status, reason = "failed", f"these controllers raised: {', '.join(failed)}"
        writer.manifest(status, reason, files,
                        {"controllers": {r["controller"]: r["status"] for r in rows},
                         "warnings": kept})
    except (OSError, WriteError) as e:
        raise writer.failure(e) from e
    if interrupted:
        raise KeyboardInterrupt(f"compare interrupted; partial results in {out_dir}")
    return rows

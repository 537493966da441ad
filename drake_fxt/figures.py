"""The paper's figures (Figs. 1-12) of a run, each only for a controller that has its signal.

:func:`figure_plan` decides which figures a run gets and :func:`write_figures`
writes them; :class:`FigureWorkers` draw them in forked processes.  Importing
this module imports no matplotlib, and it never uses ``pyplot``.
"""

from __future__ import annotations

import io
import multiprocessing
import os
import signal
import threading
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .controllers import REGISTRY
from .diagram import controller_label
from .io import write_bytes
from .lifeline import exit_with_parent, while_parent_lives
from .math.envelope import envelope_bounds
from .run import DENSE_START, RunResult, split_arrays

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .config import Config

#: Buckets of :func:`minmax_decimate`: more than the pixel columns of an axes.
DECIMATE_BUCKETS = 1000
#: Resolution of the PNG files (dots per inch).
DPI = 120
#: Figure width and the margins around the axes (inches); the legend goes in
#: the right margin.
WIDTH, LEFT, RIGHT_LEGEND, RIGHT_PLAIN, TOP, BOTTOM, ROW = 8.0, 0.85, 1.95, 0.3, 0.45, 0.5, 2.7
#: Where an inset may go (axes fractions ``[x0, y0, width, height]``), in order
#: of preference; :func:`free_box` takes the first that covers no data.
INSET_BOXES = tuple((x0, y0, 0.44, h) for h in (0.4, 0.3) for x0 in (0.52, 0.28, 0.06)
                    for y0 in (0.9 - h, 0.12))
#: Title height (axes fraction): fixed, since placing it automatically above the
#: axes' decorations costs a quarter of the drawing time and there are none above.
TITLE_Y = 1.0
#: zlib level of the PNG files: 1 writes them 0.1 s faster than the default 6
#: for the 12 figures, for 14 % more bytes.
PNG_COMPRESS_LEVEL = 1
#: Room (axes fraction) left of, below and above an inset box for its tick
#: labels and title.
INSET_PAD = (0.07, 0.1, 0.08)


def minmax_decimate(x: np.ndarray, y: np.ndarray, buckets: int = DECIMATE_BUCKETS
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Thin ``(x, y)`` to at most five samples per bucket, keeping every extreme.

    The samples are split into ``buckets`` runs of (nearly) equal length; of
    each run the first, the last, the smallest and the largest sample are
    kept, and the first NaN (so a gap stays a gap).  Within every bucket the
    kept samples therefore have the same minimum and maximum as the original,
    and a line drawn through them covers the same pixels when a bucket is no
    wider than a pixel column.  Series of at most ``5 * buckets`` samples are
    returned unchanged.

    Parameters
    ----------
    x, y : ndarray, shape (N,)
        The samples, in order.
    buckets : int
        Number of runs of samples (>= 1).

    Returns
    -------
    x, y : ndarray
        The kept samples, in their original order.
    """
    if buckets < 1:
        raise ValueError(f"buckets must be >= 1, got {buckets}")
    x, y = np.asarray(x), np.asarray(y, float)
    n = len(y)
    if len(x) != n:
        raise ValueError(f"x and y must have the same length, got {len(x)} and {n}")
    if n <= 5 * buckets:
        return x, y
    edges = np.linspace(0, n, buckets + 1).astype(int)
    first, stop = edges[:-1], edges[1:]
    cols = first[:, None] + np.arange(int(np.max(stop - first)))[None, :]
    valid = cols < stop[:, None]
    vals = y[np.minimum(cols, n - 1)]
    nan = np.isnan(vals) & valid
    ok = valid & ~nan
    lo = first + np.argmin(np.where(ok, vals, np.inf), axis=1)
    hi = first + np.argmax(np.where(ok, vals, -np.inf), axis=1)
    gap = np.where(nan.any(axis=1), first + np.argmax(nan, axis=1), first)
    keep = np.sort(np.stack([first, lo, hi, gap, stop - 1], axis=1), axis=1).ravel()
    keep = keep[np.concatenate([[True], np.diff(keep) > 0])]
    return x[keep], y[keep]


def _line(ax: Axes, x: np.ndarray, y: np.ndarray, *args, **kwargs) -> None:
    """``ax.plot`` of the series decimated to :data:`DECIMATE_BUCKETS` buckets."""
    ax.plot(*minmax_decimate(x, y, DECIMATE_BUCKETS), *args, **kwargs)


def _is_paper(res: RunResult) -> bool:
    """Whether the controller implements the paper's law (its figures cite the equations)."""
    return REGISTRY.get(res.config.controller.kind).law is not None


def _eq(res: RunResult, text: str) -> str:
    """`` (text)`` for the paper controller's figures, '' for the others."""
    return f" ({text})" if _is_paper(res) else ""


def _title(res: RunResult, text: str) -> str:
    who = controller_label(res.config)
    return f"{text}\n[{who}]" if who else text


def _figure(res: RunResult, title: str, ylabels: Sequence[str], legend: bool = True
            ) -> tuple[Figure, list[Axes]]:
    """A figure with one axes per y label, stacked, sharing t; fixed margins (inches)."""
    rows = len(ylabels)
    top = TOP + (0.2 if controller_label(res.config) else 0.0)
    right = RIGHT_LEGEND if legend else RIGHT_PLAIN
    height = top + BOTTOM + ROW * rows
    from matplotlib.figure import Figure  # lazy: matplotlib only when drawing

    fig = Figure(figsize=(WIDTH, height))
    fig.subplots_adjust(left=LEFT / WIDTH, right=1 - right / WIDTH, bottom=BOTTOM / height,
                        top=1 - top / height, hspace=0.25)
    axes = list(fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0])
    axes[0].set_title(_title(res, title), fontsize=10, y=TITLE_Y)
    for ax, label in zip(axes, ylabels, strict=True):
        ax.grid(True, alpha=0.3)
        ax.set_ylabel(label)
    axes[-1].set_xlabel("$t$ (s)")
    return fig, axes


def legend_outside(ax: Axes, right_of: Axes | None = None) -> None:
    """The legend of ``ax`` right of ``ax`` (or of ``right_of``), where it hides no data."""
    anchor = ax if right_of is None else right_of
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), bbox_transform=anchor.transAxes,
              borderaxespad=0.0, fontsize=8)


#: Label of the zoom axes (an inset, or a panel beside the axes), to find them.
ZOOM_LABEL = "zoom"
#: Share of the axes' width a zoom panel beside them takes when no inset fits.
SIDE_ZOOM = 0.3


def free_box(ax: Axes, points: Sequence[tuple[np.ndarray, np.ndarray]],
             boxes: Sequence[Sequence[float]] = INSET_BOXES) -> tuple[float, ...] | None:
    """The first of ``boxes`` (axes fractions) that covers none of ``points``, or None.

    ``points`` are the (x, y) data of the lines drawn in ``ax``; a box also
    keeps :data:`INSET_PAD` clear for its tick labels and title.
    """
    ax.get_xlim(), ax.get_ylim()  # apply the pending autoscale before reading the limits
    to_axes = ax.transScale + ax.transLimits
    xy = np.concatenate([to_axes.transform(np.column_stack([np.asarray(x, float),
                                                            np.asarray(y, float)]))
                         for x, y in points])
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    for x0, y0, w, h in boxes:
        inside = ((xy[:, 0] >= x0 - INSET_PAD[0]) & (xy[:, 0] <= x0 + w)
                  & (xy[:, 1] >= y0 - INSET_PAD[1]) & (xy[:, 1] <= y0 + h + INSET_PAD[2]))
        if not inside.any():
            return tuple(float(v) for v in (x0, y0, w, h))
    return None


def zoom_axes(ax: Axes, points: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[Axes, bool]:
    """Axes for a zoom of ``ax`` that hide none of its ``points``; and whether it is an inset.

    An inset where :func:`free_box` finds room; else ``ax`` is narrowed and the
    zoom is a panel beside it (:data:`SIDE_ZOOM` of the width).  Either is
    labelled :data:`ZOOM_LABEL`.
    """
    box = free_box(ax, points)
    if box is not None:
        zoom = ax.inset_axes(box)
    else:
        pos = ax.get_position()
        gap = 0.08 * pos.width
        ax.set_position([pos.x0, pos.y0, pos.width * (1 - SIDE_ZOOM) - gap, pos.height])
        zoom = ax.figure.add_axes([pos.x0 + pos.width * (1 - SIDE_ZOOM), pos.y0,
                                   pos.width * SIDE_ZOOM, pos.height * 0.9])
    zoom.set_label(ZOOM_LABEL)
    zoom.tick_params(labelsize=7)
    zoom.grid(True, alpha=0.3)
    return zoom, box is not None


def _start_window(res: RunResult, key: str) -> tuple[np.ndarray, np.ndarray, str]:
    """Times and values of ``key`` over the run's start, and where they come from.

    The densely sampled start (every integrator step) when the run has it,
    else the logged samples of the first :data:`~drake_fxt.run.DENSE_START` s.
    """
    if len(res.t_start) > 1 and key in res.start:
        return res.t_start, res.start[key], "every integrator step"
    sel = res.t <= min(DENSE_START, float(res.t[-1]))
    return res.t[sel], res.signals[key][sel], "logged samples"


def transient_zoom(ax: Axes, res: RunResult, key: str, columns: Sequence[int | None],
                   styles: Sequence[str], drawn: Sequence[tuple[np.ndarray, np.ndarray]]
                   ) -> tuple[Axes, bool]:
    """A zoom of ``ax`` (:func:`zoom_axes`) on signal ``key`` over the run's start, in ms.

    ``columns`` are the columns to draw (None for a scalar signal), with
    ``styles``; ``drawn`` is the data of ``ax``.
    """
    t0, y0, source = _start_window(res, key)
    zoom, inset = zoom_axes(ax, drawn)
    for col, style in zip(columns, styles, strict=True):
        _line(zoom, t0 * 1e3, y0 if col is None else y0[:, col], style, lw=1)
    zoom.set_title(f"first {t0[-1] * 1e3:.3g} ms ({source})", fontsize=7, y=TITLE_Y)
    zoom.set_xlabel("$t$ (ms)", fontsize=7, labelpad=1)
    return zoom, inset


def plot_tracking(res: RunResult, i: int) -> Figure:
    """Figs. 1-2: q_i against q_d,i."""
    j = i + 1
    fig, (ax,) = _figure(res, f"Trajectory tracking of $q_{{{j}}}$", [f"$q_{{{j}}}$ (rad)"])
    _line(ax, res.t, res.signals["q_des"][:, i], "k--", label=f"$q_{{d,{j}}}$ (desired)")
    _line(ax, res.t, res.signals["q"][:, i], "C0", label=f"$q_{{{j}}}$")
    legend_outside(ax)
    return fig


def plot_error_envelope(res: RunResult, i: int) -> Figure:
    """Figs. 3-4: z1_i inside its prescribed envelope (16), with a zoom on the steady part."""
    j = i + 1
    env = res.config.scenario.envelope
    t, z = res.t, res.signals["z1"][:, i]
    lo, hi = envelope_bounds(res.signals["sigma_joints"][:, i], env.k1[i], env.k2[i])
    where = "its prescribed envelope (16)" if _is_paper(res) else "the paper's prescribed envelope"
    fig, (ax,) = _figure(res, f"Tracking error $z_{{1,{j}}}$ and {where}",
                         [f"$z_{{1,{j}}}$ (rad)"])
    _line(ax, t, z, "C0", label=f"$z_{{1,{j}}}$")
    _line(ax, t, hi, "r--", lw=1, label=f"$k_{{2,{j}}}\\,\\sigma_{{{j}}}$")
    _line(ax, t, lo, "r-.", lw=1, label=f"$-k_{{1,{j}}}\\,\\sigma_{{{j}}}$")
    late = t >= 0.25 * t[-1]
    right_of = None
    if late.sum() > 1:  # zoom on the steady part, where the envelope is narrow
        zoom, inset = zoom_axes(ax, [(t, z), (t, hi), (t, lo)])
        _line(zoom, t[late], z[late], "C0")
        _line(zoom, t[late], hi[late], "r--", lw=1)
        _line(zoom, t[late], lo[late], "r-.", lw=1)
        _zoom_to_data(zoom, z[late], lo[late], hi[late])
        zoom.set_title(f"$t \\geq$ {t[late][0]:.3g} s", fontsize=7, y=TITLE_Y)
        right_of = None if inset else zoom
    legend_outside(ax, right_of)
    return fig


#: Below this share of the zoom's height, the data would be a flat line beside the
#: envelope: the zoom is then scaled to the data and the envelope becomes a note.
ZOOM_DATA_SHARE = 0.2


def _zoom_to_data(zoom: Axes, z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """Scale the zoom to z1 when the envelope would flatten it; name the envelope's edge."""
    fin = z[np.isfinite(z)]
    if fin.size < 2:
        return
    d_lo, d_hi = float(fin.min()), float(fin.max())
    e_lo, e_hi = float(np.nanmin(lo)), float(np.nanmax(hi))
    if (d_hi - d_lo) >= ZOOM_DATA_SHARE * (max(e_hi, d_hi) - min(e_lo, d_lo)):
        return  # the envelope and the data share the zoom well
    pad = 0.15 * max(d_hi - d_lo, 1e-12)
    zoom.set_ylim(d_lo - pad, d_hi + pad)
    zoom.text(0.98, 0.95, f"envelope {lo[-1]:.3g} .. {hi[-1]:.3g} rad: off the scale",
              transform=zoom.transAxes, ha="right", va="top", fontsize=6, color="r")


def plot_transformed_error(res: RunResult, i: int) -> Figure:
    """Figs. 5-6: the paper controller's transformed error S1_i (20) (z1_i when ablated)."""
    j = i + 1
    if not np.array_equal(res.signals["S1"], res.signals["z1"]):
        title, ylabel = f"Transformed error $S_{{1,{j}}}$ (20)", f"$S_{{1,{j}}}$"
    else:
        title = f"$S_{{1,{j}}} = z_{{1,{j}}}$ (the transform (20) is switched off)"
        ylabel = f"$S_{{1,{j}}}$ (rad)"
    fig, (ax,) = _figure(res, title, [ylabel], legend=False)
    _line(ax, res.t, res.signals["S1"][:, i], "C0")
    return fig


def _surface_title(res: RunResult, j: int) -> str:
    c = res.config.controller
    ctrl = REGISTRY.get(c.kind)
    if ctrl.surface_label is None:
        return f"Sliding surface $s_{{{j}}}$ of {c.kind}"
    return ctrl.surface_label(c.params, j)


def plot_surface(res: RunResult, i: int) -> Figure:
    """Figs. 7-8: the sliding surface s_i, with an inset on its fast start."""
    j = i + 1
    fig, (ax,) = _figure(res, _surface_title(res, j), [f"$s_{{{j}}}$"], legend=False)
    s = res.signals["s"][:, i]
    _line(ax, res.t, s, "C0")
    transient_zoom(ax, res, "s", [i], ["C0"], [(res.t, s)])
    return fig


def symlog_ticks(lim: float, vmax: float) -> list[float]:
    """Ticks of a symlog axis with threshold ``lim``: 0, +-lim and +-lim 10^k up to ``vmax``.

    Every tick beyond the threshold is ten times the one before, so the ticks
    are evenly spaced on the log part (the first decade starts at ``lim``).
    """
    decades = []
    k = 1
    while not decades or decades[-1] < vmax:
        decades.append(lim * 10.0 ** k)
        k += 1
    return sorted([-d for d in decades] + [-lim, 0.0, lim] + decades)


def _symlog_ticks(ax: Axes, lim: float, vmax: float) -> None:
    """:func:`symlog_ticks` on ``ax``."""
    ticks = symlog_ticks(lim, vmax)
    ax.set_yticks(ticks)
    ax.set_yticklabels([f"{x:g}" for x in ticks])


def plot_input(res: RunResult, i: int) -> Figure:
    """Figs. 9-10: applied u_i and commanded v_i, with the limit +-u_max drawn."""
    j = i + 1
    lim = float(res.config.u_max()[i])
    fig, (ax_u, ax_v) = _figure(res, f"Control input of joint {j}",
                                [f"$u_{{{j}}}$ (N m)", f"$v_{{{j}}}$ (N m, symlog)"])
    _line(ax_u, res.t, res.signals["u"][:, i], "C0",
          label=f"$u_{{{j}}}$ applied" + _eq(res, "2"))
    v = res.signals["v"][:, i]
    _line(ax_v, res.t, v, "C1", label=f"$v_{{{j}}}$ commanded" + _eq(res, "41"))
    for ax in (ax_u, ax_v):
        ax.axhline(lim, color="r", ls="--", lw=1, label=f"$\\pm u_{{\\max}}$ = {lim:g} N m")
        ax.axhline(-lim, color="r", ls="--", lw=1)
        legend_outside(ax)
    ax_v.set_yscale("symlog", linthresh=lim)
    finite = np.abs(v[np.isfinite(v)])
    _symlog_ticks(ax_v, lim, float(max(finite.max(initial=lim), lim)))
    return fig


def plot_hbar(res: RunResult) -> Figure:
    """Fig. 11: the auxiliary state hbar (24), with an inset on its fast start."""
    hb = res.signals["hbar"]
    fig, (ax,) = _figure(res, "Auxiliary dynamic system state $\\hbar$ (24)", ["$\\hbar$"])
    cols = list(range(hb.shape[1]))
    for k in cols:
        _line(ax, res.t, hb[:, k], f"C{k}", label=f"$\\hbar_{{{k + 1}}}$")
    zoom, inset = transient_zoom(ax, res, "hbar", cols, [f"C{k}" for k in cols],
                                 [(res.t, hb[:, k]) for k in cols])
    legend_outside(ax, None if inset else zoom)
    return fig


def plot_theta_hat(res: RunResult) -> Figure:
    """Fig. 12: the estimate theta_hat of ||W*||_F^2 / kN (42), with an inset on its start.

    For the full-weight RBF baseline: ||W||_F^2 / kN read off its weights.
    """
    th = res.signals["theta_hat"]
    if _is_paper(res):
        title = "Estimate $\\hat\\theta$ of $\\|W^*\\|_F^2 / k_N$ (42)"
        ylabel = "$\\hat\\theta$"
    else:
        title = "Weights of the RBF network, $\\|\\hat W\\|_F^2 / k_N$ (the paper's $\\theta$)"
        ylabel = "$\\|\\hat W\\|_F^2 / k_N$"
    fig, (ax,) = _figure(res, title, [ylabel], legend=False)
    _line(ax, res.t, th, "C0")
    transient_zoom(ax, res, "theta_hat", [None], ["C0"], [(res.t, th)])
    return fig


#: Per joint: file stem, maker and the signal it needs (None: every controller has it).
_PER_JOINT = (("q", plot_tracking, None), ("z1_", plot_error_envelope, None),
              ("S1_", plot_transformed_error, "S1"), ("s", plot_surface, "s"),
              ("u", plot_input, None))
#: Whole-run figures: file stem, maker and the signal it needs.
_WHOLE = (("hbar", plot_hbar, "hbar"), ("theta_hat", plot_theta_hat, "theta_hat"))


def figure_plan(res: RunResult) -> list[tuple[str, Callable[[RunResult], Figure]]]:
    """File names and makers of the paper's figures that apply to ``res``.

    The numbering is the paper's (12 figures for n = 2 joints); a figure
    whose signal the run lacks is left out and the others keep their numbers.
    """
    n = res.signals["q"].shape[1]
    plan: list[tuple[str, Callable[[RunResult], Figure] | None]] = []
    for stem, func, needs in _PER_JOINT:
        for i in range(n):
            make = None if needs and needs not in res.signals else (
                lambda r, f=func, i=i: f(r, i))
            plan.append((f"{stem}{i + 1}", make))
    for stem, func, needs in _WHOLE:
        plan.append((stem, func if needs in res.signals else None))
    return [(f"fig{k + 1:02d}_{name}.png", make) for k, (name, make) in enumerate(plan)
            if make is not None]


def render_png(fig: Figure, dpi: float = DPI) -> bytes:
    """The PNG bytes of ``fig`` at ``dpi`` (fixed margins, no tight bounding box)."""
    return render(fig, "png", dpi)


def render(fig: Figure, fmt: str, dpi: float = DPI) -> bytes:
    """``fig`` as ``fmt`` (png, pdf or svg) bytes; ``dpi`` sets a PNG's pixels.

    The vector formats carry no timestamp, so a figure drawn twice gives the
    same bytes.
    """
    import matplotlib  # lazy: matplotlib only when drawing

    buf = io.BytesIO()
    kw: dict = ({"pil_kwargs": {"compress_level": PNG_COMPRESS_LEVEL}} if fmt == "png" else
                {"metadata": {"CreationDate": None} if fmt == "pdf" else {"Date": None}})
    with matplotlib.rc_context({"svg.hashsalt": "drake-fxt"}):  # the SVG's ids, fixed
        fig.savefig(buf, format=fmt, dpi=dpi, **kw)
    return buf.getvalue()


def figure_files(name: str, output: object) -> list[str]:
    """The files of the figure ``name`` (``figNN_x.png``) in every ``output.figure_formats``.

    Empty when ``output.figure_formats`` is: then no figure is written.
    """
    stem = name.rsplit(".", 1)[0]
    return [f"{stem}.{fmt}" for fmt in output.figure_formats]


def write_in_formats(make: Callable[[], Figure | None], name: str, out_dir: Path,
                     output: object, parent: int | None = None) -> list[str]:
    """Draw ``make()`` and write it as ``name`` in every ``output.figure_formats``.

    The files written, named by :func:`figure_files`.  A figure with a layout
    engine is laid out once, at the first format's draw.  With no formats, or when
    ``make`` returns None, nothing is drawn and nothing written.  In a helper
    process, ``parent`` is its parent's pid: each file is written only while the
    parent lives (:func:`~drake_fxt.lifeline.while_parent_lives`).
    """
    files = figure_files(name, output)
    fig = make() if files else None
    if fig is None:
        return []
    for k, file in enumerate(files):
        data = render(fig, file.rsplit(".", 1)[1], output.dpi)
        if k == 0:  # a layout engine ran at this draw: its positions serve the other formats
            fig.set_layout_engine("none")
        with while_parent_lives(parent):
            write_bytes(Path(out_dir) / file, data)
    return files


def _write_all(res: RunResult, out_dir: Path, names: Sequence[str],
               parent: int | None = None) -> list[str]:
    """Draw and write the figures ``names`` of ``res`` here; return the file names.

    ``parent`` as in :func:`write_in_formats`.
    """
    makers = dict(figure_plan(res))
    return [file for name in names
            for file in write_in_formats(lambda m=makers[name]: m(res), name, out_dir,
                                         res.config.output, parent)]


def _warm_up() -> None:
    """Import matplotlib and draw once: loads the fonts, the mathtext parser and Agg."""
    from matplotlib.figure import Figure  # lazy: matplotlib only when drawing

    fig = Figure(figsize=(1, 1))
    fig.subplots().set_title("$\\hat\\theta_{1}$")
    render_png(fig)


def _draw_share(res: RunResult, out_dir: Path, names: Sequence[str], parent: int
                ) -> str | None:
    """Draw ``names`` in a helper whose parent is ``parent``; None, or the failure's traceback."""
    try:
        _write_all(res, out_dir, names, parent)
    except Exception:
        return traceback.format_exc()
    return None


def _serve(conn: Any, parent_conn: Any, parent: int, config: Config, workers: int) -> None:
    """The figure server: warm up, then draw each run sent over ``conn`` with ``workers`` processes.

    A job is ``(arrays, meta, out_dir, names)``; the server forks ``workers - 1``
    copies of itself (matplotlib already loaded), each draws its share, and the
    reply is ``("ok", names)`` or ``("error", traceback)``.  ``None``, or the end
    of the pipe, ends it.  Ctrl-C is left to the parent; SIGTERM ends the server
    at once.  It and its copies end when their parent does (the parent's pid
    ``parent``; :mod:`drake_fxt.lifeline`) and write no figure after that;
    ``parent_conn``, the parent's end of the pipe, is closed here, so the
    parent's death also ends the pipe.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent_conn.close()
    exit_with_parent(parent)
    server = os.getpid()
    try:
        _warm_up()
    except Exception:  # noqa: S110 - only a head start: drawing the figures reports any error
        pass
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        arrays, meta, out_dir, names = job
        t, signals, t_start, start = split_arrays(arrays)
        res = RunResult(config=config, t=t, signals=signals, t_start=t_start, start=start,
                        **meta)
        shares = [names[k::workers] for k in range(workers)]
        children = []
        for share in shares[1:]:
            if not share:
                continue
            r, w = os.pipe()
            pid = os.fork()
            if pid == 0:  # the copy draws its share and reports a failure through the pipe
                exit_with_parent(server)
                os.close(r)
                conn.close()
                err = _draw_share(res, out_dir, share, server)
                if err:
                    os.write(w, err.encode())
                os._exit(1 if err else 0)
            os.close(w)
            children.append((pid, r))
        errors = [_draw_share(res, out_dir, shares[0], parent)]
        for pid, r in children:
            with os.fdopen(r, "rb") as f:
                text = f.read().decode()
            _, status = os.waitpid(pid, 0)
            errors.append(text or (f"a figure process ended with status {status}"
                                   if status else None))
        errors = [e for e in errors if e]
        conn.send(("error", errors[0]) if errors else
                  ("ok", [f for n in names for f in figure_files(n, config.output)]))


def _fork_is_safe() -> bool:
    """Fork only where it exists and no other thread runs (a forked thread could deadlock)."""
    return ("fork" in multiprocessing.get_all_start_methods()
            and threading.active_count() == 1)


class PendingFigures:
    """Figures being drawn by :class:`FigureWorkers`; :meth:`result` waits for them."""

    def __init__(self, workers: FigureWorkers | None, res: RunResult, out_dir: Path) -> None:
        self._workers, self._res, self._out_dir = workers, res, out_dir

    def result(self) -> list[str]:
        """The file names, in :func:`figure_plan` order, once every figure is written.

        A figure's own error is raised (as a RuntimeError with the worker's
        traceback); if the worker process is gone, the figures are drawn here.
        """
        if self._workers is not None:
            try:
                kind, value = self._workers._conn.recv()
            except (EOFError, OSError):
                pass
            else:
                if kind == "error":
                    raise RuntimeError(f"drawing the figures failed:\n{value}")
                return value
        return _write_all(self._res, self._out_dir, [n for n, _ in figure_plan(self._res)])


class FigureWorkers:
    """A process that draws a run's figures in parallel, started before the run.

    Forked when created (it inherits the loaded modules and the config, so
    nothing unpicklable is sent), it imports matplotlib and draws a throwaway
    figure while the simulation runs on the other core: one process, so the
    run has the most of the machine.  :meth:`submit` sends it the finished
    run; it forks ``workers - 1`` copies of itself, warm already, and each
    draws a share of the figures.  It ignores Ctrl-C; :meth:`close` ends it.

    Parameters
    ----------
    config : Config
        The config of the run whose figures it will draw.
    workers : int
        Number of processes that draw (>= 2).
    """

    def __init__(self, config: Config, workers: int = 2) -> None:
        if workers < 2:
            raise ValueError(f"workers must be >= 2 for worker processes, got {workers}")
        self.config = config
        self.workers = workers
        ctx = multiprocessing.get_context("fork")
        self._conn, theirs = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(theirs, self._conn, os.getpid(), config,
                                                      workers),
                                 daemon=True, name="drake-fxt-figures")
        self._proc.start()
        theirs.close()

    @classmethod
    def start(cls, config: Config, workers: int | None = None) -> FigureWorkers | None:
        """Workers for ``config``; None where they would not help or fork is unsafe.

        ``workers`` defaults to one per CPU, at most 2; with fewer than 2 the
        figures are drawn in the calling process.
        """
        workers = min(2, os.cpu_count() or 1) if workers is None else workers
        if workers < 2 or not config.output.figure_formats or not _fork_is_safe():
            return None
        try:
            return cls(config, workers)
        except OSError:  # no process could be forked: draw in the calling process
            return None

    def submit(self, res: RunResult, out_dir: Path) -> PendingFigures:
        """Start drawing every figure of ``res`` into ``out_dir``; one run at a time."""
        if res.config is not self.config:
            raise ValueError("FigureWorkers.submit: the run is not of the config the workers "
                             "were started with")
        names = [n for n, _ in figure_plan(res)]
        meta = {"status": res.status, "reason": res.reason, "t_end": res.t_end,
                "wall_time": res.wall_time}
        try:
            self._conn.send((res.arrays(), meta, Path(out_dir), names))
        except OSError:  # the worker is gone (e.g. SIGTERM to the process group)
            return PendingFigures(None, res, Path(out_dir))
        return PendingFigures(self, res, Path(out_dir))

    def close(self, terminate: bool = False) -> None:
        """End the worker; ``terminate`` kills it without waiting for its figures."""
        if not terminate:
            try:
                self._conn.send(None)
            except OSError:
                pass
            self._proc.join(5)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(5)
        self._conn.close()

    def __enter__(self) -> FigureWorkers:
        return self

    def __exit__(self, exc_type: type | None, *exc: object) -> None:
        self.close(terminate=exc_type is not None)


def write_figures(res: RunResult, out_dir: Path, *, workers: int | FigureWorkers | None = None
                  ) -> list[str]:
    """Write every figure of :func:`figure_plan` into ``out_dir``; return the file names.

    ``workers``: :class:`FigureWorkers` started for this run, or a number of
    processes to fork now (default: one per CPU, at most 2); 1 draws them in
    this process.  Each file is written atomically; the files are the same
    whichever way they are drawn.
    """
    if isinstance(workers, FigureWorkers):
        return workers.submit(res, out_dir).result()
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    pool = FigureWorkers.start(res.config, workers) if len(figure_plan(res)) > 1 else None
    if pool is None:
        return _write_all(res, out_dir, [n for n, _ in figure_plan(res)])
    with pool:
        return pool.submit(res, out_dir).result()

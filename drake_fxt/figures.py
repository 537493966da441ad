"""One plotting function per kind of paper figure (Figs. 1-12), reading a RunResult."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .io import write_figure  # noqa: E402
from .math.envelope import envelope_bounds  # noqa: E402
from .run import RunResult  # noqa: E402


def _fig(title: str, ylabel: str, rows: int = 1) -> tuple[Figure, list]:
    fig, axes = plt.subplots(rows, 1, figsize=(7, 3.2 * rows), sharex=True, squeeze=False)
    axes = list(axes[:, 0])
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.set_ylabel(ylabel)
    axes[-1].set_xlabel("t (s)")
    return fig, axes


def plot_tracking(res: RunResult, i: int) -> Figure:
    """Figs. 1-2: q_i against q_d,i."""
    fig, (ax,) = _fig(f"Trajectory tracking of q{i + 1}", f"q{i + 1} (rad)")
    ax.plot(res.t, res.signals["q_des"][:, i], "k--", label=f"q_d{i + 1}")
    ax.plot(res.t, res.signals["q"][:, i], "C0", label=f"q{i + 1}")
    ax.legend()
    return fig


def plot_error_envelope(res: RunResult, i: int) -> Figure:
    """Figs. 3-4: z1_i inside its prescribed envelope (16)."""
    c = res.config.controller
    lo, hi = envelope_bounds(res.signals["sigma_joints"][:, i], c.k1[i], c.k2[i])
    fig, (ax,) = _fig(f"Tracking error of q{i + 1} and its envelope (16)", f"z1{i + 1} (rad)")
    ax.plot(res.t, res.signals["z1"][:, i], "C0", label=f"z1{i + 1}")
    ax.plot(res.t, hi, "r--", lw=1, label=f"k2{i + 1} sigma")
    ax.plot(res.t, lo, "r-.", lw=1, label=f"-k1{i + 1} sigma")
    ax.legend(loc="upper right")
    late = res.t >= 0.25 * res.t[-1] if len(res.t) else res.t
    if late.any():  # zoom on the steady part, where the envelope is narrow
        ins = ax.inset_axes([0.35, 0.12, 0.4, 0.35])
        ins.plot(res.t[late], res.signals["z1"][late, i], "C0")
        ins.plot(res.t[late], hi[late], "r--", lw=1)
        ins.plot(res.t[late], lo[late], "r-.", lw=1)
        ins.tick_params(labelsize=7)
        ins.grid(True, alpha=0.3)
    return fig


def plot_transformed_error(res: RunResult, i: int) -> Figure:
    """Figs. 5-6: transformed error S1_i (20)."""
    fig, (ax,) = _fig(f"Transformed error S1{i + 1} (20)", f"S1{i + 1}")
    ax.plot(res.t, res.signals["S1"][:, i], "C0")
    return fig


def plot_surface(res: RunResult, i: int) -> Figure:
    """Figs. 7-8: sliding surface s_i (29)."""
    fig, (ax,) = _fig(f"Sliding mode surface s{i + 1} (29)", f"s{i + 1}")
    ax.plot(res.t, res.signals["s"][:, i], "C0")
    return fig


def plot_input(res: RunResult, i: int) -> Figure:
    """Figs. 9-10: applied u_i and commanded v_i with the limit u_max drawn."""
    lim = res.config.u_max()[i]
    fig, (ax_u, ax_v) = _fig(f"Control input of joint {i + 1}", "N m", rows=2)
    ax_u.plot(res.t, res.signals["u"][:, i], "C0", label=f"u{i + 1} (applied)")
    ax_v.plot(res.t, res.signals["v"][:, i], "C1", label=f"v{i + 1} (commanded, 41)")
    for ax in (ax_u, ax_v):
        ax.axhline(lim, color="r", ls="--", lw=1, label="±u_max")
        ax.axhline(-lim, color="r", ls="--", lw=1)
        ax.legend(loc="upper right")
    ax_v.set_yscale("symlog", linthresh=lim)
    vmax = float(np.nanmax(np.abs(res.signals["v"][:, i]), initial=lim))
    decades = [10.0 ** k for k in range(int(np.ceil(np.log10(lim * 5.0))),
                                        int(np.ceil(np.log10(vmax))) + 1)]
    ax_v.set_yticks(sorted([-d for d in decades] + [-lim, 0.0, lim] + decades))
    ax_v.set_yticklabels([f"{x:g}" for x in ax_v.get_yticks()])
    return fig


def plot_hbar(res: RunResult) -> Figure:
    """Fig. 11: auxiliary state hbar (24)."""
    fig, (ax,) = _fig("Auxiliary dynamic system state hbar (24)", "hbar")
    for i in range(res.signals["hbar"].shape[1]):
        ax.plot(res.t, res.signals["hbar"][:, i], f"C{i}", label=f"hbar{i + 1}")
    ax.legend()
    return fig


def plot_theta_hat(res: RunResult) -> Figure:
    """Fig. 12: the estimate theta_hat of ||W*||_F^2 / kN (42)."""
    fig, (ax,) = _fig("Norm estimate theta_hat of the RBF weights (42)", "theta_hat")
    ax.plot(res.t, res.signals["theta_hat"], "C0")
    return fig


def figure_plan(n: int) -> list[tuple[str, Callable[[RunResult], Figure]]]:
    """File names and makers of the paper's figures for ``n`` joints (12 for n = 2)."""
    plan: list[tuple[str, Callable[[RunResult], Figure]]] = []
    for stem, func in (("q", plot_tracking), ("z1_", plot_error_envelope),
                       ("S1_", plot_transformed_error), ("s", plot_surface),
                       ("u", plot_input)):
        for i in range(n):
            plan.append((f"{stem}{i + 1}", lambda r, f=func, i=i: f(r, i)))
    plan.append(("hbar", plot_hbar))
    plan.append(("theta_hat", plot_theta_hat))
    return [(f"fig{k + 1:02d}_{name}.png", make) for k, (name, make) in enumerate(plan)]


def write_figures(res: RunResult, out_dir: Path) -> list[str]:
    """Write every figure of :func:`figure_plan` into ``out_dir``; return the file names."""
    names = []
    for name, make in figure_plan(res.signals["q"].shape[1]):
        fig = make(res)
        try:
            write_figure(Path(out_dir) / name, fig)
        finally:
            plt.close(fig)
        names.append(name)
    return names

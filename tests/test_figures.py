"""Figures, absent signals, the densely sampled start, the block diagram and compare's tables."""

import csv
import io
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from drake_fxt import figures as fg
from drake_fxt.compare import (
    COLUMNS,
    overlay_s_figure,
    overlay_u_figure,
    overlay_z1_figure,
    render_csv,
    render_markdown,
    variant,
)
from drake_fxt.config import config_from_yaml_text
from drake_fxt.diagram import block_diagram_dot, write_block_diagram
from drake_fxt.metrics import compute_metrics, summary_lines
from drake_fxt.run import DENSE_START, OPTIONAL, simulate, split_arrays

PAPER_FIGURES = ["fig01_q1.png", "fig02_q2.png", "fig03_z1_1.png", "fig04_z1_2.png",
                 "fig05_S1_1.png", "fig06_S1_2.png", "fig07_s1.png", "fig08_s2.png",
                 "fig09_u1.png", "fig10_u2.png", "fig11_hbar.png", "fig12_theta_hat.png"]


def _cfg(t_final, **controller):
    lines = "".join(f"  {k}: {v}\n" for k, v in controller.items())
    return config_from_yaml_text(f"scenario:\n  t_final: {t_final}\n"
                                 + (f"controller:\n{lines}" if lines else ""))


@pytest.fixture(scope="module")
def paper():
    return simulate(_cfg(1.0))


@pytest.fixture(scope="module")
def computed_torque():
    return simulate(_cfg(0.5, kind="computed_torque"))


@pytest.fixture(scope="module")
def rbf():
    return simulate(_cfg(0.3, kind="rbf_smc"))


@pytest.fixture(scope="module")
def ablated():
    return {name: simulate(variant(_cfg(0.3), name))
            for name in ("paper_no_auxiliary", "paper_no_adaptation",
                         "paper_no_prescribed_performance")}


def _figure(res, name):
    return dict(fg.figure_plan(res))[name](res)


def _axes(fig):
    """Every axes of ``fig``, insets included."""
    out = []
    for ax in fig.axes:
        out.append(ax)
        out.extend(a for a in ax.child_axes if a not in out)
    return out


def _texts(fig):
    texts = []
    for ax in _axes(fig):
        texts += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
        leg = ax.get_legend()
        if leg is not None:
            texts += [t.get_text() for t in leg.get_texts()]
    return [t for t in texts if t]


# --- min/max decimation ----------------------------------------------------------------------

def test_decimation_keeps_min_and_max_of_every_bucket():
    rng = np.random.default_rng(0)
    n, buckets = 20001, 1000
    t = np.linspace(0.0, 20.0, n)
    y = np.sin(t) + 0.3 * np.sign(np.sin(400.0 * t)) + 0.01 * rng.standard_normal(n)  # chattering
    x = np.arange(n)
    xd, yd = fg.minmax_decimate(x, y, buckets)
    assert len(xd) <= 5 * buckets < n and np.all(np.diff(xd) > 0)
    np.testing.assert_array_equal(yd, y[xd])  # kept samples are original samples
    assert xd[0] == 0 and xd[-1] == n - 1
    edges = np.linspace(0, n, buckets + 1).astype(int)
    which = np.searchsorted(edges, xd, side="right") - 1
    for k in range(buckets):
        seg, kept = y[edges[k]:edges[k + 1]], yd[which == k]
        assert kept.min() == seg.min() and kept.max() == seg.max(), k


def test_decimation_keeps_gaps_and_leaves_short_series_alone():
    y = np.arange(100.0)
    x, yd = fg.minmax_decimate(np.arange(100), y, 50)
    np.testing.assert_array_equal(yd, y)  # 100 <= 5 * 50
    y = np.cos(np.arange(10_000.0))
    y[5003] = np.nan
    _, yd = fg.minmax_decimate(np.arange(10_000), y, 100)
    assert np.isnan(yd).sum() == 1
    with pytest.raises(ValueError, match="buckets"):
        fg.minmax_decimate(np.arange(3), np.arange(3.0), 0)


def test_figure_lines_are_decimated_with_their_extremes(paper, monkeypatch):
    monkeypatch.setattr(fg, "DECIMATE_BUCKETS", 20)
    fig = _figure(paper, "fig09_u1.png")
    line = fig.axes[0].get_lines()[0]
    u = paper.signals["u"][:, 0]
    assert len(u) > 5 * 20 >= len(line.get_ydata())
    assert line.get_ydata().max() == u.max() and line.get_ydata().min() == u.min()


# --- absent signals ----------------------------------------------------------------------------

@pytest.mark.slow
def test_signals_a_controller_lacks_are_absent(paper, computed_torque, rbf, ablated):
    assert set(OPTIONAL) <= set(paper.signals)
    assert not set(OPTIONAL) & set(computed_torque.signals)
    assert not set(OPTIONAL) & set(computed_torque.arrays())
    assert set(OPTIONAL) & set(rbf.signals) == {"s", "theta_hat"}
    assert "hbar" not in ablated["paper_no_auxiliary"].signals
    assert not {"theta_hat", "tau_hat"} & set(ablated["paper_no_adaptation"].signals)
    # the ablated transform: the controller's S1 is z1 itself
    res = ablated["paper_no_prescribed_performance"]
    np.testing.assert_array_equal(res.signals["S1"], res.signals["z1"])
    assert not np.allclose(paper.signals["S1"], paper.signals["z1"])


def test_metrics_of_an_absent_signal_are_none(paper, computed_torque):
    m = compute_metrics(computed_torque)
    assert m["theta_hat_final"] is None and m["tau_hat_final"] is None
    assert any("theta_hat(end)    n/a" in line for line in summary_lines(m))
    assert compute_metrics(paper)["theta_hat_final"] == paper.signals["theta_hat"][-1]


def test_figure_plan_follows_the_signals(paper, computed_torque, rbf, ablated):
    assert [n for n, _ in fg.figure_plan(paper)] == PAPER_FIGURES
    assert [n for n, _ in fg.figure_plan(computed_torque)] == [
        n for n in PAPER_FIGURES if n[3:5] in ("01", "02", "03", "04", "09", "10")]
    assert [n for n, _ in fg.figure_plan(rbf)] == [
        n for n in PAPER_FIGURES if n[3:5] not in ("05", "06", "11")]
    assert "fig11_hbar.png" not in dict(fg.figure_plan(ablated["paper_no_auxiliary"]))
    assert "fig12_theta_hat.png" not in dict(fg.figure_plan(ablated["paper_no_adaptation"]))


# --- labels ------------------------------------------------------------------------------------

def test_paper_labels_use_mathtext_and_equation_numbers(paper):
    fig = _figure(paper, "fig09_u1.png")
    ax_u, ax_v = fig.axes[:2]
    assert ax_v.get_yscale() == "symlog" and "symlog" in ax_v.get_ylabel()
    assert ax_u.get_yscale() == "linear" and "symlog" not in ax_u.get_ylabel()
    assert any("$v_{1}$" in t and "(41)" in t for t in _texts(fig))
    assert _figure(paper, "fig11_hbar.png").axes[0].get_ylabel() == "$\\hbar$"
    assert _figure(paper, "fig12_theta_hat.png").axes[0].get_ylabel() == "$\\hat\\theta$"
    assert "(29)" in _figure(paper, "fig07_s1.png").axes[0].get_title()
    assert any("\\sigma" in t for t in _texts(_figure(paper, "fig03_z1_1.png")))


@pytest.mark.parametrize("which", ["computed_torque", "rbf"])
def test_baseline_figures_carry_no_equation_numbers(which, request):
    res = request.getfixturevalue(which)
    for name, make in fg.figure_plan(res):
        texts = _texts(make(res))
        assert not [t for t in texts if re.search(r"\(\d+\)", t)], name
    assert "computed torque" in _figure(request.getfixturevalue("computed_torque"),
                                        "fig01_q1.png").axes[0].get_title()
    assert "(42)" not in _figure(request.getfixturevalue("rbf"),
                                 "fig12_theta_hat.png").axes[0].get_title()


def _hlines(ax):
    return {float(line.get_ydata()[0]) for line in ax.get_lines()
            if len(set(np.asarray(line.get_ydata(), float))) == 1}


def test_input_figures_draw_plus_minus_u_max(paper):
    lim = float(paper.config.u_max()[0])
    for ax in _figure(paper, "fig09_u1.png").axes[:2]:
        assert {lim, -lim} <= _hlines(ax)


# --- legends and insets ------------------------------------------------------------------------

@pytest.mark.parametrize("which", ["paper", "computed_torque"])
def test_legends_hide_no_extreme_of_the_data(which, request):
    res = request.getfixturevalue(which)
    checked = 0
    for name, make in fg.figure_plan(res):
        fig = make(res)
        fig.draw_without_rendering()
        for ax in fig.axes:
            leg = ax.get_legend()
            if leg is None:
                continue
            box = leg.get_window_extent()
            for line in ax.get_lines():
                x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
                ok = np.isfinite(y)
                for k in (np.argmax(np.where(ok, y, -np.inf)), np.argmin(np.where(ok, y, np.inf))):
                    px, py = ax.transData.transform((x[k], y[k]))
                    assert not box.contains(px, py), (name, line.get_label())
                    checked += 1
    assert checked > 10


def _zooms(fig):
    return [a for a in _axes(fig) if a.get_label() == fg.ZOOM_LABEL]


def _zoom_hides_nothing(fig, ax, zoom, name):
    fig.draw_without_rendering()
    box = zoom.get_window_extent()
    for line in ax.get_lines():
        pts = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
        assert not any(box.contains(px, py) for px, py in pts), name
    leg = ax.get_legend()
    if leg is not None:
        assert not box.overlaps(leg.get_window_extent()), name


@pytest.mark.parametrize("name,key", [("fig07_s1.png", "s"), ("fig08_s2.png", "s"),
                                      ("fig11_hbar.png", "hbar"),
                                      ("fig12_theta_hat.png", "theta_hat")])
def test_fast_start_has_an_inset_from_the_dense_start(paper, name, key):
    fig = _figure(paper, name)
    ax = fig.axes[0]
    (ins,) = ax.child_axes  # on the paper run the zoom fits inside, as an inset
    assert _zooms(fig) == [ins]
    t_ms = np.asarray(ins.get_lines()[0].get_xdata(), float)
    assert t_ms[-1] == pytest.approx(1e3 * paper.t_start[-1])
    # the 3 ms in which s falls: many integrator steps, against 3 logged samples
    assert (t_ms < 3.0).sum() >= 10 > (paper.t < 3e-3).sum()
    assert "ms" in ins.get_xlabel()
    _zoom_hides_nothing(fig, ax, ins, name)


@pytest.mark.parametrize("which", ["computed_torque", "rbf"])
def test_every_zoom_of_a_baseline_hides_no_data(which, request):
    res = request.getfixturevalue(which)
    seen = 0
    for name, make in fg.figure_plan(res):
        fig = make(res)
        for zoom in _zooms(fig):
            _zoom_hides_nothing(fig, fig.axes[0], zoom, name)
            seen += 1
    assert seen >= 2


def test_a_zoom_that_fits_nowhere_goes_beside_the_axes(rbf):
    fig = _figure(rbf, "fig07_s1.png")  # s of rbf_smc swings through the whole axes
    ax = fig.axes[0]
    (zoom,) = _zooms(fig)
    assert zoom not in ax.child_axes
    fig.draw_without_rendering()
    assert zoom.get_window_extent().x0 > ax.get_window_extent().x1


# --- the densely sampled start ---------------------------------------------------------------

@pytest.mark.parametrize("controller", [{}, {"implementation": "compiled"},
                                        {"implementation": "reference"},
                                        {"kind": "computed_torque"}])
def test_dense_start_every_step_without_touching_the_grid(controller):
    cfg = _cfg(0.05 if controller.get("implementation") == "reference" else 0.2, **controller)
    res, off = simulate(cfg), simulate(cfg, dense_start=0.0)
    ts = res.t_start
    assert ts[0] == 0.0 and np.all(np.diff(ts) > 0) and ts[-1] <= DENSE_START
    assert ts[-1] > 0.9 * DENSE_START
    assert set(res.start) == set(res.signals)
    assert len(off.t_start) == 0 and off.start == {}
    # the main grid is uniform and exactly the run without the dense start
    np.testing.assert_allclose(np.diff(res.t), cfg.output.log_period, rtol=1e-9)
    for k, v in res.signals.items():
        np.testing.assert_array_equal(v, off.signals[k], err_msg=k)
    # where both sample, they agree
    common = np.intersect1d(res.t, ts)
    assert len(common) >= 10
    i, j = np.searchsorted(res.t, common), np.searchsorted(ts, common)
    for k, v in res.signals.items():
        np.testing.assert_array_equal(v[i], res.start[k][j], err_msg=k)


def test_dense_start_goes_into_the_npz_and_back(paper):
    arrays = paper.arrays()
    assert {"t_start", "s_start", "hbar_start", "theta_hat_start"} <= set(arrays)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    buf.seek(0)
    with np.load(buf) as d:
        t, signals, t_start, start = split_arrays({k: d[k] for k in d.files})
    np.testing.assert_array_equal(t, paper.t)
    np.testing.assert_array_equal(t_start, paper.t_start)
    assert set(signals) == set(paper.signals) and set(start) == set(paper.start)
    np.testing.assert_array_equal(start["s"], paper.start["s"])


def test_bad_dense_start_is_refused():
    with pytest.raises(ValueError, match="dense_start"):
        simulate(_cfg(0.01), dense_start=-1.0)


# --- parallel rendering ------------------------------------------------------------------------

@pytest.mark.slow
def test_parallel_figures_are_the_same_files(computed_torque, tmp_path):
    one, two, early = tmp_path / "one", tmp_path / "two", tmp_path / "early"
    names = fg.write_figures(computed_torque, one, workers=1)
    assert fg.write_figures(computed_torque, two, workers=2) == names
    # workers forked before the run, as run_and_write does, draw the same files
    cfg = computed_torque.config
    with fg.FigureWorkers(cfg, 2) as pool:
        res = simulate(cfg)
        assert pool.submit(res, early).result() == names
        with pytest.raises(ValueError, match="config"):
            pool.submit(simulate(_cfg(0.05)), tmp_path / "other")
    for name in names:
        assert (one / name).read_bytes() == (two / name).read_bytes(), name
        assert (one / name).read_bytes() == (early / name).read_bytes(), name


@pytest.mark.slow
def test_figures_are_drawn_here_when_the_workers_died(computed_torque, tmp_path):
    cfg = computed_torque.config
    with fg.FigureWorkers(cfg, 2) as pool:
        pool._proc.kill()  # as a SIGTERM to the process group would
        pool._proc.join()
        names = pool.submit(computed_torque, tmp_path).result()
    assert names == [n for n, _ in fg.figure_plan(computed_torque)]
    assert all((tmp_path / n).stat().st_size > 0 for n in names)


def test_a_figure_error_in_the_workers_is_raised(computed_torque, tmp_path, monkeypatch):
    def broken(fig, fmt, dpi=fg.DPI):
        raise ValueError("no figure today")

    monkeypatch.setattr(fg, "render", broken)  # before the fork: the workers inherit it
    with fg.FigureWorkers(computed_torque.config, 2) as pool:
        pending = pool.submit(computed_torque, tmp_path)
        with pytest.raises(RuntimeError, match="no figure today"):
            pending.result()


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds processes in /proc")
def test_sigkill_of_simulate_ends_its_figure_processes_and_their_writes(tmp_path):
    from _helpers import descendants, wait_until_gone

    cfg, out = tmp_path / "short.yaml", tmp_path / "r"
    cfg.write_text("scenario:\n  t_final: 0.5\n")
    p = subprocess.Popen([sys.executable, "-m", "drake_fxt.cli", "simulate", "--config",
                          str(cfg), "--out", str(out), "--quiet"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    helpers: set[int] = set()
    deadline = time.monotonic() + 60
    while not list(out.glob("fig*.png")) and p.poll() is None and time.monotonic() < deadline:
        helpers |= descendants(p.pid)
        time.sleep(0.005)
    helpers |= descendants(p.pid)  # the server and its drawing copies, mid-figures
    running = p.poll() is None
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert running and helpers, "simulate must be killed while its figures are drawn"
    assert wait_until_gone(helpers, 1.5) == set()
    files = sorted(f.name for f in out.iterdir())
    time.sleep(1.0)
    assert sorted(f.name for f in out.iterdir()) == files  # nothing written after the kill
    assert len([f for f in files if f.endswith(".png")]) < len(PAPER_FIGURES)
    assert not [f for f in files if f.startswith(".")]  # no half-written file


def test_importing_the_figures_loads_no_matplotlib():
    code = "import sys, drake_fxt.figures, drake_fxt.outputs; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


# --- block diagram -----------------------------------------------------------------------------

def _nodes(dot):
    return set(re.findall(r"^\s+(\w+) \[label=", dot, flags=re.M))


def test_block_diagram_follows_the_controller():
    shared = {"trajectory", "saturation", "disturbance", "sum", "plant", "controller"}
    full = _nodes(block_diagram_dot(_cfg(1.0)))
    assert full == shared | {"transform", "surface", "auxiliary", "rbf", "adaptive"}
    for impl in ("compiled", "reference"):  # the same structure whatever the implementation
        assert _nodes(block_diagram_dot(_cfg(1.0, implementation=impl))) == full
    assert "auxiliary" not in _nodes(block_diagram_dot(variant(_cfg(1.0), "paper_no_auxiliary")))
    assert not {"adaptive", "rbf"} & _nodes(block_diagram_dot(variant(_cfg(1.0),
                                                                      "paper_no_adaptation")))
    assert "transform (20) switched off" in block_diagram_dot(
        variant(_cfg(1.0), "paper_no_prescribed_performance"))
    assert _nodes(block_diagram_dot(_cfg(1.0, kind="computed_torque"))) == shared
    assert _nodes(block_diagram_dot(_cfg(1.0, kind="pd_gravity"))) == shared | {"pd", "gravity"}
    assert _nodes(block_diagram_dot(_cfg(1.0, kind="rbf_smc"))) == shared | {"surface", "rbf"}
    assert "(41)" not in block_diagram_dot(_cfg(1.0, kind="smc_boundary_layer"))


@pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz's dot is not installed")
@pytest.mark.parametrize("kind", ["paper", "computed_torque", "rbf_smc"])
def test_block_diagram_svg(tmp_path, kind):
    import re

    cfg = _cfg(1.0) if kind == "paper" else _cfg(1.0, kind=kind)
    svg = write_block_diagram(cfg, tmp_path / "block_diagram.svg").read_text()
    assert svg.lstrip().startswith("<?xml")
    assert "auxiliary system" in svg if kind == "paper" else "saturation" in svg
    w, h = (float(x) for x in re.search(r'width="([0-9.]+)pt" height="([0-9.]+)pt"',
                                        svg).groups())
    assert 0.75 <= w / h <= 3.0 and w <= 1000  # no 4:1 banner; 1000 pt fit a 1400 px window


# --- compare's overlays and tables -------------------------------------------------------------

def test_overlay_u_has_the_limits_and_a_zoom(paper, computed_torque):
    fig = overlay_u_figure({"paper": paper, "computed_torque": computed_torque})
    axes = np.array(fig.axes).reshape(2, 2)
    lim = float(paper.config.u_max()[0])
    for ax in axes.ravel():
        assert {lim, -lim} <= _hlines(ax)
    for ax in axes[:, 1]:  # the zoom on the start
        x_end = ax.get_xlim()[1]
        assert 0 < x_end < 0.5 * paper.t[-1]
        for line in ax.get_lines():
            if len(set(np.asarray(line.get_ydata(), float))) > 1:
                assert np.max(line.get_xdata()) <= x_end
    assert "symlog" in overlay_z1_figure({"paper": paper}).axes[0].get_ylabel()


def test_overlay_s_draws_only_controllers_with_a_surface(paper, computed_torque):
    fig = overlay_s_figure({"paper": paper, "computed_torque": computed_torque})
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["paper"]
    assert "computed_torque" in ax.get_title()
    assert overlay_s_figure({"computed_torque": computed_torque}) is None


def _rows():
    base = {"controller": "paper", "status": "complete", "envelope_held": True,
            "envelope_first_exit_s": None, "int_u2_dt": 12.5, "u_total_variation_per_s": 3.25,
            "wall_time_s": 1.5, "reason": ""}
    for j in (1, 2):
        base.update({f"max_abs_z1_j{j}": 0.001 * j, f"rms_z1_j{j}": 0.0005 * j,
                     f"settle_0.05_j{j}": 1.0 + j, f"settle_0.02_j{j}": 2.0 + j,
                     f"saturated_fraction_j{j}": 0.01 * j, f"max_abs_v_j{j}": 100.0 * j})
    other = {"controller": "pd_gravity", "status": "incomplete", "envelope_held": False,
             "reason": "stopped"}
    return [base, other]


def _tables(md):
    tables, cur = [], None
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            if cur is None:
                cur = [cells]
                tables.append(cur)
            elif not set("".join(cells)) <= set("-"):
                cur.append(cells)
        else:
            cur = None
    return tables


def test_comparison_markdown_has_readable_headers_with_units():
    md = render_markdown(_rows(), "t")
    tables = _tables(md)
    assert len(tables) == 3 and all(len(t[0]) <= 9 for t in tables)
    headers = [h for t in tables for h in t[0]]
    assert not [h for h in headers if re.search(r"[a-z]_[a-z]", h)]  # no snake_case
    tracking = dict(zip(tables[0][0], tables[0][1], strict=True))
    assert tracking["max \\|z1\\| j2 (rad)"] == "0.002"
    settling = dict(zip(tables[1][0], tables[1][1], strict=True))
    assert settling["\\|z1\\| < 0.02 rad j1 from (s)"] == "3"
    effort = dict(zip(tables[2][0], tables[2][1], strict=True))
    assert effort["max \\|v\\| j2 (N m)"] == "200" and effort["wall time (s)"] == "1.5"
    assert all(len(row) == len(t[0]) for t in tables for row in t)
    assert "- pd_gravity: stopped" in md


def test_comparison_csv_keeps_machine_friendly_columns():
    text = render_csv(_rows())
    header = next(csv.reader(io.StringIO(text)))
    assert tuple(header) == COLUMNS
    assert all(re.fullmatch(r"[a-z0-9_.]+", h) for h in header)
    row = next(csv.DictReader(io.StringIO(text)))
    assert float(row["max_abs_v_j2"]) == 200.0


def _png_size(path):
    import struct

    with open(path, "rb") as f:
        head = f.read(24)
    return struct.unpack(">II", head[16:24])


@pytest.mark.slow
def test_figure_formats_and_dpi_for_publication(tmp_path, capsys):
    import json

    from drake_fxt.cli import main

    def run(out, *sets):  # pd_gravity: 6 figures (the paper controller's run has 12)
        args = ["simulate", "--set", "scenario.t_final=0.3", "--set", "controller.kind=pd_gravity",
                "--out", str(out), "--quiet"]
        for s in sets:
            args += ["--set", s]
        return main(args)

    assert run(tmp_path / "a") == 0
    assert run(tmp_path / "b", "output.figure_formats=[png, pdf, svg]", "output.dpi=240") == 0
    a = sorted(p.name for p in (tmp_path / "a").glob("fig*"))
    b = sorted(p.name for p in (tmp_path / "b").glob("fig*"))
    assert a and all(n.endswith(".png") for n in a)
    stems = {n[:-4] for n in a}
    assert b == sorted(f"{s}.{ext}" for s in stems for ext in ("pdf", "png", "svg"))
    man = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert set(b) <= set(man["files"])
    wa, ha = _png_size(tmp_path / "a" / a[0])
    wb, hb = _png_size(tmp_path / "b" / a[0])
    assert (wb, hb) == (2 * wa, 2 * ha)  # 240 dpi against the default 120
    assert (tmp_path / "b" / f"{a[0][:-4]}.pdf").read_bytes().startswith(b"%PDF")
    assert b"<svg" in (tmp_path / "b" / f"{a[0][:-4]}.svg").read_bytes()[:400]
    # the same run again: the vector files come out byte for byte the same
    assert run(tmp_path / "c", "output.figure_formats=[pdf, svg]", "output.dpi=240") == 0
    for ext in ("pdf", "svg"):
        name = f"{a[0][:-4]}.{ext}"
        assert (tmp_path / "c" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    capsys.readouterr()
    for bad, word in (("output.figure_formats=[png, jpg]", "output.figure_formats"),
                      ("output.figure_formats=[png, png]", "output.figure_formats"),
                      ("output.dpi=0", "output.dpi")):
        assert run(tmp_path / "bad", bad) == 2
        assert word in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_symlog_ticks_are_evenly_spaced_beyond_the_threshold():
    from drake_fxt.figures import symlog_ticks

    ticks = symlog_ticks(50.0, 12000.0)
    assert ticks == [-50000.0, -5000.0, -500.0, -50.0, 0.0, 50.0, 500.0, 5000.0, 50000.0]
    beyond = [t for t in ticks if t >= 50.0]
    assert np.allclose(np.diff(np.log10(beyond)), 1.0)
    assert symlog_ticks(35.0, 10.0) == [-350.0, -35.0, 0.0, 35.0, 350.0]


def test_a_z1_zoom_is_scaled_to_the_data_with_the_envelope_named(paper):
    """Late in the run z1 is far inside the envelope: the zoom shows z1, not a flat line."""
    fig = _figure(paper, "fig03_z1_1.png")
    zoom = next(a for a in _axes(fig) if a.get_label() == fg.ZOOM_LABEL)
    t, z = paper.t, paper.signals["z1"][:, 0]
    late = z[t >= 0.25 * t[-1]]
    y0, y1 = zoom.get_ylim()
    assert y0 <= late.min() and late.max() <= y1
    assert (y1 - y0) < 2.0 * (late.max() - late.min()) + 1e-9  # the data fill the zoom
    notes = [x.get_text() for x in zoom.texts]
    assert len(notes) == 1 and notes[0].endswith("rad: off the scale")


def test_overlay_lines_are_told_apart_and_the_first_is_on_top():
    from drake_fxt.compare import line_style

    styles = [line_style(k) for k in range(12)]
    assert len({(s["color"], s["ls"]) for s in styles}) == 12
    assert styles[0]["zorder"] > max(s["zorder"] for s in styles[1:])
    assert styles[0]["lw"] > styles[1]["lw"]

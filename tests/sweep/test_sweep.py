"""drake-fxt sweep: the spec, the draws, the case ids, the feasibility column, the engine."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from _helpers import error_in_thread

from drake_fxt.config import config_from_yaml_text, dump_config, load_config
from drake_fxt.io import FolderError, write_json
from drake_fxt.sweep import results as rs
from drake_fxt.sweep.feasibility import gravity_margin
from drake_fxt.sweep.spec import (
    MAX_CASES,
    MAX_LIST,
    MAX_REDRAWS,
    SpecError,
    absolute_model_paths,
    build_cases,
    canonical_json,
    case_id,
    check_list_lengths,
    draws,
    load_spec,
    parse_spec,
)

REPO = Path(__file__).resolve().parents[2]
#: Wall time and real-time ratio differ from run to run; every other metric must not.
TIMING = ("wall_time_s", "realtime_ratio")


def spec_of(tmp_path: Path, text: str, name: str = "s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path, parse_spec(text, path)


# ----------------------------------------------------------------------------
# The spec


@pytest.mark.parametrize("text, message", [
    ("base: paper\ngird: {}\n", "gird: unknown key"),
    ("base: nonexistent\n", "base: 'nonexistent' is neither a shipped config"),
    ("base: paper\nsave: all\n", "save: must be one of metrics, trajectories"),
    ("base: paper\nrandom: {count: 2, params: {scenario.u_max: {uniform: [40, 50]}}}\n",
     "random.seed: missing"),
    ("base: paper\nrandom: {count: 0, seed: 1, params: {scenario.u_max: {uniform: [4, 5]}}}\n",
     "random.count: expected an integer >= 1"),
    ("base: paper\nrandom: {count: 2, seed: 1, params: {scenario.u_max: {uniform: [50, 40]}}}\n",
     "random.params.scenario.u_max.uniform: low must not exceed high"),
    ("base: paper\nrandom: {count: 2, seed: 1, params: {scenario.q0: {uniform: [[1, 0], 2]}}}\n",
     "must both be numbers or lists of the same length"),
    ("base: paper\nrandom: {count: 2, seed: 1, params: {scenario.u_max: {beta: [1, 2]}}}\n",
     "random.params.scenario.u_max: expected one of"),
    ("base: paper\nrandom: {count: 2, seed: 1, params: {scenario.u_max: {normal: [40, -1]}}}\n",
     "sd must be >= 0"),
    ("base: paper\noverrides: {scenario.u_max: 40}\ngrid: {scenario.u_max: [40, 50]}\n",
     "grid.scenario.u_max: also set by overrides.scenario.u_max"),
    ("base: paper\ngrid: {scenario.plant_mismatch: [{}], "
     "scenario.plant_mismatch.payload_mass: [0.1]}\n", "also set by grid.scenario.plant_mismatch"),
    ("base: paper\ngrid: {scenario.u_max: []}\n", "grid.scenario.u_max: expected a non-empty"),
    ("base: paper\ngrid: {'scenario.q0[1]': [0.5]}\n", "is not a dotted config key"),
])
def test_bad_specs_name_the_key(tmp_path, text, message):
    with pytest.raises(SpecError) as e:
        parse_spec(text, tmp_path / "s.yaml")
    assert message in str(e.value)


GRID_1E9 = "".join(f"  scenario.k{i}: [{', '.join(map(str, range(10)))}]\n" for i in range(9))


@pytest.mark.parametrize("text, sizes", [
    ("base: paper\nrandom: {count: 1000000000, seed: 1, params: "
     "{scenario.u_max: {uniform: [40, 50]}}}\n", "(random.count 1000000000)"),
    ("base: paper\ngrid:\n" + GRID_1E9, "(10 scenario.k0 x 10 scenario.k1 x "),
    ("base: paper\ngrid: {scenario.u_max: [40, 50]}\nrandom: {count: 50001, seed: 1, params: "
     "{scenario.q0: {uniform: [[1, 0], [2, 1]]}}}\n",
     "(2 scenario.u_max x random.count 50001)"),
], ids=["count", "grid", "both"])
def test_a_spec_of_too_many_cases_is_refused_before_anything_is_drawn(tmp_path, text, sizes):
    n = 1000000000 if "1000000000" in text or "k8" in text else 100002
    with pytest.raises(SpecError) as e:
        parse_spec(text, tmp_path / "s.yaml")
    assert str(e.value).startswith(f"the spec has {n} cases {sizes}")
    assert f"at most {MAX_CASES}" in str(e.value)
    ok = text.replace("1000000000", "100000").replace("50001", "50000")
    if "k8" not in text:
        assert parse_spec(ok, tmp_path / "s.yaml").num_cases <= MAX_CASES  # the limit itself


def test_too_many_cases_exit_2_with_one_line_and_no_folder(tmp_path, monkeypatch, capsys):
    from drake_fxt.cli import main
    from drake_fxt.sweep import engine

    def never(*args, **kwargs):
        raise AssertionError("a case was drawn")

    monkeypatch.setattr(engine, "build_cases", never)
    path = tmp_path / "s.yaml"
    path.write_text("base: paper\nrandom: {count: 1000000000, seed: 1, params: "
                    "{scenario.u_max: {uniform: [40, 50]}}}\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "1000000000 cases" in err and str(MAX_CASES) in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("section, where", [
    ("grid: {{scenario.u_max: {values}}}", "grid.scenario.u_max: a list of"),
    ("random: {{count: 1, seed: 1, params: {{controller.kind: {{choice: {values}}}}}}}",
     "random.params.controller.kind.choice: a list of"),
    ("overrides: {{controller.rbf_centers: {values}}}",
     "overrides.controller.rbf_centers: a list of"),
    ("grid: {{controller.rbf_centers: [{values}]}}", "grid.controller.rbf_centers[0]: a list of"),
], ids=["grid", "choice", "override", "grid value"])
def test_a_list_longer_than_the_cap_is_refused_before_any_case_is_made(tmp_path, section,
                                                                       where, monkeypatch):
    import drake_fxt.sweep.spec as sp

    monkeypatch.setattr(sp, "_make_config", lambda *a: pytest.fail("a case was made"))
    values = "[" + ", ".join(["40"] * (MAX_LIST + 1)) + "]"
    with pytest.raises(SpecError) as e:
        parse_spec("base: paper\n" + section.format(values=values) + "\n", tmp_path / "s.yaml")
    assert str(e.value) == f"{where} {MAX_LIST + 1} entries; a sweep spec's lists hold at " \
                           f"most {MAX_LIST}"


def test_list_caps_walk_each_aliased_list_once(tmp_path):
    import time

    bomb = "a0: &a0 [" + ", ".join(["1.0"] * 10) + "]\n" + "".join(
        f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]\n" for i in range(1, 9))
    text = "base: paper\noverrides: {controller.rbf_centers: *a8}\n"
    start = time.perf_counter()
    check_list_lengths(yaml.safe_load(bomb + text))  # 10**9 numbers, 90 distinct lists
    assert time.perf_counter() - start < 1.0


def test_base_is_a_shipped_name_or_a_file_relative_to_the_spec(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.yaml").write_text("scenario:\n  t_final: 0.5\n")
    _, spec = spec_of(tmp_path, "base: sub/mine.yaml\n")
    assert spec.base_path == tmp_path / "sub" / "mine.yaml"
    assert build_cases(spec)[0].config.scenario.t_final == 0.5
    _, spec = spec_of(tmp_path, "base: paper\n")
    assert spec.base_path.name == "paper.yaml" and spec.base_path.parent.name == "configs"


def test_a_duplicate_key_in_the_spec_or_its_base_names_the_key_and_both_lines(tmp_path):
    with pytest.raises(SpecError) as e:
        parse_spec("base: paper\nsave: metrics\nsave: trajectories\n", tmp_path / "s.yaml")
    assert str(e.value) == (f"sweep spec {str(tmp_path / 's.yaml')!r} is not valid YAML: line 3, "
                            f"column 1: duplicate key 'save' (lines 2 and 3); give each key once")
    (tmp_path / "mine.yaml").write_text("scenario:\n  t_final: 0.5\n  t_final: 0.7\n")
    with pytest.raises(SpecError, match=r"mine.yaml': line 3, column 3: duplicate key 't_final' "
                                        r"\(lines 2 and 3\)"):
        parse_spec("base: mine.yaml\n", tmp_path / "s.yaml")


def test_a_bad_case_names_its_index_and_field_and_nothing_runs(tmp_path):
    path, spec = spec_of(tmp_path, "base: paper\noverrides: {scenario.t_final: 0.1}\n"
                                   "grid:\n  scenario.u_max: [40, -1]\n"
                                   "  controller.kind: [paper, computed_torque]\n")
    with pytest.raises(SpecError) as e:
        build_cases(spec)
    # cases 0, 1 have u_max 40; case 2 is the first with -1
    assert str(e.value).startswith("case 2 (scenario.u_max=-1, controller.kind=paper): "
                                   "scenario.u_max: every value must be > 0")
    from drake_fxt.sweep.engine import run_sweep

    out = tmp_path / "out"
    with pytest.raises(SpecError):
        run_sweep(path, out, client=object(), progress=False)  # the client is never used
    assert not out.exists()


def test_overrides_apply_to_the_raw_mapping_before_validation(tmp_path):
    _, spec = spec_of(tmp_path, "base: paper\noverrides: {scenario.tfinal: 1.0}\n")
    with pytest.raises(SpecError, match=r"case 0: scenario\.tfinal: unknown key"):
        build_cases(spec)
    # A base q0 outside the envelope of the overridden trajectory is fine if the grid fixes it.
    _, spec = spec_of(tmp_path, "base: paper\noverrides: {scenario.q_desired.offset: [2.6, 0.3]}"
                                "\ngrid: {scenario.q0: [[3.3, 0.8]]}\n")
    (case,) = build_cases(spec)
    assert case.config.scenario.q0 == [3.3, 0.8]
    assert case.config.scenario.q_desired.offset == [2.6, 0.3]


# ----------------------------------------------------------------------------
# Draws


RANDOM = """base: paper
overrides: {{scenario.t_final: 0.1}}
grid: {{controller.kind: [paper, computed_torque]}}
random:
  count: {count}
  seed: 7
  params:
    scenario.disturbance_amplitude: {{uniform: [0.0, 3.0]}}
    scenario.q0: {{uniform: [[1.2, 0.6], [1.3, 0.7]]}}
    controller.ablation.auxiliary: {{choice: [true, false]}}
"""


@pytest.mark.slow
def test_draws_follow_the_seed_in_spec_order_and_a_raised_count_keeps_them(tmp_path):
    _, small = spec_of(tmp_path, RANDOM.format(count=4), "a.yaml")
    _, big = spec_of(tmp_path, RANDOM.format(count=9), "b.yaml")
    d4, d9 = draws(small), draws(big)
    assert d9[:4] == d4
    rng = np.random.default_rng(7)  # by hand: draw by draw, keys in the spec's order
    for d in d9:
        assert d["scenario.disturbance_amplitude"] == rng.uniform(0.0, 3.0)
        assert d["scenario.q0"] == list(rng.uniform([1.2, 0.6], [1.3, 0.7]))
        assert d["controller.ablation.auxiliary"] == [True, False][rng.integers(2)]
    q0 = np.array([d["scenario.q0"] for d in d9])
    assert np.all((q0[:, 0] >= 1.2) & (q0[:, 0] <= 1.3) & (q0[:, 1] >= 0.6) & (q0[:, 1] <= 0.7))
    cases = build_cases(big)
    assert len(cases) == 18
    assert build_cases(small)[7].case_id == cases[7].case_id  # earlier cases keep their index
    for k, d in enumerate(d9):  # every draw meets every grid point, draws outer
        for g, kind in enumerate(("paper", "computed_torque")):
            c = cases[2 * k + g]
            assert c.values == {"controller.kind": kind, **d}
            assert c.config.scenario.q0 == d["scenario.q0"]
    assert small.identity() == big.identity()


NORMAL = """base: paper
overrides: {{scenario.t_final: 0.1}}
random:
  count: {count}
  seed: 3
  params:
    scenario.plant_mismatch.payload_mass: {{normal: [{mean}, 0.3]}}
"""


@pytest.mark.slow
def test_normal_redraws_values_outside_the_fields_range(tmp_path):
    _, spec = spec_of(tmp_path, NORMAL.format(count=30, mean=0.0))
    got = [d["scenario.plant_mismatch.payload_mass"] for d in draws(spec)]
    naive = np.random.default_rng(3).normal(0.0, 0.3, 200)
    assert naive[:30].min() < 0  # without redraws some payloads would be negative
    assert got == [float(v) for v in naive if v >= 0][:30]


@pytest.mark.slow
def test_normal_gives_up_after_bounded_redraws(tmp_path):
    _, spec = spec_of(tmp_path, NORMAL.format(count=1, mean=-10.0))
    with pytest.raises(SpecError) as e:
        build_cases(spec)
    msg = str(e.value)
    assert msg.startswith("random.params.scenario.plant_mismatch.payload_mass: normal")
    assert f"no valid value in {MAX_REDRAWS + 1} tries" in msg
    assert "scenario.plant_mismatch.payload_mass: must be a finite number >= 0" in msg


# ----------------------------------------------------------------------------
# Case ids


def test_case_id_is_the_hash_of_the_canonical_complete_config():
    text = dump_config(load_config())
    mapping = yaml.safe_load(text)
    assert case_id(text) == hashlib.sha256(canonical_json(mapping).encode()).hexdigest()
    canon = json.loads(canonical_json(mapping))
    m1 = canon["controller"]["paper"]["m1"]
    assert m1 == 21.0 and isinstance(m1, float)
    assert list(canon) == sorted(canon)
    as_int = text.replace("u_max: 50.0", "u_max: 50")
    assert as_int != text and case_id(as_int) == case_id(text)
    changed = dump_config(config_from_yaml_text("scenario: {u_max: 50.000001}"))
    assert case_id(changed) != case_id(text)


def test_canonical_form_hashes_the_model_file_by_content(tmp_path):
    a, b, c = tmp_path / "a.urdf", tmp_path / "b" / "arm.urdf", tmp_path / "c.urdf"
    b.parent.mkdir()
    a.write_text("<robot name='x'/>")
    b.write_text("<robot name='x'/>")
    c.write_text("<robot name='y'/>")

    def canon(path):
        return canonical_json({"scenario": {"model": {"file": str(path)}, "t_final": 1}})
    assert canon(a) == canon(b) != canon(c)
    digest = hashlib.sha256(c.read_bytes()).hexdigest()
    assert json.loads(canon(c))["scenario"]["model"]["file"] == {"sha256": digest}
    shipped = json.loads(canonical_json(
        {"scenario": {"model": {"file": "package://drake_fxt/two_link_arm.sdf"}}}))
    arm = REPO / "drake_fxt" / "plant" / "models" / "two_link_arm.sdf"
    assert shipped["scenario"]["model"]["file"]["sha256"] == hashlib.sha256(
        arm.read_bytes()).hexdigest()
    mapping = {"scenario": {"model": {"file": "b/arm.urdf", "package_map": {"p": "b"}}}}
    absolute_model_paths(mapping, tmp_path)
    assert mapping["scenario"]["model"] == {"file": str(b), "package_map": {"p": str(b.parent)}}


def test_identical_cases_are_an_error(tmp_path):
    _, spec = spec_of(tmp_path, "base: paper\ngrid: {scenario.u_max: [40, 50, 40.0]}\n")
    with pytest.raises(SpecError, match=r"cases 0 and 2 are identical"):
        build_cases(spec)
    # a grid value equal to the base's is the same case as the base
    _, spec = spec_of(tmp_path, "base: paper\ngrid: {controller.U: [0, 0.0]}\n")
    with pytest.raises(SpecError, match=r"cases 0 and 1 are identical"):
        build_cases(spec)


# ----------------------------------------------------------------------------
# Feasibility


#: The arm of two_link_arm.sdf (Section 4): link masses, centres of mass, link 1's
#: length; a payload sits 1 m along link 2.
M1, LC1, L1, M2, LC2, L_PAYLOAD, G = 3.0, 0.68, 1.0, 1.0, 0.87, 1.0, 9.8


def gravity_by_hand(q, scale=(1.0, 1.0), payload=0.0):
    q1, q12 = q[:, 0], q[:, 0] + q[:, 1]
    a = M1 * scale[0] * LC1 + (M2 * scale[1] + payload) * L1
    b = M2 * scale[1] * LC2 + payload * L_PAYLOAD
    return G * np.column_stack([a * np.cos(q1) + b * np.cos(q12), b * np.cos(q12)])


def paper_qd(t):
    return np.column_stack([0.6 + 0.5 * np.cos(t), 0.3 + 0.8 * np.sin(t)])


def test_paper_u_max_35_cannot_hold_the_arm_up():
    cfg = config_from_yaml_text("scenario: {u_max: 35}")
    m = gravity_margin(cfg)
    t = np.arange(20001) * 1e-3
    peak = np.abs(gravity_by_hand(paper_qd(t))).max(axis=0)
    assert 37.5 < peak[0] < 39.0  # "gravity needs about 38 N m"
    np.testing.assert_allclose(m.peak_gravity, peak, rtol=1e-9)
    np.testing.assert_allclose(m.per_joint, 35.0 - peak, rtol=1e-9)
    assert m.minimum == pytest.approx(35.0 - peak[0]) and m.minimum < 0
    assert gravity_margin(load_config()).minimum == pytest.approx(50.0 - peak[0])


def test_gravity_margin_includes_the_plants_mismatch_and_payload():
    cfg = config_from_yaml_text("""
scenario:
  t_final: 0.5
  u_max: [40, 20]
  plant_mismatch: {link_mass_scale: [1.2, 0.9], payload_mass: 0.3}
output: {log_period: 0.01}
""")
    m = gravity_margin(cfg)
    t = np.arange(51) * 0.01
    g = np.abs(gravity_by_hand(paper_qd(t), (1.2, 0.9), 0.3))
    np.testing.assert_allclose(m.per_joint, [40, 20] - g.max(axis=0), rtol=1e-9)
    np.testing.assert_allclose(m.peak_time, t[g.argmax(axis=0)])
    nominal = gravity_margin(config_from_yaml_text(
        "scenario: {t_final: 0.5, u_max: [40, 20]}\noutput: {log_period: 0.01}"))
    assert np.all(m.per_joint < nominal.per_joint)


# ----------------------------------------------------------------------------
# sweep.csv


def test_flatten_and_columns():
    m = {"status": "complete", "max_abs_z1_window": [0.1, 0.2], "theta_hat_final": None,
         "settling_time": {"0.02": [1.5, None]}, "integrator": {
             "num_steps_taken": 7, "simulator_config": {"accuracy": 1e-3}}}
    assert rs.flatten(m) == {"status": "complete", "max_abs_z1_window[0]": 0.1,
                             "max_abs_z1_window[1]": 0.2, "settling_time.0.02[0]": 1.5,
                             "integrator.num_steps_taken": 7}
    assert rs.merge_columns([{"a": 1, "c": 3}, {"a": 1, "b": 2, "c": 3}, {"d": 1}]) == [
        "a", "b", "c", "d"]


# ----------------------------------------------------------------------------
# Plots


def fake_rows(spec, cases, statuses):
    rows = []
    for case, status in zip(cases, statuses, strict=True):
        row = {"case_id": case.case_id, "index": case.index, **rs.flatten(case.values),
               "status": status, "gravity_margin_min": 1.0 + case.index}
        if status != "failed":
            row["max_abs_z1_window[0]"] = 0.01 * (case.index + 1)
            row["max_abs_z1_window[1]"] = 0.02 * (case.index + 1)
        if status == "complete":
            row["settling_time.0.02[0]"] = 1.0 + case.index
        rows.append(row)
    return rows


@pytest.mark.slow
def test_plots_follow_the_spec_and_mark_statuses(tmp_path):
    from drake_fxt.sweep import plots

    _, spec = spec_of(tmp_path, "base: paper\ngrid:\n  scenario.u_max: [40, 45, 50]\n"
                                "  controller.kind: [paper, computed_torque]\n")
    cases = build_cases(spec)
    statuses = ["complete", "incomplete", "complete", "failed", "complete", "complete"]
    d = plots._Data(fake_rows(spec, cases, statuses), spec)
    plan = [name for name, _ in plots.plot_plan(d, spec, plots.DEFAULT_METRICS)]
    assert plan == ["max_abs_z1_window_vs_scenario_u_max.png",
                    "settling_time_0_02_vs_scenario_u_max.png", "status_vs_scenario_u_max.png"]
    fig = plots.line_figure(d, "settling_time.0.02", "scenario.u_max")
    labels = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert labels == ["paper", "computed_torque", "complete (4)", "incomplete (1)", "failed (1)"]
    ax = fig.axes[0]
    # 4 complete cases with a value, 1 incomplete and 1 failed without one, on the edge
    drawn = sum(len(c.get_offsets()) for c in ax.collections)
    assert drawn == 6
    assert ax.get_xlabel() == "scenario.u_max"  # the kind is a colour, not an axis

    _, spec2 = spec_of(tmp_path, "base: paper\ngrid:\n  scenario.u_max: [40, 50]\n"
                                 "  scenario.disturbance_amplitude: [0.1, 0.2]\n", "h.yaml")
    cases2 = build_cases(spec2)
    d2 = plots._Data(fake_rows(spec2, cases2, ["complete"] * 3 + ["incomplete"]), spec2)
    assert [n for n, _ in plots.plot_plan(d2, spec2, ["max_abs_z1_window", "status"])] == [
        "heatmap_max_abs_z1_window.png", "heatmap_status.png"]

    _, spec3 = spec_of(tmp_path, RANDOM.format(count=3), "r.yaml")
    cases3 = build_cases(spec3)
    d3 = plots._Data(fake_rows(spec3, cases3, ["complete", "failed"] * 3), spec3)
    plan3 = plots.plot_plan(d3, spec3, ["max_abs_z1_window"])
    assert [n for n, _ in plan3] == ["hist_max_abs_z1_window.png",
                                     "scatter_max_abs_z1_window.png"]
    fig = plan3[1][1]()
    xlabels = {ax.get_xlabel() for ax in fig.axes}
    assert xlabels == {"scenario.disturbance_amplitude", "scenario.q0[0]", "scenario.q0[1]",
                       "gravity_margin_min"}
    names = plots.write_plots(tmp_path / "figs", fake_rows(spec3, cases3, ["complete"] * 6),
                              spec3)
    assert all((tmp_path / "figs" / n).stat().st_size > 0 for n in names)
    with pytest.raises(SpecError, match="--metrics: unknown metric 'max_z1'"):
        plots.check_metrics(["max_z1"])


# ----------------------------------------------------------------------------
# The engine


TINY = """base: paper
overrides: {{scenario.t_final: {t_final}}}
grid:
  scenario.u_max: [35, 50]
  controller.kind: [paper, computed_torque]
save: {save}
"""


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    from drake_fxt.sweep.engine import local_cluster

    cluster = local_cluster(2)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def strip_timing(m):
    return {k: v for k, v in m.items() if k not in TIMING}


@pytest.mark.slow
def test_case_metrics_equal_simulate_and_do_not_depend_on_the_worker_count(tmp_path, client):
    from drake_fxt.cli import main
    from drake_fxt.sweep.engine import run_sweep

    path, spec = spec_of(tmp_path, TINY.format(t_final=0.1, save="trajectories"))
    two = run_sweep(path, tmp_path / "two", client=client, progress=False)
    one = run_sweep(path, tmp_path / "one", workers=1, progress=False, plots=False)
    assert two.ran == one.ran == 4 and two.counts == {"complete": 4}
    cases = build_cases(spec)
    rows = rs.read_csv(tmp_path / "two" / rs.CSV)
    assert [r["case_id"] for r in rows] == [c.case_id for c in cases]
    for case, row in zip(cases, rows, strict=True):
        d1, d2 = (rs.case_dir(tmp_path / w, case.case_id) for w in ("one", "two"))
        m1, m2 = (json.loads((d / "metrics.json").read_text()) for d in (d1, d2))
        assert strip_timing(m1) == strip_timing(m2)
        with np.load(d1 / "trajectory.npz") as a, np.load(d2 / "trajectory.npz") as b:
            assert sorted(a.files) == sorted(b.files)
            for k in a.files:
                np.testing.assert_array_equal(a[k], b[k])
        assert (d2 / "config.yaml").read_text() == case.config_text
        assert float(row["scenario.u_max"]) == case.values["scenario.u_max"]
        assert row["controller.kind"] == case.values["controller.kind"]
        assert float(row["saturated_fraction[1]"]) == m2["saturated_fraction"][1]
        g = gravity_margin(case.config)
        assert float(row["gravity_margin[0]"]) == g.per_joint[0]
        assert float(row["gravity_margin_min"]) == g.minimum
    # one case through drake-fxt simulate: the same metrics.json but for the timing
    case = cases[1]
    sim = tmp_path / "simulate"
    cfg_file = rs.case_dir(tmp_path / "two", case.case_id) / "config.yaml"
    assert main(["simulate", "--config", str(cfg_file), "--out", str(sim), "--quiet"]) == 0
    ms = json.loads((sim / "metrics.json").read_text())
    mc = json.loads((rs.case_dir(tmp_path / "two", case.case_id) / "metrics.json").read_text())
    assert strip_timing(ms) == strip_timing(mc)
    assert set(ms) - set(TIMING) == set(strip_timing(mc))
    man = json.loads((tmp_path / "two" / "manifest.json").read_text())
    assert man["content"] == "sweep" and man["status"] == "complete"
    assert set(two.plots) <= set(man["files"]) and two.plots


@pytest.mark.slow
def test_a_raised_count_extends_another_spec_is_refused_and_npz_is_rerun(tmp_path, client):
    from drake_fxt.sweep.engine import run_sweep

    text = NORMAL.replace("0.1}", "0.05}")
    a, _ = spec_of(tmp_path, text.format(count=2, mean=0.1), "study.yaml")
    out = tmp_path / "out"
    first = run_sweep(a, out, client=client, progress=False, plots=False)
    assert (first.ran, first.reused) == (2, 0)
    before = {p.name: p.stat().st_ino for p in (out / "cases").iterdir() if p.is_dir()}
    a.write_text(text.format(count=3, mean=0.1))
    more = run_sweep(a, out, client=client, progress=False, plots=False)
    assert (more.ran, more.reused) == (1, 2)
    after = {p.name: p.stat().st_ino for p in (out / "cases").iterdir() if p.is_dir()}
    assert set(before) < set(after) and all(after[k] == v for k, v in before.items())
    # without --out: runs/sweep/<name> is found again, and extended in place
    runs = tmp_path / "runs"
    d1 = run_sweep(a, client=client, progress=False, plots=False, runs_dir=runs)
    d2 = run_sweep(a, client=client, progress=False, plots=False, runs_dir=runs)
    assert d1.folder == d2.folder == runs / "sweep" / "study" and d2.ran == 0
    b, _ = spec_of(tmp_path, text.format(count=3, mean=0.2), "other.yaml")
    with pytest.raises(FolderError, match="holds a different sweep spec's results"):
        run_sweep(b, out, client=client, progress=False, plots=False)
    # the same spec asking for trajectories: every case lacks its npz, so every case runs
    a.write_text(text.format(count=3, mean=0.1).replace("params:", "params:") +
                 "save: trajectories\n")
    again = run_sweep(a, out, client=client, progress=False, plots=False)
    assert (again.ran, again.reused) == (3, 0)
    assert all((p / "trajectory.npz").is_file() for p in (out / "cases").iterdir() if p.is_dir())
    forced = run_sweep(b, out, client=client, force=True, progress=False, plots=False)
    assert (forced.ran, forced.reused) == (3, 0)
    assert len([p for p in (out / "cases").iterdir() if p.is_dir()]) == 3


@pytest.mark.slow
def test_a_case_that_stops_early_is_a_row_with_its_reason(tmp_path, client):
    from drake_fxt.sweep.engine import run_sweep

    # q0 far from q_d(0) and a low bound: the paper controller leaves the envelope
    path, _ = spec_of(tmp_path, "base: paper\noverrides: {scenario.t_final: 0.5, "
                                "scenario.q0: [-0.35, 1.75]}\ngrid: {scenario.u_max: [1, 50]}\n")
    res = run_sweep(path, tmp_path / "out", client=client, progress=False, plots=False)
    rows = rs.read_csv(tmp_path / "out" / rs.CSV)
    assert [r["status"] for r in rows] == ["incomplete", "complete"]
    assert "of the prescribed envelope (16)" in rows[0]["reason"]
    assert res.counts == {"incomplete": 1, "complete": 1} and res.errors == 0


@pytest.mark.slow
def test_kill_midway_then_resume_runs_only_the_missing_cases(tmp_path, client):
    from drake_fxt.sweep.engine import run_sweep

    n = 12  # killed after 4: the other 8 take seconds, the watch below polls every 20 ms
    path, spec = spec_of(tmp_path, f"""base: paper
overrides: {{scenario.t_final: 0.5}}
random:
  count: {n}
  seed: 11
  params:
    scenario.disturbance_amplitude: {{uniform: [0.0, 3.0]}}
""")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "drake_fxt.cli", "sweep", str(path), "--out", str(out),
         "--workers", "2", "--quiet"], cwd=tmp_path, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

    def finished():
        d = out / "cases"
        return [p for p in d.iterdir() if p.is_dir() and not p.name.startswith(".")] \
            if d.is_dir() else []

    deadline = time.monotonic() + 60
    while len(finished()) < 4 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # client, scheduler and workers
    proc.wait()
    proc.stderr.close()
    done = {p.name: p.stat().st_ino for p in finished()}
    assert 4 <= len(done) < n, "the sweep must be killed midway"
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "incomplete"
    rows = rs.read_csv(out / rs.CSV)
    assert len(rows) == n

    res = run_sweep(path, out, client=client, progress=False, plots=False)
    assert (res.ran, res.reused) == (n - len(done), len(done))
    rows = rs.read_csv(out / rs.CSV)
    ids = [c.case_id for c in build_cases(spec)]
    assert [r["case_id"] for r in rows] == ids  # exactly one row per case, in order
    assert all(r["status"] == "complete" for r in rows)
    assert {p.name for p in finished()} == set(ids)
    assert all((out / "cases" / k).stat().st_ino == v for k, v in done.items())
    assert not [p for p in (out / "cases").iterdir() if p.name.startswith(".") and p.is_dir()]
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"


def test_without_dask_the_command_exits_2_naming_the_extra(tmp_path, monkeypatch, capsys):
    pytest.importorskip("distributed")  # imported first, then hidden
    from drake_fxt.cli import _parser
    from drake_fxt.sweep.engine import command

    path, _ = spec_of(tmp_path, TINY.format(t_final=0.1, save="metrics"))
    for mod in ("distributed", "dask.distributed"):
        monkeypatch.setitem(sys.modules, mod, None)
    rc = command(_parser().parse_args(["sweep", str(path), "--out", str(tmp_path / "o")]))
    assert rc == 2
    assert 'pip install -e ".[sweep]"' in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_an_unreachable_scheduler_exits_2_before_any_folder_is_made(tmp_path, monkeypatch,
                                                                     capsys):
    pytest.importorskip("distributed")
    from drake_fxt.cli import main
    from drake_fxt.sweep import engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 0.3)
    monkeypatch.chdir(tmp_path)
    path, _ = spec_of(tmp_path, TINY.format(t_final=0.1, save="metrics"))
    for out in (["--out", str(tmp_path / "o")], []):  # the default folder: runs/sweep/s
        rc = main(["sweep", str(path), *out, "--scheduler", "127.0.0.1:1", "--quiet"])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1, err
        assert err.startswith("drake-fxt: error: --scheduler: cannot connect to 127.0.0.1:1")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_help_imports_no_dask_pydrake_or_matplotlib():
    code = ("import sys; from drake_fxt.cli import _parser; p = _parser(); p.format_help(); "
            "[a.choices['sweep'].format_help() for a in p._subparsers._group_actions]; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'dask', 'distributed', 'pydrake', 'matplotlib', 'numpy'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_write_case_replaces_atomically(tmp_path):
    cid = "ab" * 32
    (tmp_path / "cases").mkdir()
    outcome = {"status": "complete", "reason": None, "metrics": {"x": 1.0}, "num_samples": 3}
    rs.write_case(tmp_path, cid, "scenario: {}\n", outcome, None, {})
    assert rs.read_case(tmp_path, cid, trajectories=False)["metrics"] == {"x": 1.0}
    assert rs.read_case(tmp_path, cid, trajectories=True) is None  # samples but no npz
    rs.write_case(tmp_path, cid, "scenario: {}\n", outcome, {"t": np.zeros(3)}, {})
    assert rs.read_case(tmp_path, cid, trajectories=True) is not None
    assert sorted(p.name for p in (tmp_path / "cases").iterdir()) == [cid]
    write_json(tmp_path / "cases" / f".{cid}.x.tmp" / "manifest.json", {})
    rs.start_folder(tmp_path, "base: paper\n")  # a killed sweep's temporary folder goes
    assert sorted(p.name for p in (tmp_path / "cases").iterdir()) == [cid, "manifest.json"]


# ----------------------------------------------------------------------------
# Case processes


DRAWS = """base: {base}
overrides: {{scenario.t_final: 0.05}}
random:
  count: {count}
  seed: 5
  params:
    scenario.disturbance_amplitude: {{uniform: [0.0, 1.0]}}
"""


@pytest.mark.slow
def test_case_processes_are_replaced_and_a_case_gives_the_same_results_anywhere(tmp_path):
    from drake_fxt.sweep.caseproc import CaseServer
    from drake_fxt.sweep.engine import installed_version, run_case

    _, spec = spec_of(tmp_path, DRAWS.format(base="paper", count=3))
    a, b, c = (case.config_text for case in build_cases(spec))
    server = CaseServer(3)
    try:
        runs = [server.run(text, True, installed_version()) for text in (a, b, c, b, a)]
    finally:
        server.close()
    pids = [info["pid"] for _, info in runs]
    assert [info["case"] for _, info in runs] == [1, 2, 3, 1, 2]
    assert len(set(pids[:3])) == 1 and len(set(pids[3:])) == 1 and pids[0] != pids[3]
    here = run_case(a, True, installed_version())  # after every test run in this process
    # a first in a fresh process, a after b in the next one, a here; b the other way round
    for one, other in ((runs[0][0], runs[4][0]), (runs[0][0], here), (runs[1][0], runs[3][0])):
        assert one["status"] == other["status"] == "complete"
        assert strip_timing(one["metrics"]) == strip_timing(other["metrics"])
        assert sorted(one["arrays"]) == sorted(other["arrays"])
        for key, arr in one["arrays"].items():
            np.testing.assert_array_equal(arr, other["arrays"][key], err_msg=key)
    assert runs[0][0]["metrics"] != runs[1][0]["metrics"]  # the cases do differ


def busy_for(pid: int, seconds: float) -> None:
    """Wait until process ``pid`` has used ``seconds`` more CPU time (Linux ``/proc``)."""
    def cpu() -> float:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    start, deadline = cpu(), time.monotonic() + 30
    while cpu() < start + seconds and time.monotonic() < deadline:
        time.sleep(0.01)
    assert cpu() >= start + seconds, f"process {pid} is not running a case"


def _long_case(tmp_path):
    _, spec = spec_of(tmp_path, "base: paper\noverrides: {scenario.t_final: 1000.0}\n",
                      "long.yaml")
    return build_cases(spec)[0].config_text


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds processes in /proc")
def test_a_case_process_that_dies_fails_its_case_and_the_next_case_gets_a_new_one(tmp_path):
    import threading

    from _helpers import descendants, wait_until_gone

    from drake_fxt.sweep.caseproc import CaseServer
    from drake_fxt.sweep.engine import installed_version

    _, spec = spec_of(tmp_path, DRAWS.format(base="paper", count=1))
    short, long = build_cases(spec)[0].config_text, _long_case(tmp_path)
    server = CaseServer(5)
    try:
        _, first = server.run(short, False, installed_version())
        got: list = []
        t = threading.Thread(target=lambda: got.append(
            pytest.raises(RuntimeError, server.run, long, False, installed_version())))
        t.start()
        (pid,) = descendants(server.pid)
        assert pid == first["pid"]  # the long case runs in the same process
        busy_for(pid, 0.3)
        os.kill(pid, signal.SIGKILL)
        t.join(30)
        assert f"the case process {pid} killed by signal SIGKILL during the case" in \
            str(got[0].value)
        out, info = server.run(short, False, installed_version())
        assert out["status"] == "complete" and info["case"] == 1 and info["pid"] != pid
    finally:
        server.close()
    assert wait_until_gone({pid, info["pid"], server.pid}, 1.5) == set()


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds processes in /proc")
def test_the_case_server_and_its_case_process_end_with_their_worker(tmp_path):
    from _helpers import descendants, wait_until_gone

    _, spec = spec_of(tmp_path, DRAWS.format(base="paper", count=1))
    jobs = tmp_path / "jobs.json"
    jobs.write_text(json.dumps([build_cases(spec)[0].config_text, _long_case(tmp_path)]))
    code = ("import json, sys; from drake_fxt.sweep.caseproc import CaseServer; "
            "from drake_fxt.sweep.engine import installed_version as v; "
            "short, long = json.load(open(sys.argv[1])); s = CaseServer(5); "
            "s.run(short, False, v()); print(s.pid, flush=True); s.run(long, False, v())")
    worker = subprocess.Popen([sys.executable, "-c", code, str(jobs)], stdout=subprocess.PIPE,
                              text=True)
    server = int(worker.stdout.readline())
    deadline = time.monotonic() + 30
    while not descendants(server) and time.monotonic() < deadline:
        time.sleep(0.01)
    helpers = {server, *descendants(server)}
    assert len(helpers) == 2  # the server and its case process
    busy_for(max(helpers - {server}), 0.3)  # mid-case
    worker.kill()
    worker.wait()
    worker.stdout.close()
    assert wait_until_gone(helpers, 1.5) == set()


def test_cases_per_process_must_be_positive(tmp_path, capsys):
    from drake_fxt.cli import _parser, main
    from drake_fxt.sweep.caseproc import CASES_PER_PROCESS

    path, _ = spec_of(tmp_path, TINY.format(t_final=0.1, save="metrics"))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--cases-per-process",
                 "0", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith(": --cases-per-process: must be at least 1, "
                                                 "got 0\n")
    assert not (tmp_path / "o").exists()
    sweep_help = _parser()._subparsers._group_actions[0].choices["sweep"].format_help()
    assert f"(default: {CASES_PER_PROCESS})" in " ".join(sweep_help.split())


@pytest.mark.slow
def test_a_workers_memory_stays_flat_over_many_cases(tmp_path, client):
    import dask.distributed as dd

    from drake_fxt.sweep.caseproc import rss_mb
    from drake_fxt.sweep.engine import _run_tasks

    # 18 cases, 3 to a case process: each of the 2 workers replaces its case process
    # about twice (the default, CASES_PER_PROCESS = 10, would need 60 cases for as many).
    # Each case builds the arm's diagram and runs 10 ms (0.36 s; 1.2 s for 50 ms).
    count, per = 18, 3

    def draws(n):
        return DRAWS.format(base="three_link", count=n).replace("t_final: 0.05", "t_final: 0.01")

    _, warm = spec_of(tmp_path, draws(4), "warm.yaml")
    _, spec = spec_of(tmp_path, draws(count))
    outcomes: list = []

    def done(case, res, err):
        assert err is None, err
        outcomes.append(res)

    _run_tasks(dd, client, build_cases(warm), False, done, per)  # imports, first cases
    before = client.run(rss_mb)
    outcomes.clear()
    _run_tasks(dd, client, build_cases(spec), False, done, per)
    after = client.run(rss_mb)
    assert len(outcomes) == count and all(o["status"] == "complete" for o in outcomes)
    growth = {w: after[w] - before[w] for w in before}
    assert max(growth.values()) <= 10.0, growth  # the workers build no Drake system
    per_process: dict[int, list[float]] = {}
    for o in outcomes:
        per_process.setdefault(o["process"]["pid"], []).append(o["process"]["rss_mb"])
    assert max(len(v) for v in per_process.values()) <= per  # the processes were replaced
    # at most 5 MB a case in a process, as its RSS after each case shows
    assert max((v[-1] - v[0]) / (len(v) - 1) for v in per_process.values() if len(v) > 1) <= 5.0, \
        per_process


@pytest.mark.parametrize("what", ["spec", "base"])
@pytest.mark.parametrize("kind", ["a directory", "a FIFO (named pipe)", "binary"])
def test_a_spec_or_base_that_is_not_a_text_file_says_what_it_is(tmp_path, what, kind):
    target = tmp_path / f"{what}.yaml"
    if kind == "a directory":
        target.mkdir()
    elif kind == "binary":
        target.write_bytes(b"\x89PNG\r\n\x1a\n\x00")
    else:
        os.mkfifo(target)
    spec = target
    if what == "base":
        spec = tmp_path / "s.yaml"
        spec.write_text(f"base: {target}\ngrid:\n  controller.kN: [1.0, 2.0]\n")
    msg = error_in_thread(lambda: load_spec(spec), SpecError)
    assert str(target) in msg and "\n" not in msg
    assert ("is not UTF-8" in msg) if kind == "binary" else (f"is {kind}, not a text file" in msg)


def test_a_huge_value_in_a_spec_is_quoted_short(tmp_path):
    with pytest.raises(SpecError) as e:
        parse_spec("base: paper\ngrid:\n  controller.kN: [7.0]\nsave: [" + "1, " * 5000 + "1]\n",
                   tmp_path / "s.yaml")
    msg = str(e.value)
    assert msg.startswith("save: must be one of") and len(msg) < 400, len(msg)
    assert "(a list of 5001 items)" in msg


def test_a_package_uri_that_leads_out_of_its_package_is_not_hashed(tmp_path):
    outside = tmp_path / "secret.urdf"
    outside.write_text("<robot name='x'/>")
    models = REPO / "drake_fxt" / "plant" / "models"
    up = "/".join([".."] * len(models.resolve().parts))
    with pytest.raises(SpecError) as e:
        canonical_json({"scenario": {"model": {"file": f"package://drake_fxt/{up}{outside}"}}})
    assert "leads out of package 'drake_fxt'" in str(e.value)


@pytest.mark.slow
@pytest.mark.parametrize("where", ["plots", "cases"])
def test_a_full_disk_during_a_sweep_leaves_a_failed_manifest(tmp_path, monkeypatch, client,
                                                             where):
    import errno

    import drake_fxt.sweep.engine as engine
    import drake_fxt.sweep.plots as plots

    path, _ = spec_of(tmp_path, TINY.format(t_final=0.05, save="metrics"))
    out = tmp_path / "out"

    def full(*args, **kwargs):
        (out / ".sweep.csv.abcd1234.tmp").write_bytes(b"half")  # as a killed writer leaves
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(*((plots, "write_plots") if where == "plots" else
                          (engine.rs, "write_case")), full)
    with pytest.raises(OSError):
        engine.run_sweep(path, out, client=client, progress=False)
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "failed" and "the disk is full" in man["reason"], man
    assert "the finished cases are kept" in man["reason"]
    assert not list(out.rglob(".*.tmp"))


def test_a_full_disk_during_a_sweep_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    import errno

    import drake_fxt.sweep.engine as engine
    from drake_fxt.cli import EXIT_USAGE, main

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(engine, "run_sweep", full)
    path, _ = spec_of(tmp_path, TINY.format(t_final=0.05, save="metrics"))
    assert main(["sweep", str(path), "--quiet"]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "the disk is full" in err, err


def test_a_heat_map_colours_only_complete_cases(tmp_path):
    """An incomplete case's value is grey with a cross, off the colour scale; no warning."""
    from drake_fxt.sweep import plots

    _, spec = spec_of(tmp_path, "base: paper\ngrid:\n  scenario.u_max: [40, 50]\n"
                                "  scenario.disturbance_amplitude: [0.1, 0.2]\n", "h.yaml")
    cases = build_cases(spec)
    rows = fake_rows(spec, cases, ["complete", "complete", "incomplete", "failed"])
    rows[2]["max_abs_z1_window[0]"] = 1e-9  # the best value of all, but the run stopped
    d = plots._Data(rows, spec)
    fig = plots.heatmap_figure(d, "max_abs_z1_window", "scenario.u_max",
                               "scenario.disturbance_amplitude")
    image = fig.axes[0].images[0]
    grid = np.ma.filled(image.get_array(), np.nan)
    assert np.isfinite(grid).sum() == 2  # the two complete cases
    assert image.norm.vmin == pytest.approx(0.01)  # the scale is theirs, not the 1e-9's
    markers = [c for c in fig.axes[0].collections if len(c.get_offsets())]
    assert len(markers) == 2  # the incomplete cross and the failed square


def test_a_per_joint_metric_of_many_joints_is_drawn_as_its_worst_joint(tmp_path):
    from drake_fxt.sweep import plots

    _, spec = spec_of(tmp_path, RANDOM.format(count=4), "r6.yaml")
    cases = build_cases(spec)
    rows = fake_rows(spec, cases, ["complete", "failed"] * 4)
    for k, row in enumerate(rows):  # six joints, joint 4 the worst
        if row["status"] != "failed":
            for j in range(6):
                row[f"max_abs_z1_window[{j}]"] = 0.01 * (k + 1) * (3.0 if j == 4 else 1.0)
    d = plots._Data(rows, spec)
    series = plots._metric_series(d, "max_abs_z1_window")
    assert [name for name, _ in series] == ["max_abs_z1_window (worst of 6 joints)"]
    want = [0.03 * (k + 1) if r["status"] != "failed" else np.nan for k, r in enumerate(rows)]
    np.testing.assert_allclose(series[0][1], want)
    fig = plots.scatter_figure(d, "max_abs_z1_window", ["scenario.disturbance_amplitude"])
    assert len([a for a in fig.axes if a.get_visible()]) == 1  # not 6 panels per parameter

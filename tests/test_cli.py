"""The drake-fxt command line, end to end."""

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from _helpers import alias_bomb, needs_models

from drake_fxt.cli import EXIT_INCOMPLETE, EXIT_OK, EXIT_USAGE, main

FILES = ["trajectory.npz", "metrics.json", "config.yaml", "manifest.json", "diagram.svg",
         "block_diagram.svg"]


@pytest.fixture(scope="module")
def short_run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    cfg = d / "short.yaml"
    cfg.write_text("scenario:\n  t_final: 1.0\n")
    out = d / "run"
    rc = main(["simulate", "--config", str(cfg), "--out", str(out), "--quiet"])
    return rc, out


@pytest.mark.slow
def test_simulate_writes_every_file(short_run_dir):
    rc, out = short_run_dir
    assert rc == EXIT_OK
    for f in FILES:
        assert (out / f).stat().st_size > 0, f
    figs = sorted(p.name for p in out.glob("fig*.png"))
    assert figs == ["fig01_q1.png", "fig02_q2.png", "fig03_z1_1.png", "fig04_z1_2.png",
                    "fig05_S1_1.png", "fig06_S1_2.png", "fig07_s1.png", "fig08_s2.png",
                    "fig09_u1.png", "fig10_u2.png", "fig11_hbar.png", "fig12_theta_hat.png"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "complete"
    assert set(man["files"]) == set(FILES) | set(figs)
    assert not list(out.glob(".*.tmp"))


def test_trajectory_npz_shapes(short_run_dir):
    _, out = short_run_dir
    d = np.load(out / "trajectory.npz")
    N = d["t"].shape[0]
    assert N == 1001
    for k in ("q", "qdot", "q_des", "qdot_des", "z1", "S1", "s", "v", "u", "hbar"):
        assert d[k].shape == (N, 2), k
    for k in ("sigma", "theta_hat", "tau_hat"):
        assert d[k].shape == (N,), k


def test_metrics_json_keys(short_run_dir):
    _, out = short_run_dir
    m = json.loads((out / "metrics.json").read_text())
    for k in ("max_abs_z1_window", "rms_z1_window", "settling_time", "envelope_held",
              "saturated_fraction", "max_abs_v", "theta_hat_final", "tau_hat_final",
              "wall_time_s", "integrator"):
        assert k in m, k
    assert m["envelope_held"] is True
    assert m["integrator"]["num_derivative_evaluations"] > 0
    assert set(m["settling_time"]) == {"0.05", "0.02"}


def test_config_yaml_is_the_config_as_run(short_run_dir):
    from drake_fxt.config import load_config

    _, out = short_run_dir
    cfg = load_config(out / "config.yaml")
    assert cfg.scenario.t_final == 1.0


def test_run_folder_has_the_readme_layout(short_run_dir):
    from _layout import run_layout_problems

    _, out = short_run_dir
    assert run_layout_problems(out) == []


def test_layout_check_finds_each_departure(short_run_dir, tmp_path):
    from _layout import run_layout_problems

    _, out = short_run_dir

    def broken(change):
        run = tmp_path / f"run{len(list(tmp_path.iterdir()))}"
        shutil.copytree(out, run)
        change(run)
        return run_layout_problems(run)

    def rewrite_npz(run, **changes):
        with np.load(run / "trajectory.npz") as z:
            d = dict(z)
        d.update(changes)
        np.savez(run / "trajectory.npz", **{k: v for k, v in d.items() if v is not None})

    assert broken(lambda r: (r / "diagram.svg").unlink()) == ["missing diagram.svg"]
    assert broken(lambda r: (r / "fig05_S1_1.png").unlink())[0].startswith(
        "the paper controller's figures are")
    assert broken(lambda r: (r / "notes.txt").write_text("mine")) == [
        "notes.txt is in the folder but not in the manifest"]
    with np.load(out / "trajectory.npz") as z:
        d = dict(z)
    assert broken(lambda r: rewrite_npz(r, hbar=None, hbar_start=None)) == ["npz lacks hbar"]
    assert broken(lambda r: rewrite_npz(r, z1=d["z1"] + 1e-6)) == [
        "z1 differs from q - q_des by 1e-06"]
    assert broken(lambda r: rewrite_npz(r, u=d["v"])) == [
        "|u| exceeds scenario.u_max", "u differs from clip(v, -u_max, u_max)"]
    assert broken(lambda r: rewrite_npz(r, sigma=d["sigma_joints"])) == [
        f"sigma has shape {d['sigma_joints'].shape}, expected {(len(d['t']),)}"]


@pytest.mark.slow
def test_a_baseline_run_folder_has_the_readme_layout(tmp_path):
    """rbf_smc: s and theta_hat under the README's names, weight_norm under its port name."""
    from _layout import run_layout_problems

    cfg = tmp_path / "rbf_smc.yaml"
    cfg.write_text("scenario:\n  t_final: 0.1\ncontroller:\n  kind: rbf_smc\n")
    out = tmp_path / "run"
    assert main(["simulate", "--config", str(cfg), "--out", str(out), "--quiet"]) == EXIT_OK
    assert run_layout_problems(out) == []
    with np.load(out / "trajectory.npz") as z:
        d = dict(z)
    assert d["weight_norm"].shape == (len(d["t"]), 1) and "hbar" not in d
    d["weight_norm"] = d["weight_norm"][:, 0]
    np.savez(out / "trajectory.npz", **d)
    assert run_layout_problems(out) == [
        f"weight_norm has shape {d['weight_norm'].shape}, expected {(len(d['t']), 1)}"]


def test_bad_config_exits_nonzero_naming_the_field(tmp_path, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("controller:\n  K1: [8, -1]\n")
    rc = main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE
    assert "controller.paper.K1" in err and "> 0" in err  # the old flat key, named at its place
    assert "Traceback" not in err
    assert not (tmp_path / "r").exists()


HOSTILE_CONFIGS = {
    "png": (b"\x89PNG\r\n\x1a\n\x00\x00", "is not UTF-8 YAML text"),
    "directory": (None, "it is a directory, not a YAML file"),
    "duplicate": (b"scenario:\n  t_final: 1.0\n  t_final: 2.0\n",
                  "duplicate key 't_final' (lines 2 and 3)"),
    "bomb": (f"controller:\n  rbf_centers: {alias_bomb(7)}\n".encode(),
             "controller.paper.rbf_centers[0]: expected a number"),
    "escape": (b"scenario:\n  model: {file: 'package://drake_fxt/../../../../../../../../../"
               b"etc/passwd'}\n", "leads out of package 'drake_fxt'"),
}


@pytest.mark.parametrize("kind", HOSTILE_CONFIGS)
def test_a_hostile_config_is_one_line_and_exit_2(tmp_path, capsys, kind):
    data, words = HOSTILE_CONFIGS[kind]
    cfg = tmp_path / f"{kind}.yaml"
    if data is None:
        cfg.mkdir()
    else:
        cfg.write_bytes(data)
    rc = main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE
    # one short line per problem: the old flat rbf_centers feeds two blocks (paper, rbf_smc)
    lines = 2 if kind == "bomb" else 1
    assert err.count("\n") == lines and words in err, err
    assert all(len(x) < 600 for x in err.splitlines()), err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_run_leaving_the_envelope_is_incomplete(tmp_path, capsys):
    cfg = tmp_path / "weak.yaml"
    cfg.write_text("scenario:\n  t_final: 3.0\n  u_max: 1.0\noutput:\n  figure_formats: []\n")
    out = tmp_path / "r"
    rc = main(["simulate", "--config", str(cfg), "--out", str(out), "--quiet"])
    assert rc == EXIT_INCOMPLETE
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "incomplete"
    assert "envelope" in man["reason"] and man["t_end"] < 3.0
    assert (out / "trajectory.npz").exists() and (out / "metrics.json").exists()
    m = json.loads((out / "metrics.json").read_text())
    assert m["envelope_held"] is False
    assert m["settling_time"]["0.05"] == [None, None]  # stopped early: not shown to settle
    assert m["window"][1] < 3.0
    assert "incomplete" in capsys.readouterr().err


def test_config_subcommand_prints_loadable_defaults(capsys):
    from drake_fxt.config import config_from_yaml_text, dump_config, load_config

    assert main(["config"]) == EXIT_OK
    text = capsys.readouterr().out
    assert dump_config(config_from_yaml_text(text)) == dump_config(load_config())


@pytest.mark.skipif(shutil.which("drake-fxt") is None, reason="console script not installed")
def test_console_script_help():
    for args in ([], ["simulate"], ["verify"], ["compare"], ["config"], ["diagram"]):
        r = subprocess.run(["drake-fxt", *args, "--help"], capture_output=True, text=True)
        assert r.returncode == 0
        assert "usage: drake-fxt" in r.stdout
    for sub in ("simulate", "verify", "compare"):
        r = subprocess.run(["drake-fxt", sub, "--help"], capture_output=True, text=True)
        for opt in ("--config", "--out", "--quiet", "--force"):
            assert opt in r.stdout, (sub, opt)
        assert "Folders: the rule of `drake-fxt --help`" in r.stdout  # pointed to, once
    r = subprocess.run(["drake-fxt", "--help"], capture_output=True, text=True)
    assert "manifest.json" in r.stdout  # the folder rule is explained at the top


@pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz not installed")
def test_diagram_subcommand(tmp_path):
    assert main(["diagram", "--out", str(tmp_path)]) == EXIT_OK
    dot = (tmp_path / "paper_closed_loop.dot").read_text()
    # the default is the fused loop: one CompiledClosedLoop named closed_loop, no plant; its
    # named signals are ports of its own
    assert sorted(re.findall(r"name=(\w+)", dot)) == [
        "closed_loop", "paper_closed_loop"]
    assert "CompiledClosedLoop" in dot and "MultibodyPlant" not in dot
    assert (tmp_path / "paper_closed_loop.svg").read_text().lstrip().startswith("<?xml")
    assert main(["diagram", "--out", str(tmp_path), "--implementation", "all"]) == EXIT_OK
    dot = (tmp_path / "paper_closed_loop_reference.dot").read_text()
    for name in ("controller", "auxiliary_system", "adaptive_laws", "saturation", "plant"):
        assert name in dot
    dot = (tmp_path / "paper_closed_loop_compiled.dot").read_text()
    assert "auxiliary_system" not in dot and "saturation" in dot and "plant" in dot


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("drake-fxt") is None, reason="console script not installed")
@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_interrupted_run_keeps_its_files(tmp_path, signame):
    import signal
    import time

    out = tmp_path / "r"
    cfg = tmp_path / "long.yaml"  # long enough (about 60 s) to be interrupted mid-run
    cfg.write_text("scenario:\n  t_final: 1000.0\n")
    # A pytest-xdist worker ignores SIGINT, and a child inherits that (so does a job a
    # shell starts in the background); the child gets the default back, as from a terminal.
    with subprocess.Popen(["drake-fxt", "simulate", "--config", str(cfg), "--out", str(out),
                           "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)) as p:
        deadline = time.monotonic() + 60
        while not (out / "manifest.json").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        man = json.loads((out / "manifest.json").read_text())
        assert man["status"] == "incomplete"  # written before the run starts
        time.sleep(4)
        p.send_signal(getattr(signal, signame))
        try:
            _, err = p.communicate(timeout=120)
        finally:
            p.kill()  # nothing left running if the signal did not stop it
    assert p.returncode == EXIT_INCOMPLETE, err
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "incomplete" and "interrupted" in man["reason"]
    d = np.load(out / "trajectory.npz")
    assert 0 < d["t"][-1] < 1000.0
    assert "trajectory.npz" in man["files"] and "metrics.json" in man["files"]


def test_compare_rejects_unknown_controllers(tmp_path, capsys):
    rc = main(["compare", "--controllers", "paper,lqr", "--out", str(tmp_path / "c")])
    assert rc == EXIT_USAGE
    err = capsys.readouterr().err
    assert "lqr" in err and "valid names are" in err
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("implementation", ["fused", "compiled", "reference"])
def test_committed_diagram_is_current(paper_config, implementation):
    import dataclasses
    import re

    from drake_fxt.closed_loop import make_closed_loop
    from drake_fxt.diagram import diagram_dot

    committed = (Path(__file__).resolve().parents[1] / "diagrams"
                 / f"paper_closed_loop_{implementation}.dot")

    def norm(text):  # system ids differ between builds; the structure must not
        return sorted(re.sub(r"\d+", "#", line) for line in text.splitlines())

    cfg = dataclasses.replace(paper_config, controller=dataclasses.replace(
        paper_config.controller, implementation=implementation))
    fresh = diagram_dot(make_closed_loop(cfg, log=False).diagram)
    assert norm(committed.read_text()) == norm(fresh), \
        "diagrams/ is stale: run 'drake-fxt diagram --out diagrams --implementation all'"


def test_unwritable_out_is_a_clean_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    cfg = tmp_path / "short.yaml"
    cfg.write_text("scenario:\n  t_final: 0.1\n")
    rc = main(["simulate", "--config", str(cfg), "--out", str(blocker / "run"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and "cannot write" in err and "Traceback" not in err


def test_compare_exit_code_when_a_controller_raises(tmp_path, monkeypatch):
    import drake_fxt.compare as cmp

    def boom(cfg, out, progress=False, wall_budget=None):
        raise RuntimeError("synthetic")

    monkeypatch.setattr(cmp, "run_and_write", boom)
    rc = main(["compare", "--controllers", "pd_gravity", "--out", str(tmp_path), "--quiet"])
    assert rc == 4
    assert "synthetic" in (tmp_path / "comparison.md").read_text()


def test_the_force_rule_reads_the_same_in_the_readme_and_every_help(capsys):
    import re
    from pathlib import Path

    from drake_fxt.cli import FORCE_RULE

    def norm(text):
        return re.sub(r"\s+", " ", text.replace("`", "")).strip()

    rule = norm(FORCE_RULE)
    readme = norm((Path(__file__).resolve().parents[1] / "README.md").read_text())
    assert rule.split(" ", 1)[1] in readme  # README: "For a folder R: `--force` deletes ..."
    for sub in ("simulate", "verify", "compare", "sweep"):
        with pytest.raises(SystemExit):
            main([sub, "--help"])
        assert rule in norm(capsys.readouterr().out), sub


@pytest.mark.slow
def test_set_overrides_config_keys_in_either_form(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--set", "scenario.t_final=0.2", "--set", "controller.kN=4",
                 "--set", "output.figure_formats=[]",
                 "--set", "scenario.envelope.k1=[1.0, 0.9]", "--out", str(out),
                 "--quiet"]) == EXIT_OK
    from drake_fxt.config import load_config

    cfg = load_config(out / "config.yaml")
    assert cfg.scenario.t_final == 0.2 and cfg.controller.params.kN == 4.0
    assert cfg.scenario.envelope.k1 == [1.0, 0.9]
    assert cfg.controller.blocks["rbf_smc"].kN == 5.0  # the flat kN is the paper's only


@pytest.mark.parametrize("setting, message", [
    ("scenario.t_finl=2", "scenario.t_finl: unknown key; valid keys here are model, t_final"),
    ("oops", "--set: expected KEY=VALUE with a dotted KEY"),
    ("scenario.t_final=[1", "--set scenario.t_final: the value '[1' is not YAML"),
    ("scenario.t_final.x=1", "--set scenario.t_final.x: scenario.t_final is 20.0, not a mapping"),
    ("scenario.t_final=-1", "scenario.t_final: must be a finite number > 0, got -1"),
])
def test_a_bad_set_is_exit_2_naming_it(tmp_path, capsys, setting, message):
    assert main(["simulate", "--set", setting, "--out", str(tmp_path / "r")]) == EXIT_USAGE
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_verify_of_a_run_folder_refuses_set(short_run_dir, capsys):
    assert main(["verify", "--run", str(short_run_dir), "--set",
                 "scenario.t_final=1"]) == EXIT_USAGE
    assert "--set: applies with --config" in capsys.readouterr().err


@pytest.mark.slow
def test_simulate_wall_budget_stops_the_run_as_incomplete(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--set", "scenario.t_final=5", "--wall-budget", "0.05",
                 "--set", "output.figure_formats=[]", "--out", str(out),
                 "--quiet"]) == EXIT_INCOMPLETE
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "incomplete" and "wall-time budget of 0.05 s" in man["reason"]
    assert main(["simulate", "--wall-budget", "0", "--out", str(tmp_path / "x")]) == EXIT_USAGE
    assert "--wall-budget: must be a positive number of seconds" in capsys.readouterr().err


def test_help_gives_the_folder_rule_once_and_a_pointer_in_each_command(capsys):
    from drake_fxt.cli import FOLDER_POINTER, FOLDER_RULE, _parser

    top = _parser().format_help()
    assert " ".join(FOLDER_RULE.split()[:8]) in " ".join(top.split())
    for command in ("simulate", "verify", "compare", "tune"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert " ".join(FOLDER_POINTER.split()) in text
        assert "A folder holds results when it has a manifest.json" not in text
        if command != "tune":
            assert "--config FILE|NAME" in text


def test_a_stray_word_gets_the_commands_usage_and_a_hint(capsys):
    with pytest.raises(SystemExit) as e:
        main(["simulate", "three_link"])
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert "usage: drake-fxt simulate" in err
    assert "unrecognized arguments: three_link (a config is given as --config three_link)" in err


def test_a_missing_yaml_named_like_a_shipped_config_hints_at_the_name(tmp_path, capsys):
    code = main(["simulate", "--config", str(tmp_path / "three_link.yaml"), "--out",
                 str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2 and "the shipped config of that name is --config three_link" in err


@pytest.mark.slow
@needs_models
@pytest.mark.skipif(shutil.which("drake-fxt") is None, reason="console script not installed")
def test_known_parser_warnings_go_to_the_manifest_and_show_with_verbose(tmp_path):
    base = ["drake-fxt", "simulate", "--config", "panda", "--set", "scenario.t_final=0.02",
            "--set", "output.figure_formats=[]", "--quiet"]
    quiet = subprocess.run([*base, "--out", str(tmp_path / "a")], capture_output=True,
                           text=True)
    loud = subprocess.run([*base, "--out", str(tmp_path / "b"), "--verbose"],
                          capture_output=True, text=True)
    assert quiet.returncode == loud.returncode == 0, quiet.stderr + loud.stderr
    assert "parser ignored" not in quiet.stderr and "WARNING" not in quiet.stderr
    assert [x for x in loud.stderr.splitlines() if "parser ignored" in x] == [
        "drake-fxt: panda.urdf: Drake's parser ignored 7 unsupported element(s): "
        "<safety_controller> in <joint> x7 (summarised once per process; the run's manifest "
        "lists them)"]
    man = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert man["model"]["parser_notes"] == ["<safety_controller> in <joint> x7"]

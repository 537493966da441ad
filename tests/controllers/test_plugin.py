"""A controller plug-in outside the package (examples/my_pd) through every command.

The example is made an installed distribution the way ``pip install -e`` does it: its
module and a ``.dist-info`` with its entry point on the path of fresh ``drake-fxt``
processes (Dask's sweep workers are fresh processes too).  A script's
``drake_fxt.controllers.register`` is tested in-process.
"""

import csv
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drake_fxt import controllers
from drake_fxt.config import ConfigError, config_from_yaml_text

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "my_pd"
ROOT = Path(__file__).resolve().parents[2]
SHORT = "scenario: {t_final: 0.3}\ncontroller:\n  kind: my_pd\n  my_pd: {kp: 900.0, kd: 60.0}\n"


def _entry_point() -> str:
    """The ``drake_fxt.controllers`` entry point of the example's pyproject.toml."""
    text = (EXAMPLE / "pyproject.toml").read_text()
    m = re.search(r'\[project\.entry-points\."drake_fxt\.controllers"\]\n(\w+) = "([\w.:]+)"',
                  text)
    assert m, "examples/my_pd/pyproject.toml lost its entry point"
    return f"{m.group(1)} = {m.group(2)}"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A folder that holds the example as an installed distribution."""
    d = tmp_path_factory.mktemp("site")
    shutil.copy(EXAMPLE / "my_pd.py", d / "my_pd.py")
    info = d / "drake_fxt_my_pd-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: drake-fxt-my-pd\n"
                                   "Version: 0.1.0\n")
    (info / "entry_points.txt").write_text(f"[drake_fxt.controllers]\n{_entry_point()}\n")
    return d


def _cli(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]))
    return subprocess.run([sys.executable, "-m", "drake_fxt.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def plugin_run(site, tmp_path_factory):
    d = tmp_path_factory.mktemp("plugin")
    (d / "my.yaml").write_text(SHORT)
    r = _cli(site, d, "simulate", "--config", "my.yaml", "--out", "run", "--quiet")
    assert r.returncode == 0, r.stderr
    return d


@pytest.mark.slow
def test_simulate_runs_the_plugin_and_logs_its_own_output(plugin_run):
    run = plugin_run / "run"
    man = json.loads((run / "manifest.json").read_text())
    assert man["status"] == "complete"
    arrays = np.load(run / "trajectory.npz")
    assert "position_error" in arrays.files  # a plug-in's other output, under its port name
    assert np.allclose(arrays["position_error"], -arrays["z1"], atol=1e-12)
    assert "s" not in arrays.files and "hbar" not in arrays.files
    text = (run / "config.yaml").read_text()
    assert "kind: my_pd" in text and "my_pd:" in text


@pytest.mark.slow
def test_replay_and_verify_work_on_the_plugin_run(site, plugin_run):
    r = _cli(site, plugin_run, "replay", "run")
    assert r.returncode == 0, r.stderr
    assert (plugin_run / "run" / "replay.html").is_file()
    r = _cli(site, plugin_run, "verify", "--run", "run", "--samples", "200",
             "--sweep-points", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    report = (plugin_run / "run" / "verification" / "verification.md").read_text()
    assert "V2: (37) | not applicable: the controller has no sliding_surface output and no " \
           "transformed error S1 (20)" in report


@pytest.mark.slow
def test_compare_takes_the_plugin_kind(site, tmp_path):
    (tmp_path / "my.yaml").write_text(SHORT)
    r = _cli(site, tmp_path, "compare", "--config", "my.yaml", "--controllers", "paper,my_pd",
             "--set", "output.figure_formats=[]", "--out", "cmp", "--quiet")
    assert r.returncode == 0, r.stderr
    with (tmp_path / "cmp" / "comparison.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [row["controller"] for row in rows] == ["paper", "my_pd"]
    assert all(row["status"] == "complete" for row in rows)


@pytest.mark.slow
def test_sweep_grids_over_the_plugins_own_gain(site, tmp_path):
    (tmp_path / "my.yaml").write_text(SHORT)
    (tmp_path / "spec.yaml").write_text(
        "base: my.yaml\ngrid:\n  controller.my_pd.kp: [400.0, 900.0]\n")
    r = _cli(site, tmp_path, "sweep", "spec.yaml", "--out", "sw", "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    with (tmp_path / "sw" / "sweep.csv").open() as f:
        rows = {float(row["controller.my_pd.kp"]): row for row in csv.DictReader(f)}
    assert sorted(rows) == [400.0, 900.0]
    assert all(row["status"] == "complete" for row in rows.values())
    # each case's gain reached the plug-in: at t = 0, v = kp (q_d - q) + G(q) with the same
    # error, so the larger kp commands the larger torque
    assert float(rows[900.0]["max_abs_v[0]"]) > 2.0 * float(rows[400.0]["max_abs_v[0]"])


def test_a_script_registers_the_plugin_in_process():
    spec = importlib.util.spec_from_file_location("my_pd_script", EXAMPLE / "my_pd.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with pytest.raises(ConfigError, match="unknown kind 'my_pd_script'"):
        config_from_yaml_text("controller: {kind: my_pd_script}")
    controllers.register("my_pd_script", module.CONTROLLER)
    try:
        cfg = config_from_yaml_text("scenario: {t_final: 0.1}\ncontroller: {kind: my_pd_script}")
        assert cfg.controller.params.kp == [900.0, 900.0]  # one value broadcast to n = 2
        with pytest.raises(ConfigError, match=r"controller\.my_pd_script\.kp\[0\]"):
            config_from_yaml_text("controller: {kind: my_pd_script, my_pd_script: {kp: [x, 1]}}")
        with pytest.raises(ConfigError, match="provided twice"):
            controllers.register("my_pd_script", module.CONTROLLER)
        from drake_fxt.run import simulate

        res = simulate(cfg)
        assert res.status == "complete" and "position_error" in res.signals
    finally:
        controllers.REGISTRY.unregister("my_pd_script")

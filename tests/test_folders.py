"""The folder rule of simulate, verify and compare, and the errors of building the loop."""

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from _helpers import three_link_yaml

from drake_fxt.cli import EXIT_FAILED, EXIT_INCOMPLETE, EXIT_OK, EXIT_USAGE, main
from drake_fxt.io import (
    FolderError,
    clear_results,
    holds_results,
    kept_by_clear,
    new_folder,
    prepare_folder,
    register_files,
    write_manifest,
)

PAPER_YAML = Path(__file__).resolve().parents[1] / "drake_fxt" / "configs" / "paper.yaml"


def _short(tmp_path, t_final=0.1, name="short", figures=False):
    """A short paper run's config; without ``figures`` it writes none (the folder rule's tests
    read the manifest and the files, and the figures cost most of a short run's time)."""
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(f"scenario:\n  t_final: {t_final}\n"
                   + ("" if figures else "output:\n  figure_formats: []\n"))
    return cfg


def _manifest(folder):
    return json.loads((Path(folder) / "manifest.json").read_text())


def _t_final(folder):
    return yaml.safe_load((Path(folder) / "config.yaml").read_text())["scenario"]["t_final"]


def _our_child(folder, files=("report.md",)):
    """A subfolder that holds a manifest of ours, as verify or compare write one."""
    folder.mkdir()
    for f in files:
        (folder / f).write_text("x")
    write_manifest(folder, status="complete", reason=None, config_text="c", files=list(files),
                   content="verification")


# --------------------------------------------------------------------------- defaults


def test_default_folders_are_numbered_and_printed(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    cfg = _short(tmp_path)
    assert main(["simulate", "--config", str(cfg), "--quiet"]) == EXIT_OK
    first = capsys.readouterr().out
    assert main(["simulate", "--config", str(cfg), "--quiet"]) == EXIT_OK
    second = capsys.readouterr().out
    assert "runs/short/" in first and "runs/short-2/" in second
    for d in ("runs/short", "runs/short-2"):
        assert _manifest(tmp_path / d)["status"] == "complete"
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["short", "short-2"]


def test_new_folder_takes_the_first_name_that_does_not_exist(tmp_path):
    base = tmp_path / "runs" / "paper"
    base.mkdir(parents=True)  # an empty folder is taken, too: never shared
    (tmp_path / "runs" / "paper-2").write_text("a file of that name")
    assert new_folder(base) == tmp_path / "runs" / "paper-3"
    assert (tmp_path / "runs" / "paper-3").is_dir()
    assert new_folder(base) == tmp_path / "runs" / "paper-4"


# --------------------------------------------------------------------------- explicit --out


@pytest.fixture
def old_run(tmp_path):
    """A finished run folder (t_final 0.2) with a verification child and a user's file."""
    out = tmp_path / "run"
    assert main(["simulate", "--config", str(_short(tmp_path, 0.2, "old")), "--out", str(out),
                 "--quiet"]) == EXIT_OK
    _our_child(out / "verification")
    register_files(out, ["verification/"])
    (out / "notes.txt").write_text("my notes")
    (out / "mine").mkdir()
    (out / "mine" / "data.csv").write_text("1,2")
    return out


def test_explicit_out_holding_results_is_refused(old_run, tmp_path, capsys):
    before = {p.name: p.read_bytes() for p in old_run.iterdir() if p.is_file()}
    rc = main(["simulate", "--config", str(_short(tmp_path)), "--out", str(old_run), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE
    assert "--out" in err and "--force" in err and "Traceback" not in err
    assert {p.name: p.read_bytes() for p in old_run.iterdir() if p.is_file()} == before
    assert (old_run / "verification" / "report.md").exists()


def test_force_deletes_only_listed_files_and_our_children(old_run, tmp_path, capsys):
    man = _manifest(old_run)
    (old_run / "stale.png").write_text("written by an older version")
    man["files"].append("stale.png")
    (old_run / "manifest.json").write_text(json.dumps(man))
    rc = main(["simulate", "--config", str(_short(tmp_path)), "--out", str(old_run), "--quiet",
               "--force"])
    assert rc == EXIT_OK
    assert _t_final(old_run) == 0.1  # the new run
    assert not (old_run / "verification").exists()  # the old run's report went with it
    assert not (old_run / "stale.png").exists()
    assert (old_run / "notes.txt").read_text() == "my notes"
    assert (old_run / "mine" / "data.csv").read_text() == "1,2"
    new = _manifest(old_run)
    assert new["status"] == "complete" and new["generator"] == "drake-fxt"
    assert "notes.txt" not in new["files"] and "verification/" not in new["files"]
    assert set(new["files"]) == {p.name for p in old_run.iterdir()} - {"notes.txt", "mine"}
    warning = capsys.readouterr().err
    assert "kept" in warning and "notes.txt" in warning and "mine" in warning
    assert any("notes.txt" in w for w in new["warnings"])


def test_force_removes_a_registered_report_of_an_earlier_version(tmp_path, capsys):
    """verify reports without a manifest.json are known by their verification.json."""
    out = tmp_path / "run"
    assert main(["simulate", "--config", str(_short(tmp_path, 0.2)), "--out", str(out),
                 "--quiet"]) == EXIT_OK
    rep = out / "verification"

    def old_report():
        rep.mkdir()
        (rep / "verification.json").write_text(json.dumps(
            {"run": {"status": "complete", "samples": 20001}, "bounds": {},
             "decrease_trajectory": [], "figures": ["fig_T3_delta.png"]}))
        for f in ("verification.md", "fig_T3_delta.png"):
            (rep / f).write_text("old")
        assert holds_results(rep)

    old_report()
    register_files(out, ["verification/"])
    assert main(["simulate", "--config", str(_short(tmp_path)), "--out", str(out), "--quiet",
                 "--force"]) == EXIT_OK
    assert not rep.exists()
    # The versions that wrote such reports did not register them: kept, and named.
    old_report()
    capsys.readouterr()
    assert main(["simulate", "--config", str(_short(tmp_path)), "--out", str(out), "--quiet",
                 "--force"]) == EXIT_OK
    assert sorted(p.name for p in rep.iterdir()) == [
        "fig_T3_delta.png", "verification.json", "verification.md"]
    assert "kept" in capsys.readouterr().err and "verification/" in _manifest(out)["warnings"][0]
    # Without its figures list, the folder is not known to be ours: it stays.
    shutil.rmtree(rep)
    rep.mkdir()
    (rep / "verification.json").write_text('{"run": {}, "bounds": {}}')
    register_files(out, ["verification/"])
    assert not holds_results(rep)
    assert main(["simulate", "--config", str(_short(tmp_path)), "--out", str(out), "--quiet",
                 "--force"]) == EXIT_OK
    assert (rep / "verification.json").exists()


def test_a_folder_of_other_files_is_refused_even_with_force(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    (out / "manifest.json").write_text('{"name": "another tool", "files": ["thesis.tex"]}')
    rc = main(["simulate", "--config", str(_short(tmp_path)), "--out", str(out), "--quiet",
               "--force"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and "--out" in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "thesis.tex"]
    with pytest.raises(FolderError):
        clear_results(out)


def test_an_empty_folder_is_written_into(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert main(["simulate", "--config", str(_short(tmp_path)), "--out", str(out),
                 "--quiet"]) == EXIT_OK
    assert _manifest(out)["status"] == "complete"


def test_older_manifests_of_ours_are_recognised(tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    (out / "trajectory.npz").write_text("x")
    (out / "keep.txt").write_text("y")
    legacy = {"status": "complete", "reason": None, "config_sha256": "0" * 64,
              "files": ["manifest.json", "trajectory.npz"]}
    (out / "manifest.json").write_text(json.dumps(legacy))
    assert holds_results(out)
    with pytest.raises(FolderError, match="--force"):
        prepare_folder(out)
    prepare_folder(out, force=True)
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_clear_never_leaves_the_folder(tmp_path):
    outside = tmp_path / "outside.txt"
    outside.write_text("not ours")
    out = tmp_path / "run"
    out.mkdir()
    (out / "link").symlink_to(tmp_path)
    write_manifest(out, status="complete", reason=None, config_text="c",
                   files=["../outside.txt", str(outside), "link/outside.txt", "./", "."])
    clear_results(out)
    assert outside.read_text() == "not ours"
    assert (out / "link").is_symlink()


def test_register_files_adds_to_the_manifest(tmp_path):
    write_manifest(tmp_path, status="complete", reason=None, config_text="c",
                   files=["a.txt"], extra={"t_end": 1.5})
    register_files(tmp_path, ["verification/", "a.txt"])
    man = _manifest(tmp_path)
    assert man["files"] == ["a.txt", "manifest.json", "verification/"]
    assert man["t_end"] == 1.5 and man["status"] == "complete"
    assert not list(tmp_path.glob(".*.tmp"))
    with pytest.raises(FolderError):
        register_files(tmp_path / "nothing", ["x"])


# --------------------------------------------------------------------------- verify


def _fake_verify(written, interrupt=False):
    def verify(res, out, **options):
        for name in written:
            (Path(out) / name).write_text(name)
        if interrupt:
            raise KeyboardInterrupt
        return {"figures": []}
    return verify


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A 0.2 s run's folder, without figures; copy it to change it."""
    out = tmp_path_factory.mktemp("run") / "run"
    assert main(["simulate", "--config", str(_short(out.parent, 0.2)), "--out", str(out),
                 "--quiet"]) == EXIT_OK
    return out


def _verified(run_folder, tmp_path_factory, fake: bool):
    out = tmp_path_factory.mktemp("verified") / "run"
    shutil.copytree(run_folder, out)
    with pytest.MonkeyPatch.context() as mp:
        if fake:
            import drake_fxt.verification.report as report

            mp.setattr(report, "verify", _fake_verify(["verification.json", "verification.md"]))
        rc = main(["verify", "--run", str(out), "--samples", "100", "--sweep-points", "1",
                   "--quiet"])
    return rc, out


@pytest.fixture(scope="module")
def verified_run(run_folder, tmp_path_factory):
    """The run folder with its real verification report (the report costs about 8 s)."""
    return _verified(run_folder, tmp_path_factory, fake=False)


@pytest.fixture(scope="module")
def reported_run(run_folder, tmp_path_factory):
    """The run folder with a report that the command line registered as a real one's, but
    whose files a stand-in for ``verify`` wrote: for the folder rule, which reads no report."""
    return _verified(run_folder, tmp_path_factory, fake=True)


@pytest.mark.slow
def test_verify_adds_its_folder_to_the_runs_manifest(verified_run):
    rc, out = verified_run
    assert rc == EXIT_OK
    assert "verification/" in _manifest(out)["files"]
    rep = _manifest(out / "verification")
    assert rep["generator"] == "drake-fxt" and rep["content"] == "verification"
    assert rep["status"] == "complete"
    assert set(rep["files"]) == {p.name for p in (out / "verification").iterdir()}
    assert {"verification.json", "verification.md"} <= set(rep["files"])
    # output.figure_formats: [] -- neither the run nor its report wrote a figure
    assert not list(out.rglob("fig*"))
    assert not any(f.startswith("fig") for f in _manifest(out)["files"])
    assert json.loads((out / "verification" / "verification.json").read_text())["figures"] == []


def test_verify_into_an_earlier_report_is_refused(reported_run, capsys):
    _, out = reported_run
    rc = main(["verify", "--run", str(out), "--samples", "100", "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and "--force" in err and "--out" in err
    rc = main(["verify", "--run", str(out), "--out", str(out), "--force", "--quiet"])
    assert rc == EXIT_USAGE and "run folder" in capsys.readouterr().err
    assert _manifest(out)["status"] == "complete"  # the run was not touched


def test_verify_force_replaces_only_its_own_report(reported_run, tmp_path, monkeypatch):
    import drake_fxt.verification.report as report

    _, out = reported_run
    run = tmp_path / "run"
    import shutil

    shutil.copytree(out, run)
    (run / "verification" / "my_notes.txt").write_text("keep")
    monkeypatch.setattr(report, "verify", _fake_verify(["verification.json", "verification.md"]))
    assert main(["verify", "--run", str(run), "--force", "--quiet"]) == EXIT_OK
    assert sorted(p.name for p in (run / "verification").iterdir()) == [
        "manifest.json", "my_notes.txt", "verification.json", "verification.md"]
    assert "my_notes.txt" not in _manifest(run / "verification")["files"]
    assert (run / "trajectory.npz").exists()


def test_interrupted_verify_lists_what_it_wrote(reported_run, tmp_path, monkeypatch):
    import shutil

    import drake_fxt.verification.report as report

    _, out = reported_run
    run = tmp_path / "run"
    shutil.copytree(out, run, ignore=shutil.ignore_patterns("verification"))
    monkeypatch.setattr(report, "verify", _fake_verify(["fig_a.png"], interrupt=True))
    assert main(["verify", "--run", str(run), "--quiet"]) == EXIT_INCOMPLETE
    rep = _manifest(run / "verification")
    assert rep["status"] == "incomplete" and "fig_a.png" in rep["files"]
    assert "verification/" in _manifest(run)["files"]


def test_verify_config_writes_a_new_run_folder(tmp_path, monkeypatch, capsys):
    import drake_fxt.verification.report as report

    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs" / "short").mkdir(parents=True)
    monkeypatch.setattr(report, "verify", _fake_verify(["verification.md"]))
    assert main(["verify", "--config", str(_short(tmp_path)), "--quiet"]) == EXIT_OK
    assert "runs/short-2/" in capsys.readouterr().out
    run = tmp_path / "runs" / "short-2"
    assert "verification/" in _manifest(run)["files"]
    assert (run / "verification" / "verification.md").exists()


# --------------------------------------------------------------------------- compare


def test_compare_default_layout_does_not_repeat_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["compare", "--config", str(_short(tmp_path, 0.05)), "--controllers", "paper",
                 "--quiet"]) == EXIT_OK
    top = tmp_path / "runs" / "compare-short"
    assert (top / "paper" / "manifest.json").exists()
    man = _manifest(top)
    assert man["content"] == "comparison" and man["status"] == "complete"
    assert {"paper/", "comparison.csv", "comparison.md"} <= set(man["files"])
    assert set(man["files"]) == {p.name + ("/" if p.is_dir() else "") for p in top.iterdir()}


def test_compare_force_leaves_no_stale_controller_folders(tmp_path, capsys):
    cfg, out = _short(tmp_path, 0.05), tmp_path / "cmp"
    assert main(["compare", "--config", str(cfg), "--controllers", "paper,pd_gravity",
                 "--out", str(out), "--quiet"]) == EXIT_OK
    (out / "notes.md").write_text("mine")
    rc = main(["compare", "--config", str(cfg), "--controllers", "paper", "--out", str(out),
               "--quiet"])
    assert rc == EXIT_USAGE and "--out" in capsys.readouterr().err
    assert (out / "pd_gravity").exists()
    assert main(["compare", "--config", str(cfg), "--controllers", "paper", "--out", str(out),
                 "--quiet", "--force"]) == EXIT_OK
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["paper"]
    assert len((out / "comparison.csv").read_text().splitlines()) == 2
    assert (out / "notes.md").read_text() == "mine"
    assert "pd_gravity/" not in _manifest(out)["files"]


def test_compare_force_refuses_a_users_folder_where_a_run_would_go(tmp_path):
    cfg, out = _short(tmp_path, 0.05), tmp_path / "cmp"
    assert main(["compare", "--config", str(cfg), "--controllers", "paper", "--out", str(out),
                 "--quiet"]) == EXIT_OK
    (out / "pd_gravity").mkdir()
    (out / "pd_gravity" / "mine.txt").write_text("mine")
    before = _manifest(out)
    rc = main(["compare", "--config", str(cfg), "--controllers", "pd_gravity", "--out", str(out),
               "--quiet", "--force"])
    assert rc == EXIT_USAGE
    assert _manifest(out) == before and (out / "paper" / "trajectory.npz").exists()


# --------------------------------------------------------------------------- build errors


def _three_joint_config(tmp_path, implementation):
    """The paper config for 3 joints: valid as a config, but the shipped arm has 2."""
    d = yaml.safe_load(PAPER_YAML.read_text())

    def grow(x, key=""):
        if isinstance(x, dict):
            return {k: grow(v, k) for k, v in x.items()}
        if isinstance(x, list) and len(x) == 2 and key != "link_mass_scale":
            return [*x, x[-1]]
        return x

    d = grow(d)
    d["scenario"]["t_final"] = 0.1
    d["scenario"]["q0"] = [1.4, 0.8, 0.3]
    d["controller"]["implementation"] = implementation
    path = tmp_path / "three.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def test_lists_of_the_wrong_length_are_a_config_error_naming_the_model(tmp_path, capsys):
    # Issue 10: caught when the config loads, against the model's n; no folder is started.
    out = tmp_path / "r"
    rc = main(["simulate", "--config", str(_three_joint_config(tmp_path, "reference")),
               "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE
    assert "scenario.q0: 3 values, but model two_link_arm.sdf has 2 controlled joints" in err
    # every list that does not fit is named at once, one line each (issue 19)
    lines = err.splitlines()
    assert "Traceback" not in err and all(x.startswith("drake-fxt: error: ") for x in lines)
    assert {"scenario.q0", "scenario.qdot0", "controller.paper.M0", "controller.paper.H1"} <= {
        x.removeprefix("drake-fxt: error: ").split(":", 1)[0] for x in lines}
    assert not out.exists()


def test_a_model_the_loop_cannot_use_is_exit_2(tmp_path, capsys, monkeypatch):
    # A problem only the diagram's build finds (here: raised by the factory) is exit 2
    # with a failed manifest naming the field.
    import drake_fxt.outputs as outputs
    from drake_fxt.config import ConfigError

    def refuse(config, log=True):
        raise ConfigError("controller.kind: smc_boundary_layer cannot run on this model")

    monkeypatch.setattr(outputs, "make_closed_loop", refuse)
    out = tmp_path / "r"
    rc = main(["simulate", "--config", str(_short(tmp_path)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE
    assert "controller.kind" in err and "Traceback" not in err and len(err.splitlines()) == 1
    man = _manifest(out)
    assert man["status"] == "failed" and "controller.kind" in man["reason"]


@pytest.fixture
def broken_extension(monkeypatch):
    import drake_fxt.compiled as compiled

    monkeypatch.setattr(compiled, "_fxt", None)
    monkeypatch.setattr(compiled, "_IMPORT_ERROR", ImportError("_fxt.so: undefined symbol"))


def test_a_broken_extension_is_exit_4_with_the_rebuild_hint(tmp_path, capsys,
                                                            broken_extension):
    out = tmp_path / "r"
    rc = main(["simulate", "--config", str(_short(tmp_path)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_FAILED
    assert "python -m pip install -e ." in err and "Traceback" not in err
    assert len(err.splitlines()) == 1
    man = _manifest(out)
    assert man["status"] == "failed"
    assert "undefined symbol" in man["reason"] and "python -m pip install -e ." in man["reason"]


def test_a_broken_extension_in_verify_and_compare(tmp_path, monkeypatch, capsys,
                                                  broken_extension):
    monkeypatch.chdir(tmp_path)
    cfg = _short(tmp_path)
    assert main(["verify", "--config", str(cfg), "--quiet"]) == EXIT_FAILED
    assert _manifest(tmp_path / "runs" / "short")["status"] == "failed"
    rc = main(["compare", "--config", str(cfg), "--controllers", "paper,pd_gravity", "--quiet"])
    assert rc == EXIT_FAILED
    top = tmp_path / "runs" / "compare-short"
    assert _manifest(top / "paper")["status"] == "failed"
    assert _manifest(top / "pd_gravity")["status"] == "complete"  # the others still run
    assert _manifest(top)["controllers"] == {"paper": "failed", "pd_gravity": "complete"}
    assert "pip install -e ." in (top / "comparison.md").read_text()
    assert "Traceback" not in capsys.readouterr().err


def test_the_extension_failing_to_import_is_one_line_on_the_console(tmp_path):
    # A real import failure of drake_fxt.compiled._fxt, in a fresh interpreter.
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'drake_fxt.compiled._fxt':\n"
        "            raise ImportError('synthetic: invalid ELF header')\n"
        "sys.meta_path.insert(0, Block())\n"
        "from drake_fxt.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n")
    out = tmp_path / "r"
    r = subprocess.run([sys.executable, "-c", code, "simulate", "--config",
                        str(_short(tmp_path)), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == EXIT_FAILED, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "invalid ELF header" in r.stderr and "pip install -e ." in r.stderr
    assert _manifest(out)["status"] == "failed"


def test_no_samples_logged_is_an_honest_folder(tmp_path, monkeypatch, capsys):
    import drake_fxt.run as run

    def interrupted_at_once(sim, *args):  # Ctrl-C before the sample at t = 0
        raise KeyboardInterrupt

    monkeypatch.setattr(run, "_advance", interrupted_at_once)
    out = tmp_path / "r"
    rc = main(["simulate", "--config", str(_short(tmp_path)), "--out", str(out)])
    assert rc == EXIT_INCOMPLETE
    man = _manifest(out)
    assert man["status"] == "incomplete" and "interrupted" in man["reason"]
    assert any("no samples" in w for w in man["warnings"])
    assert "trajectory.npz" not in man["files"] and not (out / "trajectory.npz").exists()
    assert "Traceback" not in capsys.readouterr().err


# --------------------------------------------------------------------------- startup


@pytest.mark.parametrize("argv", [["--help"], ["config"], ["simulate", "--help"]])
def test_help_and_config_import_no_heavy_modules(argv):
    code = (
        "import sys\n"
        "from drake_fxt.cli import main\n"
        "try:\n"
        f"    rc = main({argv!r})\n"
        "except SystemExit as e:\n"
        "    rc = e.code\n"
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & "
        "{'pydrake', 'matplotlib', 'numpy'})\n"
        "heavy += [m for m in ('drake_fxt.config', 'drake_fxt.compare') if m in sys.modules]\n"
        "print('HEAVY', heavy, rc)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "HEAVY [] 0"


def test_config_prints_the_shipped_file(capsys):
    assert main(["config"]) == EXIT_OK
    assert capsys.readouterr().out == PAPER_YAML.read_text()


def test_the_cli_sets_the_figure_backend_without_overriding_the_users(monkeypatch, capsys):
    monkeypatch.delenv("MPLBACKEND", raising=False)
    assert main(["config"]) == EXIT_OK
    assert os.environ["MPLBACKEND"] == "Agg"
    monkeypatch.setenv("MPLBACKEND", "pdf")
    assert main(["config"]) == EXIT_OK
    assert os.environ["MPLBACKEND"] == "pdf"


# --------------------------------------------------------------------------- symbolic links


def _files(folder):
    """Every file under ``folder`` with its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(Path(folder).rglob("*")) if p.is_file()}


def test_verify_never_deletes_or_writes_through_a_symlink(reported_run, tmp_path, capsys):
    _, src = reported_run
    run, other = tmp_path / "run", tmp_path / "other"
    shutil.copytree(src, run, ignore=shutil.ignore_patterns("verification"))
    shutil.copytree(src, other)
    before = _files(other)
    (run / "verification").symlink_to(other)  # a link to another, complete run folder
    rc = main(["verify", "--run", str(run), "--force", "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{run / 'verification'} is a symbolic link" in err
    assert _files(other) == before
    # Without --force, a link to an empty folder outside: no report is written there.
    empty = tmp_path / "empty"
    empty.mkdir()
    listed = _manifest(run)
    (run / "verification").unlink()
    (run / "verification").symlink_to(empty)
    rc = main(["verify", "--run", str(run), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and "symbolic link" in err and list(empty.iterdir()) == []
    assert _manifest(run) == listed


def test_force_replaces_only_results_of_the_same_kind(reported_run, tmp_path, capsys):
    _, src = reported_run
    run, rep = tmp_path / "run", tmp_path / "rep"
    shutil.copytree(src, run, ignore=shutil.ignore_patterns("verification"))
    shutil.copytree(src, rep, ignore=shutil.ignore_patterns("verification"))
    before = _files(rep)
    rc = main(["verify", "--run", str(run), "--out", str(rep), "--force", "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and len(err.splitlines()) == 1
    assert "holds a run" in err and "not a verification report" in err
    assert _files(rep) == before  # the run there is untouched
    # and the other way round: simulate --force on a report folder
    shutil.copytree(src / "verification", tmp_path / "report")
    before = _files(tmp_path / "report")
    rc = main(["simulate", "--config", str(_short(tmp_path)), "--out",
               str(tmp_path / "report"), "--force", "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and "holds a verification report" in err and "not a run" in err
    assert _files(tmp_path / "report") == before


def test_compare_never_writes_through_a_symlink_where_a_run_would_go(tmp_path, capsys):
    cfg, out, victim = _short(tmp_path, 0.05), tmp_path / "cmp", tmp_path / "victim"
    assert main(["compare", "--config", str(cfg), "--controllers", "paper", "--out", str(out),
                 "--quiet"]) == EXIT_OK
    victim.mkdir()
    (out / "pd_gravity").symlink_to(victim)
    before = _files(out)
    rc = main(["compare", "--config", str(cfg), "--controllers", "pd_gravity", "--out",
               str(out), "--quiet", "--force"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and str(out / "pd_gravity") in err and len(err.splitlines()) == 1
    assert list(victim.iterdir()) == [] and _files(out) == before


def test_sweep_never_writes_through_a_cases_symlink(tmp_path):
    from drake_fxt.sweep import results as rs

    out, victim = tmp_path / "sweep", tmp_path / "victim"
    out.mkdir()
    victim.mkdir()
    (out / rs.CASES).symlink_to(victim)
    with pytest.raises(FolderError, match="cases is a symbolic link"):
        rs.start_folder(out, "base: paper\n")
    assert list(victim.iterdir()) == []


# --------------------------------------------------------------------------- what --force clears


def test_force_keeps_a_copy_of_a_run_that_the_manifest_did_not_register(old_run, tmp_path,
                                                                        capsys):
    backup = old_run / "my_backup_of_last_week"
    shutil.copytree(old_run, backup, ignore=shutil.ignore_patterns("mine", "notes.txt"))
    before = _files(backup)
    (old_run / ".trajectory.npz.k2j4_x9q.tmp").write_text("left by a killed writer")
    (old_run / ".notes.tmp").write_text("not a name of ours")
    assert main(["simulate", "--config", str(_short(tmp_path)), "--out", str(old_run),
                 "--quiet", "--force"]) == EXIT_OK
    assert _files(backup) == before  # the manifest of ours in it does not make it ours
    assert not (old_run / "verification").exists()  # registered: cleared by its own rule
    assert not (old_run / ".trajectory.npz.k2j4_x9q.tmp").exists()
    assert (old_run / ".notes.tmp").exists()
    warning = capsys.readouterr().err
    assert "my_backup_of_last_week/" in warning and "kept" in warning


def test_clear_follows_the_registration_of_each_subfolder(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    for name in ("registered", "unregistered", "deeper"):
        _our_child(out / name)
    (out / "registered" / "mine.txt").write_text("mine")
    _our_child(out / "deeper" / "child")
    register_files(out / "deeper", ["child/"])
    (out / "gone").mkdir()  # registered, never written into: removed
    write_manifest(out, status="complete", reason=None, config_text="c",
                   files=["registered/", "deeper/", "gone/"])
    kept = {p.relative_to(out).as_posix() for p in kept_by_clear(out)}
    assert kept == {"registered/mine.txt", "unregistered"}
    clear_results(out)
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "registered", "registered/mine.txt", "unregistered", "unregistered/manifest.json",
        "unregistered/report.md"]


def test_sweep_cases_register_their_case_folders_by_case_id(tmp_path):
    from drake_fxt.sweep import results as rs

    out = tmp_path / "sweep"
    out.mkdir()
    rs.start_folder(out, "base: paper\n")
    rs.write_sweep_manifest(out, status="complete", reason=None, spec_text="base: paper\n",
                            files=[], extra={rs.IDENTITY_KEY: "x"})
    outcome = {"status": "complete", "reason": None, "metrics": {"a": 1}}
    for cid in ("a" * 64, "b" * 64):
        rs.write_case(out, cid, "c", outcome, None, {})
    shutil.copytree(rs.case_dir(out, "a" * 64), out / rs.CASES / "my_copy")
    assert [p.name for p in kept_by_clear(out)] == ["my_copy"]
    clear_results(out)
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "cases", "cases/my_copy", "cases/my_copy/config.yaml", "cases/my_copy/manifest.json",
        "cases/my_copy/metrics.json"]


def test_compare_registers_each_controller_folder_before_it_exists(tmp_path, monkeypatch):
    import drake_fxt.compare as cmp

    seen = {}

    def run(cfg, out, **kwargs):
        seen[out.name] = (out.exists(), f"{out.name}/" in _manifest(out.parent)["files"])
        raise RuntimeError("stop here")

    monkeypatch.setattr(cmp, "run_and_write", run)
    out = tmp_path / "cmp"
    assert main(["compare", "--config", str(_short(tmp_path, 0.05)), "--controllers",
                 "paper,pd_gravity", "--out", str(out), "--quiet"]) == EXIT_FAILED
    assert seen == {"paper": (False, True), "pd_gravity": (False, True)}


# --------------------------------------------------------------------------- a full disk


def _disk_full(module, name, monkeypatch, fail=lambda path: True, leave_temp=True):
    """Make ``module.name`` (a writer taking a path first) fail as on a full disk.

    With ``leave_temp``, like a writer killed mid-file, it leaves a temporary
    file of ours behind.
    """
    real = getattr(module, name)

    def writer(path, *args, **kwargs):
        path = Path(path)
        if not fail(path):
            return real(path, *args, **kwargs)
        if leave_temp:
            (path.parent / f".{path.name}.abcd1234.tmp").write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(module, name, writer)


def _no_temp_files(folder):
    return not [p for p in Path(folder).rglob(".*.tmp")]


@pytest.mark.slow
def test_a_full_disk_during_simulate_is_one_line_and_a_failed_manifest(tmp_path, monkeypatch,
                                                                      capsys):
    import drake_fxt.figures as figures

    _disk_full(figures, "write_bytes", monkeypatch,
               fail=lambda path: path.name.startswith("fig03"))
    out = tmp_path / "r"
    rc = main(["simulate", "--config", str(_short(tmp_path, 0.05, figures=True)), "--out", str(out),
               "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and len(err.splitlines()) == 1 and "Traceback" not in err
    assert "the disk is full" in err and "trajectory.npz" in err and "fig03" in err
    man = _manifest(out)
    assert man["status"] == "failed" and "the disk is full" in man["reason"]
    assert "the run ended complete" in man["reason"]
    assert {"config.yaml", "trajectory.npz", "metrics.json"} <= set(man["files"])
    assert set(man["files"]) == {p.name for p in out.iterdir()}
    assert _no_temp_files(out)


def test_ctrl_c_while_the_files_are_written_leaves_an_incomplete_manifest(tmp_path,
                                                                        monkeypatch):
    import drake_fxt.outputs as outputs

    def interrupted(path, arrays):
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs, "write_npz", interrupted)
    out = tmp_path / "r"
    assert main(["simulate", "--config", str(_short(tmp_path, 0.05)), "--out", str(out),
                 "--quiet"]) == EXIT_INCOMPLETE
    man = _manifest(out)
    assert man["status"] == "incomplete" and "writing its files was interrupted" in man["reason"]


def test_a_full_disk_during_verify_is_one_line_and_a_failed_manifest(reported_run, tmp_path,
                                                                    monkeypatch, capsys):
    import drake_fxt.verification.report as report

    _, src = reported_run
    run = tmp_path / "run"
    shutil.copytree(src, run, ignore=shutil.ignore_patterns("verification"))

    def verify(res, out, **options):
        (Path(out) / "fig_a.png").write_text("a")
        (Path(out) / ".fig_b.png.abcd1234.tmp").write_text("half")
        raise OSError(errno.ENOSPC, "No space left on device", str(Path(out) / "fig_b.png"))

    monkeypatch.setattr(report, "verify", verify)
    rc = main(["verify", "--run", str(run), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and len(err.splitlines()) == 1 and "the disk is full" in err
    assert "written: fig_a.png" in err
    man = _manifest(run / "verification")
    assert man["status"] == "failed" and "the disk is full" in man["reason"]
    assert man["files"] == ["fig_a.png", "manifest.json"]
    assert _no_temp_files(run)


def test_a_full_disk_stops_compare_with_a_failed_manifest(tmp_path, monkeypatch, capsys):
    import drake_fxt.outputs as outputs

    _disk_full(outputs, "write_npz", monkeypatch)
    out = tmp_path / "cmp"
    rc = main(["compare", "--config", str(_short(tmp_path, 0.05)), "--controllers",
               "paper,pd_gravity", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and len(err.splitlines()) == 1 and "the disk is full" in err
    assert not (out / "pd_gravity").exists()  # stopped: the disk, not the controller
    top, run = _manifest(out), _manifest(out / "paper")
    assert top["status"] == "failed" and "the disk is full" in top["reason"]
    assert top["files"] == ["manifest.json", "paper/"]
    assert run["status"] == "failed" and "config.yaml" in run["files"]
    assert _no_temp_files(out)


def test_a_failed_manifest_is_written_in_place_when_nothing_else_fits(tmp_path, monkeypatch):
    import drake_fxt.io as dio

    out = tmp_path / "r"
    out.mkdir()
    writer = dio.FolderWriter(out, config_text="c")
    writer.manifest("incomplete", "started; the run has not finished", [])
    (out / "trajectory.npz").write_text("x")
    (out / ".fig01.png.abcd1234.tmp").write_text("half")
    _disk_full(dio, "write_bytes", monkeypatch, leave_temp=False)
    err = writer.failure(OSError(errno.ENOSPC, "No space left on device", "fig01.png"))
    assert "manifest.json says failed" in str(err)
    man = _manifest(out)
    assert man["status"] == "failed" and man["files"] == ["manifest.json", "trajectory.npz"]
    assert _no_temp_files(out)


# --------------------------------------------------------------------------- the model first


def _model_without_its_mesh(tmp_path):
    urdf = (Path(__file__).resolve().parents[1] / "drake_fxt" / "plant" / "models"
            / "three_link_arm.urdf").read_text()
    box = '<geometry><box size="0.12 0.12 0.1"/></geometry>'
    assert box in urdf
    (tmp_path / "arm.urdf").write_text(
        urdf.replace(box, '<geometry><mesh filename="meshes/base.obj"/></geometry>', 1))
    cfg = tmp_path / "arm.yaml"
    cfg.write_text(three_link_yaml("0.05", "kN: 0.2").replace(
        "package://drake_fxt/three_link_arm.urdf", "arm.urdf"))
    return cfg


@pytest.mark.parametrize("command", [["simulate"], ["verify"], ["compare", "--controllers",
                                                                "paper"]])
def test_a_missing_mesh_is_refused_before_any_folder_exists(tmp_path, monkeypatch, capsys,
                                                            command):
    cfg = _model_without_its_mesh(tmp_path)
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main([command[0], "--config", str(cfg), *command[1:], "--quiet"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and len(err.splitlines()) == 1 and "Traceback" not in err
    assert "meshes/base.obj" in err and "does not exist" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no runs/


@pytest.mark.parametrize("name", ["metrics.json", "fig03_s1.png"])
def test_force_refuses_to_overwrite_a_kept_file_under_a_name_it_writes(old_run, tmp_path,
                                                                        capsys, name):
    listed = set(_manifest(old_run)["files"])
    if name in listed:  # the old run's own file: make it one the manifest does not list
        man = _manifest(old_run)
        man["files"] = sorted(listed - {name})
        (old_run / "manifest.json").write_text(json.dumps(man))
    (old_run / name).write_text("the user's own file")
    before = _files(old_run)
    assert main(["simulate", "--config", str(_short(tmp_path)), "--out", str(old_run),
                 "--quiet", "--force"]) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and name in err and "nothing was deleted" in err
    assert _files(old_run) == before
    assert (old_run / name).read_text() == "the user's own file"

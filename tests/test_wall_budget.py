"""A wall-time budget for long runs: ``simulate(wall_budget=...)``, ``compare --wall-budget``.

A run stopped by its budget is ``incomplete`` with the simulated time it reached and a
reason that says so, for every implementation; what it logged until then is kept.
"""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from drake_fxt.cli import EXIT_INCOMPLETE, EXIT_USAGE, main
from drake_fxt.run import simulate


def with_t_final(cfg, t_final):
    return dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, t_final=t_final))


@pytest.mark.parametrize("implementation", ["fused", "compiled"])
def test_a_run_over_its_budget_stops_incomplete_with_the_time_reached(paper_config,
                                                                        implementation):
    cfg = with_t_final(paper_config, 20.0)  # the fixture is shared: replace, do not mutate
    cfg = dataclasses.replace(cfg, controller=dataclasses.replace(
        cfg.controller, implementation=implementation))
    res = simulate(cfg, wall_budget=0.05)
    assert res.status == "incomplete"
    assert 0.0 < res.t_end < 20.0
    assert res.reason == f"stopped by the wall-time budget of 0.05 s at t = {res.t_end:.6g} s"
    # what ran is logged: samples up to the time reached, none after it
    assert res.t[-1] <= res.t_end and res.t[-1] > res.t_end - 2 * cfg.output.log_period
    # the check is per step: the run stops soon after the budget
    assert res.wall_time < 0.05 + 0.5


def test_a_budget_that_is_not_reached_changes_nothing(paper_config):
    cfg = with_t_final(paper_config, 0.5)
    a, b = simulate(cfg), simulate(cfg, wall_budget=600.0)
    assert a.status == b.status == "complete"
    assert a.stats["num_derivative_evaluations"] == b.stats["num_derivative_evaluations"]
    np.testing.assert_array_equal(a.signals["z1"], b.signals["z1"])


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_a_bad_budget_is_an_error_naming_it(paper_config, bad):
    with pytest.raises(ValueError, match="wall_budget must be a positive number"):
        simulate(with_t_final(paper_config, 0.1), wall_budget=bad)


@pytest.mark.slow
def test_compare_wall_budget_rows_are_incomplete_with_the_reason(tmp_path, capsys):
    out = tmp_path / "cmp"
    main(["compare", "--controllers", "paper,pd_gravity", "--wall-budget", "0.05",
          "--set", "output.figure_formats=[]", "--out", str(out), "--quiet"])
    with open(out / "comparison.csv", newline="") as f:
        rows = {r["controller"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"paper", "pd_gravity"}
    for r in rows.values():
        assert r["status"] == "incomplete"
        assert r["reason"].startswith("stopped by the wall-time budget of 0.05 s at t = ")
    assert "stopped by the wall-time budget of 0.05 s" in (out / "comparison.md").read_text()
    assert "not complete: paper, pd_gravity" in capsys.readouterr().err


@pytest.mark.parametrize("bad", ["0", "-3", "nan"])
def test_compare_bad_wall_budget_exits_2_naming_the_option(tmp_path, capsys, bad):
    assert main(["compare", "--wall-budget", bad, "--out", str(tmp_path / "c")]) == EXIT_USAGE
    assert "--wall-budget: must be a positive number of seconds" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


@pytest.mark.slow
def test_ctrl_c_during_compare_stops_it_after_that_controller(tmp_path, monkeypatch, capsys):
    """simulate turns Ctrl-C into an incomplete result; compare must stop there too."""
    import drake_fxt.run as run

    real = run._advance

    def interrupt_midway(sim, monitor, t_final, *args):
        real(sim, monitor, 0.05, *args)  # some samples, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(run, "_advance", interrupt_midway)
    out = tmp_path / "cmp"
    rc = main(["compare", "--controllers", "paper,pd_gravity", "--set",
               "output.figure_formats=[]", "--out", str(out), "--quiet"])
    assert rc == EXIT_INCOMPLETE
    with open(out / "comparison.csv", newline="") as f:
        rows = {r["controller"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"paper"}  # pd_gravity did not run
    assert rows["paper"]["status"] == "incomplete"
    assert rows["paper"]["reason"].startswith("interrupted by the user at t = 0.05 s")
    assert not (out / "pd_gravity").exists()
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "incomplete" and man["reason"] == "interrupted by the user"


@pytest.mark.slow
def test_a_crawling_run_warns_once_whatever_quiet_says(tmp_path, monkeypatch, capsys):
    """Below the crawl rate over the window: one warning line, in the manifest too."""
    import json

    from drake_fxt import run as run_module
    from drake_fxt.cli import main

    # every run crawls: a window of zero closes at every step, and no rate reaches inf (a
    # 0.05 s window never closed where the whole run took less than that)
    monkeypatch.setattr(run_module, "CRAWL_RATE", math.inf)
    monkeypatch.setattr(run_module, "CRAWL_WINDOW", 0.0)
    out = tmp_path / "r"
    code = main(["simulate", "--set", "scenario.t_final=0.3", "--set", "output.figure_formats=[]",
                 "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 0
    lines = [x for x in err.splitlines() if "the run crawls at t = " in x]
    assert len(lines) == 1, err
    for part in ("simulated s per wall s", "would take", "Likely cause: stiff gains",
                 "drake-fxt tune", "--set scenario.t_final=2"):
        assert part in lines[0]
    man = json.loads((out / "manifest.json").read_text())
    assert sum("the run crawls" in w for w in man["warnings"]) == 1


def test_a_run_at_speed_does_not_warn(monkeypatch):
    from drake_fxt import run as run_module
    from drake_fxt.config import config_from_yaml_text

    monkeypatch.setattr(run_module, "CRAWL_WINDOW", 0.05)
    got = []
    res = run_module.simulate(config_from_yaml_text("scenario:\n  t_final: 0.3\n"),
                              on_warning=got.append)
    assert res.status == "complete" and got == [] and res.warnings == []
    # A window of zero closes at every step, and no finite rate reaches an infinite bar, so
    # the warning comes on any machine, however fast (CI's ran 0.3 s inside 0.05 s of wall).
    monkeypatch.setattr(run_module, "CRAWL_WINDOW", 0.0)
    monkeypatch.setattr(run_module, "CRAWL_RATE", math.inf)
    res = run_module.simulate(config_from_yaml_text("scenario:\n  t_final: 0.3\n"),
                              on_warning=got.append)
    assert len(got) == 1 and res.warnings == got


@pytest.mark.slow
def test_compare_shows_row_k_of_n_and_an_eta(tmp_path, capsys):
    out = tmp_path / "cmp"
    main(["compare", "--controllers", "paper,pd_gravity,computed_torque", "--wall-budget",
          "0.05", "--set", "output.figure_formats=[]", "--out", str(out)])
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("compare: row")]
    assert [x.split(",")[0] for x in lines] == ["compare: row 1 of 3", "compare: row 2 of 3",
                                                "compare: row 3 of 3"]
    assert "left)" not in lines[0]  # no estimate before a row has run
    assert "(last row " in lines[1] and " left)" in lines[2]


def test_an_evaluation_budget_stops_the_run_the_same_on_any_machine():
    from drake_fxt.config import config_from_yaml_text
    from drake_fxt.run import simulate

    cfg = config_from_yaml_text("scenario:\n  t_final: 1.0\n")
    runs = [simulate(cfg, evaluation_budget=400) for _ in range(2)]
    for res in runs:
        assert res.status == "incomplete"
        assert res.reason.startswith("stopped by the evaluation budget of 400 derivative "
                                     "evaluations at t = ")
        assert 400 <= res.stats["num_derivative_evaluations"] < 420  # checked at every step
    assert runs[0].t_end == runs[1].t_end  # a count, not a clock
    with pytest.raises(ValueError, match="evaluation_budget must be a positive integer"):
        simulate(cfg, evaluation_budget=0)

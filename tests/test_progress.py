"""Progress off a terminal: whole lines every tenth or ten seconds, no carriage returns."""

import io
import subprocess
import sys

import pytest

from drake_fxt import progress as progress_module
from drake_fxt.progress import PlainProgress, progress


def test_plain_progress_prints_a_line_per_tenth(monkeypatch):
    out = io.StringIO()
    bar = PlainProgress(20.0, unit="sim-s", desc="run", file=out)
    for _ in range(200):
        bar.update(0.1)
    bar.set_postfix_str("3 complete")
    bar.close()
    lines = out.getvalue().splitlines()
    assert 10 <= len(lines) <= 11 and "\r" not in out.getvalue()
    assert lines[0].startswith("run: 2/20 sim-s (10 %) after ")
    assert lines[-1].startswith("run: 20/20 sim-s (100 %)")


def test_plain_progress_prints_every_ten_seconds(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr(progress_module.time, "monotonic", lambda: clock[0])
    out = io.StringIO()
    bar = PlainProgress(1000.0, unit="case", file=out)
    for _ in range(5):
        clock[0] += 11.0
        bar.update(1)
    assert len(out.getvalue().splitlines()) == 5


def test_progress_is_plain_off_a_terminal():
    assert isinstance(progress(10, unit="case"), PlainProgress)  # pytest's stderr is no tty


@pytest.mark.slow
def test_simulate_off_a_terminal_writes_whole_lines(tmp_path):
    r = subprocess.run([sys.executable, "-m", "drake_fxt.cli", "simulate", "--set",
                        "scenario.t_final=2", "--set", "output.figure_formats=[]",
                        "--out", str(tmp_path / "r")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr
    lines = [x for x in r.stderr.splitlines() if "sim-s" in x]
    assert 2 <= len(lines) <= 12 and max(map(len, lines)) < 200

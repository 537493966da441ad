"""The README's Python example (your own plant) runs as written."""

import json
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _example() -> str:
    text = README.read_text()
    m = re.search(r"<!-- readme-example -->\n```python\n(.*?)```", text, re.S)
    assert m, "the README lost its marked Python example"
    return m.group(1)


def test_readme_example_runs_and_writes_a_run_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(_example(), "README example", "exec"), {"__name__": "readme_example"})
    out = capsys.readouterr().out
    assert out.startswith("complete ")
    run = tmp_path / "runs" / "my_three_link"
    man = json.loads((run / "manifest.json").read_text())
    assert man["status"] == "complete" and man["implementation"] == "compiled"
    assert man["model"]["rebuildable"] is False and man["model"]["n"] == 3
    metrics = json.loads((run / "metrics.json").read_text())
    assert len(metrics["max_abs_v"]) == 3
    # the folder reads back (the plant's n and joints come from the manifest)
    from drake_fxt.outputs import read_run
    from drake_fxt.plant import arm

    arm.PYTHON_ARMS.forget("my_three_link")  # as in a new process
    res = read_run(run)
    assert res.config.n == 3 and res.signals["q"].shape[1] == 3

"""The package's layering: every in-function import says why it is lazy; the CLI starts light."""

import ast
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "drake_fxt"
SOURCES = sorted(PACKAGE.rglob("*.py"))

#: The reasons an import may sit inside a function, as the comment ``# lazy: <reason>``
#: (on the import's line or the line above its block) starts.
REASONS = (
    "keeps --help fast",  # the CLI's commands import their modules when they run
    "optional",  # an optional extra (``[sweep]``: dask/distributed; ``[models]``; ...)
    "import cycle with",  # names the module that imports this one at its top
    "matplotlib only when drawing",  # run, sweep and verify processes load no matplotlib
)
def _function_imports(tree: ast.Module) -> list[ast.stmt]:
    found = []
    for f in ast.walk(tree):
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
            found += [n for n in ast.walk(f) if isinstance(n, (ast.Import, ast.ImportFrom))]
    return sorted(set(found), key=lambda n: n.lineno)


def _reason(lines: list[str], node: ast.stmt, ends: dict[int, ast.stmt]) -> str | None:
    """The ``# lazy:`` reason on ``node``'s line, or above the block of imports it is in."""
    while True:
        if "# lazy:" in lines[node.lineno - 1]:
            return lines[node.lineno - 1].split("# lazy:", 1)[1].strip()
        k = node.lineno - 1
        while k >= 1 and not lines[k - 1].strip():
            k -= 1
        if k in ends and ends[k].col_offset == node.col_offset:
            node = ends[k]  # the import above, in the same block
            continue
        above = lines[k - 1].strip() if k >= 1 else ""
        return above.split("# lazy:", 1)[1].strip() if above.startswith("# lazy:") else None


def unexplained_imports(sources: list[Path], root: Path = PACKAGE) -> list[str]:
    """``path:line: import`` of every in-function import without a documented reason."""
    bad = []
    for path in sources:
        rel = path.relative_to(root).as_posix()
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        imports = _function_imports(ast.parse(text))
        ends = {n.end_lineno: n for n in imports}
        for node in imports:
            reason = _reason(lines, node, ends)
            if reason is None or not reason.startswith(REASONS):
                bad.append(f"{rel}:{node.lineno}: {lines[node.lineno - 1].strip()}")
    return bad


def test_every_function_import_says_why_it_is_lazy():
    assert unexplained_imports(SOURCES) == []


def test_the_scan_finds_an_unexplained_import(tmp_path):
    pkg = tmp_path
    (pkg / "m.py").write_text(
        "def f():\n    # lazy: keeps --help fast\n    import json\n    import os\n\n"
        "    import re\n"
        "def g():\n    import math  # because\n"
        "def h():\n    import sys  # lazy: optional extra [x]\n",
        encoding="utf-8")
    assert unexplained_imports([pkg / "m.py"], pkg) == ["m.py:8: import math  # because"]


def test_importing_the_cli_loads_no_pydrake_or_matplotlib():
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", "import drake_fxt.cli"],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=60)
    assert done.returncode == 0, done.stderr
    loaded = {line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines()
              if line.startswith("import time:")}
    assert "drake_fxt.cli" in loaded
    assert {m for m in loaded if m.split(".")[0] in ("pydrake", "matplotlib")} == set()

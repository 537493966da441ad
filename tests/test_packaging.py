"""Packaging: declared dependencies and licence, CI, the pytest policy, no dead extension names."""

import ast
import re
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
#: Import name -> distribution name, where they differ.
DISTRIBUTION = {"pydrake": "drake", "yaml": "pyyaml"}


def _requirements(entries: list[str]) -> dict[str, str]:
    """``{distribution name: version specifier}`` of requirement strings."""
    out = {}
    for entry in entries:
        m = re.fullmatch(r"([A-Za-z0-9_.-]+)\s*(.*)", entry.split(";")[0].strip())
        out[m.group(1).lower()] = m.group(2).replace(" ", "")
    return out


DEPENDENCIES = _requirements(PYPROJECT["project"]["dependencies"])


def _third_party_imports() -> set[str]:
    """Top-level modules the package imports, other than itself and the standard library."""
    names = set()
    for path in (ROOT / "drake_fxt").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != "drake_fxt"}


def test_every_imported_package_is_a_dependency():
    imported = {DISTRIBUTION.get(n, n) for n in _third_party_imports()}
    assert "scipy" in imported  # the verifier's quad and solve_ivp
    assert imported - set(DEPENDENCIES) == set()


def test_dependencies_are_bounded_to_the_tested_range():
    # filterwarnings = error: an untested release's deprecation must not reach a fresh clone.
    for name, spec in DEPENDENCIES.items():
        assert re.search(r"<\d", spec) and re.search(r">=\d", spec), (name, spec)
    for name, spec in _requirements(PYPROJECT["project"]["optional-dependencies"]["test"]).items():
        assert re.search(r"<\d", spec), (name, spec)


def test_numpy_lower_bound_has_the_apis_used():
    source = "".join(p.read_text() for p in (ROOT / "drake_fxt").rglob("*.py"))
    lower = re.search(r">=(\d+)\.(\d+)", DEPENDENCIES["numpy"]).groups()
    if "np.trapezoid" in source:  # new in NumPy 2.0 (np.trapz before)
        assert tuple(map(int, lower)) >= (2, 0)


def test_the_declared_licence_file_exists():
    assert PYPROJECT["project"]["license"] == "BSD-3-Clause"
    assert PYPROJECT["project"]["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License\n")
    assert "the drake-fxt developers" in text
    assert "Neither the name of the copyright holder" in text  # the third clause


def test_ci_lints_before_the_readme_test_command():
    lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    readme = (ROOT / "README.md").read_text()
    test_command = re.search(r"Run the tests.*?```bash\n(.*?)\n```", readme, re.S).group(1)
    assert lines[-1] == test_command.strip() == "python -m pytest"
    assert lines[-2] == "python -m ruff check ."
    assert lines[0] == "set -euo pipefail"  # a lint failure stops the run


def test_pytest_turns_warnings_into_errors_and_xfails_are_strict():
    ini = PYPROJECT["tool"]["pytest"]["ini_options"]
    assert ini["xfail_strict"] is True
    assert ini["filterwarnings"][0] == "error"
    # every named ignore that follows carries its reason on the line above it
    block = re.search(r"filterwarnings = \[\n(.*?)\n\]", (ROOT / "pyproject.toml").read_text(),
                      re.S).group(1).splitlines()
    entries = [i for i, ln in enumerate(block) if ln.strip().startswith('"')]
    for i in entries[1:]:
        assert block[i - 1].strip().startswith("#"), block[i]


def test_every_name_the_extension_exports_is_used():
    from drake_fxt.compiled import require_extension

    ext = require_extension()
    source = "".join(p.read_text() for p in (ROOT / "drake_fxt").rglob("*.py"))
    unused = [name for name in dir(ext) if not name.startswith("_")
              and not re.search(rf"\.{name}\b", source)]
    assert unused == []

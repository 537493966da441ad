"""Packaging: every imported package is declared, NumPy's bound has the APIs used, and
the extension exports no dead names."""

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


class _Imports(ast.NodeVisitor):
    """Top-level modules imported by a module: at import time, or inside functions (lazily)."""

    def __init__(self) -> None:
        self.depth, self.eager, self.lazy = 0, set(), set()

    def visit_FunctionDef(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_AsyncFunctionDef = visit_FunctionDef

    def _add(self, name: str) -> None:
        (self.lazy if self.depth else self.eager).add(name.split(".")[0])

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level == 0 and node.module:
            self._add(node.module)


def _third_party_imports() -> tuple[set[str], set[str]]:
    """Distributions the package imports ``(at import time, only inside functions)``."""
    v = _Imports()
    for path in (ROOT / "drake_fxt").rglob("*.py"):
        v.visit(ast.parse(path.read_text()))

    def dists(names: set[str]) -> set[str]:
        return {DISTRIBUTION.get(n, n).replace("_", "-") for n in names
                if n not in sys.stdlib_module_names and n != "drake_fxt"}

    eager = dists(v.eager)
    return eager, dists(v.lazy) - eager


def test_every_imported_package_is_a_dependency():
    eager, lazy = _third_party_imports()
    assert "scipy" in eager  # the verifier's quad and solve_ivp, imported with the module
    assert eager - set(DEPENDENCIES) == set()
    # a package imported only inside a function may be an optional extra
    extras = set()
    for entries in PYPROJECT["project"]["optional-dependencies"].values():
        for entry in entries:
            m = re.match(r"([A-Za-z0-9_.-]+)(?:\[([^\]]*)\])?", entry.strip())
            extras.add(m.group(1).lower())
            if m.group(2):  # "dask[distributed]" also installs the distribution it names
                extras |= {x.strip().lower() for x in m.group(2).split(",")}
    assert lazy - set(DEPENDENCIES) - extras == set()


def test_numpy_lower_bound_has_the_apis_used():
    source = "".join(p.read_text() for p in (ROOT / "drake_fxt").rglob("*.py"))
    lower = re.search(r">=(\d+)\.(\d+)", DEPENDENCIES["numpy"]).groups()
    if "np.trapezoid" in source:  # new in NumPy 2.0 (np.trapz before)
        assert tuple(map(int, lower)) >= (2, 0)


def test_every_name_the_extension_exports_is_used():
    from drake_fxt.compiled import require_extension

    ext = require_extension()
    source = "".join(p.read_text() for p in (ROOT / "drake_fxt").rglob("*.py"))
    unused = [name for name in dir(ext) if not name.startswith("_")
              and not re.search(rf"\.{name}\b|[\"']{name}[\"']", source)]
    assert unused == []

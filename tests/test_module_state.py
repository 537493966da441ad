"""Source scans of drake_fxt: no module-level mutable state, one spelling of ``python://``."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "drake_fxt"
SOURCES = sorted(PACKAGE.rglob("*.py"))

#: Calls that make a mutable container.
_CONTAINER_CALLS = {"set", "dict", "list", "defaultdict", "Counter", "OrderedDict", "deque",
                    "bytearray"}
#: Methods that change a set, dict or list in place.
_MUTATORS = {"add", "append", "extend", "insert", "update", "setdefault", "pop", "popitem",
             "remove", "discard", "clear", "sort", "reverse", "__setitem__"}


def _is_container(value: ast.AST | None) -> bool:
    if isinstance(value, (ast.Dict, ast.List, ast.Set, ast.DictComp, ast.ListComp, ast.SetComp)):
        return True
    if isinstance(value, ast.Call):
        f = value.func
        name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
        return name in _CONTAINER_CALLS
    return False


def _module_containers(tree: ast.Module) -> set[str]:
    """Names bound at module level to a new set, dict or list."""
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Assign) and _is_container(node.value):
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        elif (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
              and _is_container(node.value)):
            names.add(node.target.id)
    return names


def _mutations(tree: ast.Module, names: set[str]) -> list[str]:
    """Where the module changes one of ``names`` in place, or rebinds a global."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Global):
            found += [f"line {node.lineno}: global {', '.join(node.names)}"]
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and isinstance(node.func.value, ast.Name) and node.func.value.id in names
              and node.func.attr in _MUTATORS):
            found.append(f"line {node.lineno}: {node.func.value.id}.{node.func.attr}(...)")
        elif (isinstance(node, ast.Subscript) and isinstance(node.ctx, (ast.Store, ast.Del))
              and isinstance(node.value, ast.Name) and node.value.id in names):
            found.append(f"line {node.lineno}: {node.value.id}[...] assigned or deleted")
        elif (isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name)
              and node.target.id in names):
            found.append(f"line {node.lineno}: {node.target.id} augmented")
    return found


def test_the_scan_finds_a_mutated_module_level_container():
    src = "_SEEN: set[str] = set()\nX = {}\n\ndef f(k):\n    _SEEN.add(k)\n    X[k] = 1\n"
    tree = ast.parse(src)
    assert _mutations(tree, _module_containers(tree)) == ["line 5: _SEEN.add(...)",
                                                          "line 6: X[...] assigned or deleted"]


def test_no_module_level_container_is_changed_at_run_time():
    bad = {}
    for path in SOURCES:
        tree = ast.parse(path.read_text(), str(path))
        if found := _mutations(tree, _module_containers(tree)):
            bad[str(path.relative_to(PACKAGE.parent))] = found
    assert bad == {}


def test_the_python_scheme_is_spelt_once():
    places = []
    for path in SOURCES:
        tree = ast.parse(path.read_text(), str(path))
        docstrings = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr)}
        places += [(str(path.relative_to(PACKAGE.parent)), n.lineno) for n in ast.walk(tree)
                   if isinstance(n, ast.Constant) and isinstance(n.value, str)
                   and "python://" in n.value and id(n) not in docstrings]
    assert len(places) == 1 and places[0][0] == "drake_fxt/plant/model.py", places

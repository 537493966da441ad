"""The controller registry: kinds from register(), entry points, and their errors.

Every test uses a fresh :class:`~drake_fxt.controllers.Registry`, never the
global one, and simulates installed plug-ins by replacing
``importlib.metadata.entry_points``.
"""

import dataclasses as dc
import sys
import types
from importlib import metadata

import pytest

from drake_fxt import controllers
from drake_fxt.controllers import (
    ENTRY_POINT_GROUP,
    ConfigError,
    Controller,
    Registry,
    per_joint,
)

# NOTE: no ``from __future__ import annotations``: the params below need real types.


@dc.dataclass
class GainParams:
    """A plug-in's params block: one per-joint gain."""

    kp: list[float] = per_joint(1.0)


def _make(plant, params):
    raise AssertionError("make is not called by the registry")


PLUGIN = Controller(params=GainParams, make=_make, description="a test plug-in")


def _module(monkeypatch, name: str, source: str = "", **attributes) -> types.ModuleType:
    """A module ``name`` in ``sys.modules`` for this test: ``source`` run, ``attributes`` set."""
    module = types.ModuleType(name)
    monkeypatch.setitem(sys.modules, name, module)
    exec(compile(source, f"{name}.py", "exec"), module.__dict__)
    module.__dict__.update(attributes)
    return module


@pytest.fixture()
def entry_points(monkeypatch):
    """Set the installed entry points: ``entry_points({name: "module:attr"})``."""
    controllers.kinds()  # the global registry reads the real ones first, never these

    def install(points: dict[str, str]) -> None:
        eps = [metadata.EntryPoint(name=k, value=v, group=ENTRY_POINT_GROUP)
               for k, v in points.items()]

        def fake(**select):
            assert select == {"group": ENTRY_POINT_GROUP}, select
            return eps

        monkeypatch.setattr(metadata, "entry_points", fake)

    return install


def test_register_twice_is_an_error_naming_both_sources():
    reg = Registry()
    reg.register("my_pd", PLUGIN, "my_script.py")
    with pytest.raises(ConfigError) as e:
        reg.register("my_pd", PLUGIN, "another_script.py")
    assert str(e.value) == ("controller kind 'my_pd' is provided twice: by my_script.py and "
                            "by another_script.py")
    assert reg.get("my_pd") is PLUGIN and reg.source("my_pd") == "my_script.py"


def test_register_refuses_a_non_identifier_kind_and_a_non_controller():
    reg = Registry()
    with pytest.raises(ConfigError, match="'my-pd': expected a Python identifier"):
        reg.register("my-pd", PLUGIN)
    with pytest.raises(ConfigError, match="expected a drake_fxt.controllers.Controller, got dict"):
        reg.register("my_pd", {"params": GainParams})
    assert reg.kinds() == ()


def test_params_with_string_annotations_are_refused_naming_the_future_import(monkeypatch):
    module = _module(monkeypatch, "fxt_test_future_params",
                     "from __future__ import annotations\n"
                     "import dataclasses\n\n"
                     "@dataclasses.dataclass\n"
                     "class Params:\n"
                     "    kp: float = 1.0\n")
    with pytest.raises(TypeError) as e:
        Controller(params=module.Params, make=_make)
    msg = str(e.value)
    assert "Params.kp has a string annotation" in msg
    assert "must not use `from __future__ import annotations`" in msg
    Controller(params=GainParams, make=_make)  # real annotations are accepted


def test_an_entry_point_registers_its_kind_naming_its_source(monkeypatch, entry_points):
    _module(monkeypatch, "fxt_test_plugin", CONTROLLER=PLUGIN)
    entry_points({"my_pd": "fxt_test_plugin:CONTROLLER"})
    reg = Registry()
    reg.register("builtin_like", Controller(params=GainParams, make=_make), "built-in (test)")
    assert reg.kinds() == ("builtin_like", "my_pd")
    assert reg.get("my_pd") is PLUGIN
    assert reg.source("my_pd") == "entry point my_pd = fxt_test_plugin:CONTROLLER"
    assert "my_pd" not in controllers.kinds()  # the global registry is untouched
    with pytest.raises(ConfigError) as e:  # an entry point and register() of one name
        reg.register("my_pd", PLUGIN, "my_script.py")
    assert "by entry point my_pd = fxt_test_plugin:CONTROLLER and by my_script.py" in str(e.value)


def test_an_unknown_kind_names_the_entry_points_kinds(monkeypatch, entry_points):
    _module(monkeypatch, "fxt_test_plugin", CONTROLLER=PLUGIN)
    entry_points({"my_pd": "fxt_test_plugin:CONTROLLER"})
    with pytest.raises(ConfigError) as e:
        Registry().get("nope")
    assert str(e.value).startswith("controller.kind: unknown kind 'nope'; the registered kinds "
                                   "are my_pd (a plug-in registers through the entry-point "
                                   f"group {ENTRY_POINT_GROUP})")


#: A plug-in module whose params use string annotations: its Controller(...) raises on import.
FUTURE_PLUGIN = """from __future__ import annotations
import dataclasses
from drake_fxt.controllers import Controller

@dataclasses.dataclass
class Params:
    kp: float = 1.0

CONTROLLER = Controller(params=Params, make=print)
"""


@pytest.mark.parametrize("value, error", [
    ("fxt_test_no_such_module:CONTROLLER", "ModuleNotFoundError: No module named "
                                           "'fxt_test_no_such_module'"),
    ("fxt_test_plugin:MISSING", "AttributeError"),
    ("fxt_test_future_plugin:CONTROLLER", "TypeError: Controller.params: Params.kp has a string "
                                          "annotation; pydrake's YAML loader needs the real "
                                          "types, so its module must not use `from __future__ "
                                          "import annotations`"),
], ids=["no-module", "no-attribute", "raises-on-import"])
def test_a_broken_entry_point_is_a_config_error_naming_it(monkeypatch, tmp_path, entry_points,
                                                          value, error):
    _module(monkeypatch, "fxt_test_plugin", CONTROLLER=PLUGIN)
    (tmp_path / "fxt_test_future_plugin.py").write_text(FUTURE_PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "fxt_test_future_plugin", raising=False)
    entry_points({"broken": value})
    with pytest.raises(ConfigError) as e:
        Registry().kinds()
    msg = str(e.value)
    assert msg.startswith(f"controller kind 'broken': entry point broken = {value} failed to "
                          f"load: "), msg
    assert error in msg and "\n" not in msg, msg


def test_an_entry_point_that_is_no_controller_is_a_config_error_naming_it(monkeypatch,
                                                                          entry_points):
    _module(monkeypatch, "fxt_test_plugin", CONTROLLER=PLUGIN, NOT_ONE={"params": GainParams})
    entry_points({"my_pd": "fxt_test_plugin:NOT_ONE"})
    with pytest.raises(ConfigError) as e:
        Registry().get("my_pd")
    assert str(e.value) == ("controller kind 'my_pd' from entry point my_pd = "
                            "fxt_test_plugin:NOT_ONE: expected a drake_fxt.controllers."
                            "Controller, got dict")

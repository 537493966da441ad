"""One built diagram, many cases: the controllers' gains live in the Context.

``ClosedLoop.for_config`` runs another block of gains on the same diagram; the
run must equal one on a loop built for that block, bit for bit, and the loop
must refuse what would need a new diagram.
"""

import numpy as np
import pytest

from drake_fxt.closed_loop import MakeClosedLoop
from drake_fxt.config import ConfigError, config_from_yaml_text, dump_config
from drake_fxt.run import simulate
from drake_fxt.sweep.engine import LoopCache, installed_version, run_case

BASE = "scenario:\n  t_final: {t}\ncontroller:\n  kind: {kind}\n  implementation: {impl}\n"
#: kind, implementation, a new block (YAML lines under controller.<kind>), run length
REUSABLE = {
    "paper-compiled": ("paper", "compiled", "    kN: 50.0\n    K1: [10.0, 12.0]\n"
                       "    rbf:\n      form: scaled\n", 0.2),
    "paper-reference": ("paper", "reference", "    kN: 50.0\n    Lambda1: [2.0, 3.0]\n", 0.02),
    "smc_boundary_layer": ("smc_boundary_layer", "auto",
                           "    K: [12.0, 14.0]\n    boundary_layer: 0.05\n", 0.2),
    "rbf_smc": ("rbf_smc", "auto", "    Kv: [25.0, 20.0]\n    eta: [2.0, 4.0]\n", 0.05),
}


def _cfg(kind, impl, t, block=""):
    text = BASE.format(t=t, kind=kind, impl=impl)
    if block:
        text += f"  {kind}:\n{block}"
    return config_from_yaml_text(text)


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow)
                                  if REUSABLE[c][1] == "reference" else c for c in REUSABLE])
def test_a_reused_loop_runs_the_new_gains_bit_for_bit(case):
    kind, impl, block, t = REUSABLE[case]
    old, new = _cfg(kind, impl, t), _cfg(kind, impl, t, block)
    loop = MakeClosedLoop(old)
    reused = simulate(new, loop=loop.for_config(new))
    fresh = simulate(new)
    again = simulate(old, loop=loop)  # the old loop keeps its own gains
    assert reused.status == fresh.status == again.status == "complete"
    for name in ("q", "qdot", "v", "s"):
        np.testing.assert_array_equal(reused.signals[name], fresh.signals[name])
    assert np.max(np.abs(reused.signals["v"]
                         - again.signals["v"])) > 1e-3
    np.testing.assert_array_equal(again.signals["q"],
                                  simulate(old).signals["q"])


@pytest.mark.parametrize(("kind", "impl", "change", "message"), [
    ("paper", "fused", "  paper:\n    kN: 50.0\n",
     "implementation fused: the loop binds its gains"),
    ("pd_gravity", "auto", "  pd_gravity:\n    kp: [100.0, 100.0]\n",
     "controller.kind pd_gravity: its gains are bound"),
    ("computed_torque", "auto", "  computed_torque:\n    kp: [100.0, 100.0]\n",
     "controller.kind computed_torque: its gains are bound"),
    ("paper", "compiled", "  paper:\n    ablation:\n      auxiliary: false\n",
     r"params.ablation.auxiliary: False needs a new Diagram"),
    ("paper", "compiled", "  paper:\n    rbf_centers: [-1.0, 0.0, 1.0]\n",
     "the number of rbf_centers need a new Diagram"),
    ("rbf_smc", "auto", "  rbf_smc:\n    rbf_centers: [-1.0, -0.4, 0.0, 0.5, 1.0]\n",
     r"params.rbf_centers: .* needs a new Diagram"),
])
def test_what_needs_a_new_diagram_is_refused_naming_it(kind, impl, change, message):
    old = _cfg(kind, impl, 0.1)
    new = config_from_yaml_text(BASE.format(t=0.1, kind=kind, impl=impl) + change)
    loop = MakeClosedLoop(old)
    with pytest.raises(ConfigError, match=message):
        loop.for_config(new)


def test_a_key_outside_the_gains_is_refused_naming_it():
    old = _cfg("paper", "compiled", 0.1)
    loop = MakeClosedLoop(old)
    text = dump_config(old).replace("q0: [1.4, 0.8]", "q0: [1.0, 0.5]")
    with pytest.raises(ConfigError, match="scenario.q0: differs from the built loop's"):
        loop.for_config(config_from_yaml_text(text))
    # the envelope and the simulator are gains of the run, not of the diagram
    text = dump_config(old).replace("accuracy: 0.001", "accuracy: 0.002")
    assert loop.for_config(config_from_yaml_text(text)).config.simulator.accuracy == 0.002


@pytest.mark.slow
def test_the_case_process_cache_reuses_the_diagram_for_a_gain_sweep():
    first = dump_config(_cfg("paper", "compiled", 0.1))
    second = dump_config(_cfg("paper", "compiled", 0.1, "    kN: 50.0\n"))
    other_arm = dump_config(_cfg("paper", "compiled", 0.1)).replace("q0: [1.4, 0.8]",
                                                                     "q0: [1.3, 0.8]")
    version = installed_version()
    cache = LoopCache()
    runs = [run_case(text, False, version, cache=cache) for text in (first, second, other_arm)]
    assert [r["reused"] for r in runs] == [False, True, False]
    alone = run_case(second, False, version)
    timing = ("wall_time_s", "realtime_ratio")

    def measured(run):
        return {k: v for k, v in run["metrics"].items() if k not in timing}

    assert alone["reused"] is False and measured(runs[1]) == measured(alone)
    assert measured(runs[1]) != measured(runs[0])

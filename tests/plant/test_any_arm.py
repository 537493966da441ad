"""Issue 10: any arm from a model file, n from the model, one interface for every implementation."""

import dataclasses
import json

import numpy as np
import pytest
from _helpers import three_link_yaml

from drake_fxt.cli import EXIT_OK, EXIT_USAGE, main
from drake_fxt.closed_loop import make_closed_loop
from drake_fxt.config import ConfigError, choose_implementation, config_from_yaml_text
from drake_fxt.run import simulate

THREE = three_link_yaml(t_final="0.3", controller="kN: 0.2")


@pytest.fixture(scope="module")
def three():
    return config_from_yaml_text(THREE)


def test_n_comes_from_the_model_and_lists_are_broadcast(three):
    assert three.n == 3 and three.arm.joint_names == ("joint1", "joint2", "joint3")
    c = three.controller.params
    assert c.Lambda1 == [5.0] * 3 and c.H1 == [10.0] * 3  # given once / the paper's equal values
    assert three.scenario.qdot0 == [0.0] * 3 and three.scenario.plant_mismatch.link_mass_scale \
        == [1.0] * 3
    np.testing.assert_array_equal(three.u_max(), [80.0, 40.0, 15.0])  # the URDF's <transmission>s


@pytest.mark.parametrize("change, field, words", [
    ("scenario:\n  q0: [0.5, 0.3]\n", "scenario.q0", "2 values, but model three_link_arm.urdf "
                                                     "has 3 controlled joints"),
    ("controller:\n  M0: null\n", "controller.paper.M0", "not given, and the default [2.0, 4.0] "
                                                          "is for the paper's 2-joint arm"),
    ("scenario:\n  q_desired: {offset: null}\n", "scenario.q_desired.offset", "not given"),
    ("controller:\n  implementation: fused\n", "controller.implementation",
     "the closed-form arm needs 2 joints"),
])
def test_n_joint_errors_name_the_field_and_the_model(change, field, words):
    import yaml

    base = yaml.safe_load(THREE)
    for section, values in yaml.safe_load(change).items():
        for key, val in values.items():
            if val is None:
                base[section].pop(key)
            elif isinstance(val, dict) and isinstance(base[section].get(key), dict):
                for k, v in val.items():
                    if v is None:
                        base[section][key].pop(k)
            else:
                base[section][key] = val
    with pytest.raises(ConfigError) as e:
        config_from_yaml_text(yaml.safe_dump(base))
    assert str(e.value).startswith(field) and words in str(e.value)


def test_a_model_problem_is_a_config_error_when_it_loads(tmp_path):
    with pytest.raises(ConfigError, match=r"^scenario\.model\.file: .*nope\.urdf"):
        config_from_yaml_text("scenario:\n  model: {file: nope.urdf}\n", base_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"^scenario\.model\.joints"):
        config_from_yaml_text(THREE.replace("three_link_arm.urdf}",
                                            "three_link_arm.urdf, joints: [elbow]}"))


def test_paper_arm_defaults_and_its_gravity():
    cfg = config_from_yaml_text("scenario:\n  t_final: 1.0\n")
    assert cfg.n == 2 and cfg.scenario.model.gravity == [0.0, 0.0, -9.8]
    assert choose_implementation(cfg)[0] == "fused"
    other = config_from_yaml_text(THREE)
    assert other.scenario.model.gravity == []  # another file without gravity: Drake's
    assert choose_implementation(other)[0] == "compiled"


def test_a_run_folder_of_the_previous_version_still_loads(tmp_path):
    # config.yaml as the previous release wrote it: no model block, implementation fused
    old = ("scenario:\n  t_final: 20.0\n  q0: [1.4, 0.8]\n  qdot0: [0.0, 0.0]\n"
           "  u_max: [50.0]\n  plant_mismatch:\n    link_mass_scale: [1.0, 1.0]\n"
           "    payload_mass: 0.0\ncontroller:\n  implementation: fused\n")
    cfg = config_from_yaml_text(old)
    assert cfg.n == 2 and choose_implementation(cfg) == ("fused", "fused (as configured)")


@pytest.mark.parametrize("implementation",
                         ["compiled", pytest.param("reference", marks=pytest.mark.slow)])
def test_every_implementation_runs_the_three_link_arm_with_one_interface(three, implementation):
    # the per-equation reference runs 0.1 s of the 0.3 s: its start alone took 15 s
    t_final = {"compiled": 0.3, "reference": 0.1}[implementation]
    cfg = dataclasses.replace(
        three, controller=dataclasses.replace(three.controller, implementation=implementation),
        scenario=dataclasses.replace(three.scenario, t_final=t_final))
    loop = make_closed_loop(cfg)
    assert loop.n == 3 and loop.implementation == implementation
    res = simulate(cfg, loop=loop)
    assert res.status == "complete", res.reason
    samples = round(t_final / cfg.output.log_period) + 1
    assert res.signals["q"].shape == (samples, 3) and res.signals["hbar"].shape == (samples, 3)
    u, v = res.signals["u"], res.signals["v"]
    np.testing.assert_array_equal(u, np.clip(v, -cfg.u_max(), cfg.u_max()))


def test_the_plant_does_not_clamp_at_the_model_limits(three):
    loop = make_closed_loop(three)
    plant = loop.systems["plant"]
    assert all(np.isinf(plant.get_joint_actuator(i).effort_limit())
               for i in plant.GetJointActuatorIndices())


def _with_waypoints(times, positions):
    import yaml

    base = yaml.safe_load(THREE)
    base["scenario"]["q_desired"] = {"waypoints": {"times": times, "positions": positions}}
    return yaml.safe_dump(base)


def test_waypoints_drive_the_loop_through_a_trajectory_source():
    cfg = config_from_yaml_text(_with_waypoints([0.0, 0.2], [[0.5, 0.3, 0.2], [0.6, 0.35, 0.2]]))
    assert cfg.scenario.q_desired.uses_waypoints
    res = simulate(cfg)
    assert res.status == "complete", res.reason
    qd = res.signals["q_des"]
    np.testing.assert_allclose(qd[0], [0.5, 0.3, 0.2], atol=1e-12)
    np.testing.assert_allclose(qd[-1], [0.6, 0.35, 0.2], atol=1e-12)  # held after t = 0.2
    np.testing.assert_allclose(res.signals["qdot_des"][-1], 0.0, atol=1e-12)
    assert np.ptp(qd[:, 0]) > 0.09  # it moved


def test_a_q0_outside_the_envelope_of_the_waypoints_is_refused():
    with pytest.raises(ConfigError, match=r"scenario\.q0\[0\].*envelope"):
        config_from_yaml_text(_with_waypoints([0.0], [[2.5, 0.3, 0.2]]))


@pytest.mark.slow
def test_simulate_config_from_a_urdf_with_u_max_model(tmp_path):
    cfg_file = tmp_path / "arm.yaml"
    cfg_file.write_text(THREE.replace("t_final: 0.3", "t_final: 0.2"))
    out = tmp_path / "run"
    assert main(["simulate", "--config", str(cfg_file), "--out", str(out), "--quiet"]) == EXIT_OK
    man = json.loads((out / "manifest.json").read_text())
    assert man["implementation"] == "compiled" and "auto" in man["implementation_reason"]
    assert man["model"]["n"] == 3 and len(man["model"]["sha256"]) == 64
    assert man["model"]["effort_limits"] == [80.0, 40.0, 15.0]
    # the written config loads from anywhere: the model is a package URI or absolute path
    again = config_from_yaml_text((out / "config.yaml").read_text(), base_dir="/")
    assert again.n == 3 and again.u_max().tolist() == [80.0, 40.0, 15.0]


def test_config_list_and_shipped_names(capsys):
    assert main(["config", "--list"]) == EXIT_OK
    assert "paper" in capsys.readouterr().out
    assert main(["config", "nope"]) == EXIT_USAGE
    assert "shipped configs: " in capsys.readouterr().err


def test_mismatch_on_any_model_is_stated(three):
    from drake_fxt.compare import mismatch_text, with_mismatch

    m = with_mismatch(three)
    assert m.scenario.plant_mismatch.link_mass_scale == [1.1] * 3
    text = mismatch_text(three)
    assert "3 controlled joints" in text and "'tip'" in text and "three_link_arm.urdf" in text


def test_sweep_feasibility_uses_the_models_gravity():
    # 3-link arm held horizontal (q_d = 0): g (m1 l1/2 + m2 (l1 + l2/2) + m3 (l1 + l2 + l3/2))
    # and so on, with the URDF's masses 3, 2, 1 kg and lengths 0.6, 0.5, 0.4 m, g = 9.81.
    import yaml

    from drake_fxt.sweep.feasibility import gravity_margin

    base = yaml.safe_load(THREE)
    base["scenario"].update(q0=0.0, q_desired={"offset": 0.0, "cos_amplitude": 0.0,
                                               "sin_amplitude": 0.0, "frequency": 1.0})
    cfg = config_from_yaml_text(yaml.safe_dump(base))
    g = 9.81
    hand = g * np.array([3 * 0.3 + 2 * 0.85 + 1 * 1.3, 2 * 0.25 + 1 * 0.7, 1 * 0.2])
    m = gravity_margin(cfg)
    np.testing.assert_allclose(m.peak_gravity, hand, rtol=1e-9)
    np.testing.assert_allclose(m.per_joint, [80.0, 40.0, 15.0] - hand, rtol=1e-9)


@pytest.mark.slow
def test_compare_leaves_out_what_cannot_run_at_this_n_and_says_why(tmp_path):
    from drake_fxt.compare import compare, left_out, variant

    # rbf_smc's own RBF keys: its widths differ per joint by default, so they are given
    three = config_from_yaml_text(three_link_yaml(t_final="0.3",
                                                  controller="kN: 0.2, rbf_smc: {eta: 3.0}"))
    assert left_out(variant(three, "rbf_smc")) is None  # 5^6 nodes: at the cap
    blocks = dict(three.controller.blocks)
    blocks["rbf_smc"] = dataclasses.replace(blocks["rbf_smc"],
                                            rbf_centers=[-1.0, -0.6, -0.2, 0.2, 0.6, 1.0])
    six = dataclasses.replace(three, controller=dataclasses.replace(three.controller,
                                                                    blocks=blocks))
    why = left_out(variant(six, "rbf_smc"))
    assert "46656" in why and "n = 3" in why
    assert left_out(variant(six, "pd_gravity")) is None
    short = dataclasses.replace(six, scenario=dataclasses.replace(six.scenario, t_final=0.05))
    rows = compare(short, ["pd_gravity", "rbf_smc"], tmp_path / "cmp")
    by = {r["controller"]: r for r in rows}
    assert by["rbf_smc"]["status"] == "left out" and "46656" in by["rbf_smc"]["reason"]
    assert by["pd_gravity"]["status"] == "complete"
    assert "46656" in (tmp_path / "cmp" / "comparison.md").read_text()


def test_a_shipped_name_is_found_beside_a_folder_of_that_name(tmp_path, monkeypatch):
    from drake_fxt.names import find_config

    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper").mkdir()  # a folder, e.g. a run folder, is not a config file
    assert find_config("paper").name == "paper.yaml"
    (tmp_path / "paper2").write_text("scenario: {t_final: 1.0}\n")
    assert find_config("paper2").resolve() == tmp_path / "paper2"  # a file wins


@pytest.mark.slow
def test_short_runs_are_judged_on_their_second_half(three):
    from drake_fxt.metrics import compute_metrics, window_start

    assert window_start(20.0) == 5.0 and window_start(5.0) == 2.5  # the paper's run keeps [5, 20]
    res = simulate(three)  # 0.3 s
    m = compute_metrics(res)
    assert m["window"] == [0.15, 0.3]
    late = res.t >= 0.15
    np.testing.assert_allclose(m["max_abs_z1_window"], np.abs(res.signals["z1"][late]).max(0))

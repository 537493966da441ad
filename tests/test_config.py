import numpy as np
import pytest

from drake_fxt.config import Config, ConfigError, config_from_yaml_text, dump_config, load_config


def test_shipped_paper_config_equals_the_defaults(paper_config):
    assert dump_config(paper_config) == dump_config(Config())


def test_paper_values(paper_config):
    c, s = paper_config.controller, paper_config.scenario
    assert (c.m1, c.n1, c.p1, c.q1, c.m2, c.n2, c.p2, c.q2, c.m3, c.n3, c.p3, c.q3) == (
        21, 17, 11, 17, 23, 17, 17, 23, 37, 29, 31, 33)
    assert c.M0 == [2.0, 4.0] and c.Lambda1 == [5.0, 3.0] and c.Lambda2 == [5.0, 4.0]
    assert c.k1 == [1.0, 0.8] and c.k2 == [0.8, 1.0] and c.eta == [3.0, 5.0]
    assert (c.mu, c.kN, c.kd, c.r1, c.r2, c.r3, c.r4, c.U) == (0.1, 5, 15, 3, 3, 0.9, 0.9, 0)
    assert s.t_final == 20.0 and s.q0 == [1.4, 0.8] and s.u_max == [50.0]
    assert paper_config.output.log_period == 0.001
    np.testing.assert_array_equal(paper_config.u_max(), [50.0, 50.0])


def test_round_trip(paper_config):
    again = config_from_yaml_text(dump_config(paper_config))
    assert dump_config(again) == dump_config(paper_config)


def test_partial_config_takes_defaults_and_scalar_or_list_u_max():
    cfg = config_from_yaml_text("scenario:\n  t_final: 2.0\n  u_max: 30\n")
    assert cfg.scenario.t_final == 2.0 and cfg.controller.kN == 5.0
    np.testing.assert_array_equal(cfg.u_max(), [30.0, 30.0])
    cfg = config_from_yaml_text("scenario:\n  u_max: [30, 60]\n")
    np.testing.assert_array_equal(cfg.u_max(), [30.0, 60.0])


def test_simulator_section_is_drakes_simulator_config():
    cfg = config_from_yaml_text("simulator:\n  integration_scheme: runge_kutta5\n"
                                "  accuracy: 1.0e-6\n  use_error_control: true\n")
    assert type(cfg.simulator).__name__ == "SimulatorConfig"
    assert cfg.simulator.integration_scheme == "runge_kutta5" and cfg.simulator.accuracy == 1e-6


@pytest.mark.parametrize("text, field, hint", [
    ("scenario:\n  tfinal: 3\n", "scenario.tfinal", "valid keys"),
    ("bogus: 1\n", "bogus", "valid keys"),
    ("scenario:\n  q_desired:\n    offst: [1]\n", "scenario.q_desired.offst", "offset"),
    ("simulator:\n  acuracy: 1\n", "simulator.acuracy", "accuracy"),
    ("controller:\n  mu: fast\n", "controller.mu", "expected a number"),
    ("controller:\n  mu: null\n", "controller.mu", "expected a number"),
    ("controller:\n  m1: 21.5\n", "controller.m1", "expected an integer"),
    ("controller:\n  kind: 3\n", "controller.kind", "expected a string"),
    ("controller:\n  ablation:\n    adaptation: 3\n", "controller.ablation.adaptation",
     "true or false"),
    ("simulator:\n  use_error_control: 3\n", "simulator.use_error_control", "true or false"),
    ("simulator:\n  accuracy: fine\n", "simulator.accuracy", "expected a number"),
    ("scenario:\n  q0: [1.4, x]\n", "scenario.q0[1]", "expected a number"),
    ("controller:\n  computed_torque:\n    kp: [1, null]\n", "controller.computed_torque.kp[1]",
     "expected a number"),
    # a list where a scalar belongs, and a scalar (or a string Drake would split) for a list
    ("scenario:\n  t_final: [1.0]\n", "scenario.t_final", "expected a number"),
    ("simulator:\n  max_step_size: [0.01]\n", "simulator.max_step_size", "expected a number"),
    ("controller:\n  rbf_smc:\n    Gamma: [1]\n", "controller.rbf_smc.Gamma", "expected a number"),
    ("scenario:\n  q0: '14'\n", "scenario.q0", "a number or a list of numbers"),
    ("scenario:\n  q_desired:\n    offset: x\n", "scenario.q_desired.offset",
     "a number or a list of numbers"),
    ("controller:\n  K1: {a: 1}\n", "controller.K1", "a list of numbers"),
    ("scenario:\n  u_max: x\n", "scenario.u_max", "a number or a list of numbers"),
    ("scenario:\n  u_max: [30, x]\n", "scenario.u_max[1]", "expected a number"),
    ("scenario:\n  q0: []\n", "scenario.q0", "0 values, but model two_link_arm.sdf has 2"),
    # the field that is wrong is named, with the model's n (issue 10)
    ("scenario:\n  q0: [1.4, 0.8, 0.1]\n", "scenario.q0",
     "3 values, but model two_link_arm.sdf has 2 controlled joints"),
    ("controller:\n  K1: [8, 8, 8]\n", "controller.K1", "give 2 values"),
    ("scenario:\n  u_max: model\n", "scenario.u_max", "no effort limit for joint(s) joint1"),
    ("controller:\n  K1: [8, 0]\n", "controller.K1", "> 0"),
    ("controller:\n  kd: -1\n", "controller.kd", "> 0"),
    ("scenario:\n  u_max: 0\n", "scenario.u_max", "> 0"),
    ("scenario:\n  t_final: 0\n", "scenario.t_final", "> 0"),
    ("output:\n  log_period: 0\n", "output.log_period", "> 0"),
    ("controller:\n  U: -1\n", "controller.U", ">= 0"),
    ("controller:\n  m1: 20\n", "controller.m1", "odd"),
    ("controller:\n  m2: 15\n", "controller.m2", "m > n"),
    ("controller:\n  p3: 35\n", "controller.p3", "p < q"),
    ("controller:\n  sigma_inf: [2, 0.02]\n", "controller.sigma0", "sigma_inf"),
    ("scenario:\n  q0: [2.5, 0.8]\n", "scenario.q0[0]", "envelope"),
    ("scenario:\n  q0: [1.4, -1.0]\n", "scenario.q0[1]", "envelope"),
    ("simulator:\n  integration_scheme: rk4\n", "simulator.integration_scheme", "runge_kutta3"),
    ("simulator:\n  max_step_size: -1\n", "simulator.max_step_size", "> 0"),
    ("simulator:\n  integration_scheme: cenic\ncontroller:\n  implementation: fused\n",
     "controller.implementation", "cenic needs the diagram's MultibodyPlant"),
    # fields that once skipped the finiteness check
    ("controller:\n  smc_boundary_layer:\n    boundary_layer: .inf\n",
     "controller.smc_boundary_layer.boundary_layer", "finite number > 0"),
    ("simulator:\n  max_step_size: .nan\n", "simulator.max_step_size", "finite number > 0"),
    ("simulator:\n  accuracy: .inf\n", "simulator.accuracy", "finite number > 0"),
    ("simulator:\n  target_realtime_rate: -1\n", "simulator.target_realtime_rate",
     "finite number >= 0"),
    ("simulator:\n  target_realtime_rate: .inf\n", "simulator.target_realtime_rate",
     "finite number >= 0"),
    ("scenario:\n  disturbance_amplitude: .nan\n", "scenario.disturbance_amplitude", "finite"),
    ("scenario: [1, 2]\n", "scenario", "mapping with the keys model, t_final"),
    ("scenario:\n", "scenario", "mapping"),
    ("controller:\n  ablation: 3\n", "controller.ablation", "mapping with the keys auxiliary"),
    ("42\n", "config", "mapping with the keys scenario"),
    ("scenario: {q0: [1, 2}\n", "config text, line 1, column 21", "not valid YAML"),
])
def test_bad_input_names_the_field(text, field, hint):
    with pytest.raises(ConfigError) as e:
        config_from_yaml_text(text)
    msg = str(e.value)
    assert msg.startswith(field + ":"), msg
    assert hint in msg, msg


def test_unknown_key_lists_the_valid_keys():
    with pytest.raises(ConfigError) as e:
        config_from_yaml_text("simulator:\n  acuracy: 1\n")
    keys = str(e.value).split("valid keys here are ")[1].split(", ")
    assert keys == ["integration_scheme", "max_step_size", "accuracy", "use_error_control",
                    "start_time", "target_realtime_rate", "publish_every_time_step"]


@pytest.mark.parametrize("text", ["", "\n", "# only a comment\n"])
def test_empty_config_file_is_an_error_naming_the_file(tmp_path, text):
    path = tmp_path / "blank.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(path)
    assert str(e.value) == (f"config file {str(path)!r} is empty; give at least one key, "
                            "or omit --config for the defaults")


def test_yaml_syntax_error_names_the_file_line_and_column(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("scenario:\n  t_final: 2.0\n  q0: [1.4, 0.8\ncontroller:\n  mu: 0.1\n")
    with pytest.raises(ConfigError) as e:
        load_config(path)
    msg = str(e.value)
    assert msg.startswith(f"config file {str(path)!r}, line 4, column 11: not valid YAML: "), msg
    assert "<unicode string>" not in msg and "line 3, column 7" in msg  # where the list opened


def test_u_max_one_value_dumps_as_a_scalar_and_round_trips():
    from drake_fxt.config import paper_config_path

    assert "\n  u_max: 50.0 " in paper_config_path().read_text()  # what `drake-fxt config` prints
    assert "\n  u_max: 50.0\n" in dump_config(load_config())
    for text, want in (("scenario:\n  u_max: 30\n", [30.0]),
                       ("scenario:\n  u_max: [30]\n", [30.0]),
                       ("scenario:\n  u_max: [30, 60]\n", [30.0, 60.0])):
        cfg = config_from_yaml_text(text)
        assert cfg.scenario.u_max == want
        again = config_from_yaml_text(dump_config(cfg))
        assert again.scenario.u_max == want and dump_config(again) == dump_config(cfg)
    assert "\n  u_max: [30.0, 60.0]\n" in dump_config(cfg)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_config(tmp_path / "nope.yaml")


def test_config_name_comes_from_file_name(tmp_path):
    from drake_fxt.config import config_name

    assert config_name(tmp_path / "short_case.yaml") == "short_case"
    assert config_name(None) == "paper"

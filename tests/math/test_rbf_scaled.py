"""The scaled RBF regressor (``controller.paper.rbf.form: scaled``): math, config keys, warning.

docs/paper-notes.md ("The RBF term for n joints") derives the form; these tests
check what that derivation relies on: the scaled phi^T phi is the paper's
network on a rescaled grid divided by a constant, lies in (0, 1] for any n,
and on a model without limits it is the paper's regressor over a constant, so
that kN times that constant gives the paper's run.
"""

import logging

import numpy as np
import pytest
from _helpers import fresh_log_once, three_link_yaml

from drake_fxt.config import ConfigError, config_from_yaml_text, dump_config
from drake_fxt.controllers.paper import control_params
from drake_fxt.controllers.paper.prepare import rbf_start_gain as start_gain
from drake_fxt.math.control import controller_signals
from drake_fxt.math.rbf import (
    FALLBACK_HALF_RANGE,
    rbf_factor,
    rbf_factor_max,
    rbf_grid,
    rbf_sq_norm,
    resolve_input_ranges,
    scaled_input_map,
)

CENTRES = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
#: The logger of the paper block's load-time messages.
LOGGER = start_gain.__module__

THREE = three_link_yaml(t_final="0.05", controller="kN: KN, rbf: RBF")


def _three(kn: float = 0.2, rbf: str = "{}"):
    return config_from_yaml_text(THREE.replace("KN", str(kn)).replace("RBF", rbf))


@pytest.fixture(autouse=True)
def _fresh_log(monkeypatch):
    """Each test sees the once-per-process messages afresh."""
    fresh_log_once(monkeypatch, LOGGER)


# ---------------------------------------------------------------------------
# The math


@pytest.mark.parametrize("centres", [CENTRES, [-1.0, 0.2, 0.3, 1.5], [0.4]])
@pytest.mark.parametrize("eta", [0.05, 0.3, 1.0, 3.0, 5.0, 20.0])
def test_factor_max_is_the_maximum_over_the_real_line(centres, eta):
    c = np.asarray(centres)
    x = np.linspace(c.min() - 2.0, c.max() + 2.0, 400_001)
    best = x[np.argmax(rbf_factor(x, c, eta))]
    x = np.linspace(best - 2e-5, best + 2e-5, 400_001)  # then around the best point, 1e-10 apart
    dense = float(np.max(rbf_factor(x, c, eta)))
    got = float(rbf_factor_max(c, eta)[0])
    assert dense * (1.0 - 1e-15) <= got <= dense * (1.0 + 1e-13)


def _anisotropic_bruteforce(Z, centres, eta, lower, upper, vmax):
    """sum_j phi_j^2 over the grid xi = m + r c of Gaussians with widths r_k eta, / S_max^d."""
    offset, half = scaled_input_map(lower, upper, vmax)
    xi = offset + half * rbf_grid(centres, Z.size)
    phi = np.exp(-np.sum(((Z - xi) / (half * eta)) ** 2, axis=1))
    return float(phi @ phi) / float(rbf_factor_max(centres, eta)[0]) ** Z.size


@pytest.mark.parametrize("n", [1, 2])
def test_scaled_form_is_a_gaussian_network_on_the_scaled_grid_over_a_constant(n, rng):
    for _ in range(5):
        lower = rng.uniform(-3.0, 0.0, n)
        upper = lower + rng.uniform(0.2, 5.0, n)
        vmax = rng.uniform(0.5, 10.0, n)
        offset, half = scaled_input_map(lower, upper, vmax)
        Z = offset + half * rng.uniform(-1.5, 1.5, 2 * n)
        eta = rng.uniform(0.5, 5.0)
        got = rbf_sq_norm(Z, CENTRES, eta, offset, half, rbf_factor_max(CENTRES, eta))
        assert got == pytest.approx(
            _anisotropic_bruteforce(Z, CENTRES, eta, lower, upper, vmax), rel=1e-12)


@pytest.mark.parametrize("n", [2, 3, 7])
def test_scaled_form_lies_in_zero_one_for_any_n(n, rng):
    """<= 1 everywhere, 1 at the factors' argmax, >= rho^(2n) inside the ranges."""
    eta = np.array([3.0, 5.0, 1.0, 3.0, 5.0, 1.0, 3.0][:n])
    fmax = rbf_factor_max(CENTRES, eta)
    lower = rng.uniform(-3.0, 0.0, n)
    offset, half = scaled_input_map(lower, lower + rng.uniform(0.2, 5.0, n),
                                    rng.uniform(0.5, 10.0, n))
    for _ in range(50):
        Z = offset + half * rng.uniform(-4.0, 4.0, 2 * n)
        assert np.all(rbf_sq_norm(Z, CENTRES, eta, offset, half, fmax) <= 1.0 + 1e-15)
    x = np.linspace(-1.0, 1.0, 20_001)
    for i, e in enumerate(eta):
        s = rbf_factor(x, CENTRES, e)
        at_max = offset + half * x[np.argmax(s)]
        assert rbf_sq_norm(at_max, CENTRES, e, offset, half, fmax[i]) == pytest.approx(
            1.0, rel=1e-9)
        rho = s.min() / fmax[i]
        for _ in range(20):
            Z = offset + half * rng.uniform(-1.0, 1.0, 2 * n)
            assert rbf_sq_norm(Z, CENTRES, e, offset, half, fmax[i]) >= rho ** (2 * n) * (
                1 - 1e-12)
        # the paper's form at the same point is the constant S_max^(2n) times larger
        paper = rbf_sq_norm((at_max - offset) / half, CENTRES, e)
        assert paper == pytest.approx(fmax[i] ** (2 * n), rel=1e-9)


def test_infinite_limits_take_the_stated_fallback():
    lo, hi, vm, fb = resolve_input_ranges([-np.inf, -2.0, -1.0], [np.inf, 2.0, np.inf],
                                          [np.inf, 3.0, 4.0])
    assert lo.tolist() == [-FALLBACK_HALF_RANGE, -2.0, -FALLBACK_HALF_RANGE]
    assert hi.tolist() == [FALLBACK_HALF_RANGE, 2.0, FALLBACK_HALF_RANGE]
    assert vm.tolist() == [FALLBACK_HALF_RANGE, 3.0, 4.0]
    assert fb.tolist() == [True, False, True, True, False, False]
    with pytest.raises(ValueError, match="finite"):
        scaled_input_map([-np.inf], [1.0], [1.0])
    with pytest.raises(ValueError, match="lower < upper"):
        scaled_input_map([1.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="velocity_max > 0"):
        scaled_input_map([0.0], [1.0], [0.0])


# ---------------------------------------------------------------------------
# The config keys


def test_paper_form_is_the_default_with_the_identity_map(paper_config):
    r = paper_config.controller.params.rbf
    assert r.form == "paper" and not r.position_lower and not r.velocity_max
    assert not control_params(paper_config.controller.params).rbf_scaled
    assert "\n    rbf:\n      form: paper\n      position_lower: model\n" in dump_config(
        paper_config)


def test_scaled_form_reads_the_models_joint_limits():
    cfg = _three(rbf="{form: scaled}")
    arm, r = cfg.arm, cfg.controller.params.rbf
    assert r.position_lower == list(arm.position_lower)
    assert r.position_upper == list(arm.position_upper)
    assert r.velocity_max == list(arm.velocity_upper)
    assert np.all(np.isfinite(r.velocity_max))
    P = control_params(cfg.controller.params)
    assert P.rbf_scaled
    np.testing.assert_array_equal(P.rbf_half_range[3:], arm.velocity_upper)
    np.testing.assert_array_equal(P.rbf_factor_max, rbf_factor_max(CENTRES, [3.0] * 3))
    again = config_from_yaml_text(dump_config(cfg))  # a written config holds the numbers
    assert again.controller.params.rbf == r


def test_scaled_form_ranges_given_in_the_config():
    cfg = _three(rbf="{form: scaled, position_lower: -1.0, position_upper: [1.0, 2.0, 3.0], "
                     "velocity_max: model}")
    r = cfg.controller.params.rbf
    assert r.position_lower == [-1.0] * 3 and r.position_upper == [1.0, 2.0, 3.0]
    assert r.velocity_max == list(cfg.arm.velocity_upper)
    np.testing.assert_allclose(control_params(cfg.controller.params).rbf_offset[:3],
                               [0.0, 0.5, 1.0])


@pytest.mark.parametrize(("rbf", "match"), [
    ("{form: exact}", r"controller\.paper\.rbf\.form: must be one of paper, scaled; got 'exact'"),
    ("{form: scaled, position_lower: [0.0, 0.0]}",
     r"controller\.paper\.rbf\.position_lower: 2 values, but model three_link_arm\.urdf has 3"),
    ("{form: scaled, position_lower: 0.5, position_upper: 0.5}",
     r"controller\.paper\.rbf\.position_upper: must exceed position_lower"),
    ("{form: scaled, velocity_max: 0.0}",
     r"controller\.paper\.rbf\.velocity_max: every value must be > 0"),
    ("{form: scaled, velocity_max: limits}",
     r"controller\.paper\.rbf\.velocity_max: expected a number"),
    ("{form: scaled, velocity_max: .nan}",
     r"controller\.paper\.rbf\.velocity_max: values must be finite"),
    ("{shape: scaled}", r"controller\.paper\.rbf\.shape: unknown key; valid keys here are form, "),
])
def test_bad_rbf_values_are_named(rbf, match):
    with pytest.raises(ConfigError, match=match):
        _three(rbf=rbf)


def test_scaled_form_changed_in_python_needs_numbers(paper_config):
    import dataclasses

    p = paper_config.controller.params
    changed = dataclasses.replace(p, rbf=dataclasses.replace(p.rbf, form="scaled"))
    with pytest.raises(ConfigError,
                       match=r"controller\.paper\.rbf\.position_lower: the scaled form"):
        control_params(changed)


def test_a_model_without_limits_takes_the_fallback_and_says_so(caplog):
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        cfg = config_from_yaml_text("controller: {paper: {rbf: {form: scaled}}}")
    r = cfg.controller.params.rbf
    assert r.position_lower == [-1.0, -1.0] and r.velocity_max == [1.0, 1.0]
    msgs = [m.getMessage() for m in caplog.records if m.name == LOGGER]
    assert len(msgs) == 1 and "no finite limit for joint1 position" in msgs[0]
    assert "controller.paper.rbf.position_lower" in msgs[0]


# ---------------------------------------------------------------------------
# The load-time warning on the paper's form


def rbf_start_gain(cfg):
    """kN phi^T phi at the config's start, in its form (41)-(42)."""
    return start_gain(cfg.controller.params, cfg.scenario.q0, cfg.scenario.qdot0)


def _warnings(caplog):
    return [m.getMessage() for m in caplog.records
            if m.name == LOGGER and m.levelno == logging.WARNING]


def test_no_warning_for_the_paper_case(caplog, paper_config):
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        config_from_yaml_text("scenario: {t_final: 1.0}")
    assert _warnings(caplog) == []
    assert rbf_start_gain(paper_config) == pytest.approx(
        5.0 * float(np.max(rbf_sq_norm([1.4, 0.8, 0.0, 0.0], CENTRES, [3.0, 5.0]))), rel=1e-15)


def test_the_paper_form_on_three_joints_at_the_papers_kn_warns_once(caplog):
    paper = rbf_start_gain(config_from_yaml_text("scenario: {t_final: 1.0}"))
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        quiet = _three(kn=0.2)  # below ten times the paper's start
        assert _warnings(caplog) == [] and rbf_start_gain(quiet) < 10 * paper
        stiff = _three(kn=5.0)
        assert rbf_start_gain(stiff) > 10 * paper
        _three(kn=5.0)  # the same config again: not repeated
    (msg,) = _warnings(caplog)
    assert "controller.paper.rbf.form: scaled" in msg and "three_link_arm.urdf" in msg
    assert f"{rbf_start_gain(stiff) / paper:.3g} times the paper's" in msg


def test_no_warning_with_the_scaled_form_or_without_adaptation(caplog):
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        _three(kn=5.0, rbf="{form: scaled}")
        config_from_yaml_text(THREE.replace("KN", "5.0").replace("rbf: RBF", "ablation: "
                                                                   "{adaptation: false}"))
    assert _warnings(caplog) == []


def _chain_urdf(n: int) -> str:
    """A planar chain of n revolute joints with limits and transmissions."""
    links, joints = ['<link name="world"/>'], []
    parent = "world"
    for i in range(1, n + 1):
        links.append(f'<link name="l{i}"><inertial><origin xyz="0 0.1 0"/><mass value="1"/>'
                     f'<inertia ixx="0.01" iyy="0.001" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
                     f'</inertial></link>')
        joints.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{i}"/><origin xyz="0 {0.2 if i > 1 else 0} 0"/><axis xyz="1 0 0"/>'
            f'<limit lower="-2.5" upper="2.5" effort="50" velocity="2"/></joint>'
            f'<transmission type="SimpleTransmission" name="t{i}"><joint name="j{i}"/>'
            f'<actuator name="a{i}"/></transmission>')
        parent = f"l{i}"
    return '<?xml version="1.0"?><robot name="chain">' + "".join(links + joints) + "</robot>"


def test_a_seven_joint_config_does_not_stall_silently(tmp_path, caplog):
    (tmp_path / "chain.urdf").write_text(_chain_urdf(7))
    text = f"""
scenario:
  model: {{file: {tmp_path / 'chain.urdf'}}}
  u_max: model
  q0: 0.1
  q_desired: {{offset: 0.1, cos_amplitude: 0.0, sin_amplitude: 0.0, frequency: 1.0}}
  envelope: {{k1: 1.0, k2: 1.0}}
controller:
  paper: {{M0: 0.5, Lambda1: 5.0, Lambda2: 5.0, eta: 3.0, kN: 5.0}}
"""
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        cfg = config_from_yaml_text(text)
    assert cfg.n == 7
    (msg,) = _warnings(caplog)
    assert "(7 joints)" in msg and "controller.paper.rbf.form: scaled" in msg
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        scaled = config_from_yaml_text(text.replace("kN: 5.0", "kN: 5.0, rbf: {form: scaled}"))
    assert _warnings(caplog) == []
    assert rbf_start_gain(scaled) <= 5.0  # phi^T phi <= 1 for any n


# ---------------------------------------------------------------------------
# The constant factor, in a run


def test_scaled_form_without_limits_is_the_paper_run_with_kn_times_the_constant():
    """On the paper's arm (no limits: the fallback's unit ranges) with one width, the
    scaled regressor is phi^T phi / S_max^(2n): kN S_max^(2n) reproduces the paper's run."""
    from drake_fxt.run import simulate

    base = "scenario: {t_final: 0.3}\ncontroller: {paper: {eta: 4.0, kN: KN, rbf: RBF}}\n"
    paper = config_from_yaml_text(base.replace("KN", "5.0").replace("RBF", "{form: paper}"))
    kappa = float(rbf_factor_max(CENTRES, 4.0)[0]) ** 4
    scaled = config_from_yaml_text(base.replace("KN", repr(5.0 * kappa))
                                   .replace("RBF", "{form: scaled}"))
    # the vector field: the same torque (41) and drive of (42) at random states, to rounding
    rng = np.random.default_rng(7)
    Pa, Pb = control_params(paper.controller.params), control_params(scaled.controller.params)
    for _ in range(50):
        t = rng.uniform(0.0, 1.0)
        qd, qd_dot, qd_ddot = (rng.uniform(-1.0, 1.0, 2) for _ in range(3))
        q = qd + rng.uniform(-0.5, 0.5, 2) * np.exp(-t)
        args = (t, q, rng.normal(0.0, 2.0, 2), qd, qd_dot, qd_ddot, rng.normal(0.0, 0.1, 2),
                rng.uniform(0.0, 5.0), rng.uniform(0.0, 2.0))
        sa, sb = controller_signals(*args, Pa), controller_signals(*args, Pb)
        np.testing.assert_allclose(Pb.kN * sb.rbf_sq, Pa.kN * sa.rbf_sq, rtol=1e-12)
        np.testing.assert_allclose(sb.v, sa.v, rtol=1e-12, atol=1e-9)
    # the run: error control picks slightly different steps from the rounding, sign(s)
    # chatters, so the runs agree to about 1e-6 rad (q) and 1e-5 (theta_hat) ...
    a, b = simulate(paper, dense_start=0.0), simulate(scaled, dense_start=0.0)
    assert a.status == b.status == "complete"
    np.testing.assert_allclose(b.signals["q"], a.signals["q"], rtol=0, atol=1e-5)
    np.testing.assert_allclose(b.signals["theta_hat"], a.signals["theta_hat"], rtol=0, atol=1e-4)
    # ... while the same kN without the constant is another run (0.1 rad, theta_hat 6 apart)
    weak = config_from_yaml_text(base.replace("KN", "5.0").replace("RBF", "{form: scaled}"))
    c = simulate(weak, dense_start=0.0)
    assert np.max(np.abs(c.signals["q"] - a.signals["q"])) > 1e-2
    assert np.max(np.abs(c.signals["theta_hat"] - a.signals["theta_hat"])) > 1.0


def test_scaled_form_runs_alike_in_the_compiled_and_reference_implementations():
    """The compiled chain and the NumPy systems read the same controller.paper.rbf block."""
    from drake_fxt.run import simulate

    runs = {}
    for impl in ("compiled", "reference"):
        cfg = config_from_yaml_text(THREE.replace("KN", "300.0").replace(
            "RBF", f"{{form: scaled}}, implementation: {impl}"))
        assert control_params(cfg.controller.params).rbf_scaled
        runs[impl] = simulate(cfg, dense_start=0.0)
    a, b = runs["compiled"], runs["reference"]
    assert a.status == b.status == "complete"
    assert np.max(a.signals["theta_hat"]) > 1e-3  # the adaptive law ran
    # error control and sign(s) turn rounding differences into ~1e-8 rad
    np.testing.assert_allclose(a.signals["q"], b.signals["q"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(a.signals["theta_hat"], b.signals["theta_hat"], rtol=1e-4)
    # while a tenth of the gain is another run
    other = simulate(config_from_yaml_text(THREE.replace("KN", "30.0").replace(
        "RBF", "{form: scaled}, implementation: compiled")), dense_start=0.0)
    assert np.max(np.abs(other.signals["theta_hat"] - a.signals["theta_hat"])) > 1e-2 * np.max(
        a.signals["theta_hat"])

"""System-level tests on short closed-loop runs of the real diagram."""

import dataclasses

import numpy as np
import pytest

from drake_fxt.closed_loop import make_closed_loop
from drake_fxt.config import config_from_yaml_text
from drake_fxt.math.envelope import envelope_bounds
from drake_fxt.run import simulate


@pytest.fixture(scope="module")
def short_run():
    cfg = config_from_yaml_text("scenario:\n  t_final: 1.0\n")
    return simulate(cfg)


IMPLEMENTATIONS = ("fused", "compiled", "reference")
#: The loop's own systems by implementation; "controller" is the controller's Diagram.
LOOP_SYSTEMS = ("plant", "controller", "saturation", "disturbance", "torque_adder",
                "desired_trajectory", "log_signals")
EXPECTED_SYSTEMS = {
    "reference": LOOP_SYSTEMS,
    "compiled": LOOP_SYSTEMS,
    "fused": ("closed_loop", "log_signals"),
}
#: The systems inside the controller's Diagram (the fused loop has none).
CONTROLLER_SYSTEMS = {
    "reference": {"fixed_time_controller", "auxiliary_system", "adaptive_laws"},
    "compiled": {"fixed_time_controller", "controller_state_split"},
}
#: The named ports every implementation of the paper's controller exports (issue 10).
PAPER_PORTS = ("plant_state", "desired_state", "commanded_torque", "applied_torque",
               "sliding_surface", "hbar", "theta_hat", "tau_hat")


def with_implementation(cfg, implementation):
    return dataclasses.replace(cfg, controller=dataclasses.replace(
        cfg.controller, implementation=implementation))


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_every_system_is_named_and_wired(paper_config, implementation):
    loop = make_closed_loop(with_implementation(paper_config, implementation))
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert set(EXPECTED_SYSTEMS[implementation]) <= names
    if implementation in CONTROLLER_SYSTEMS:
        inner = {sub.get_name() for sub in loop.systems["controller"].GetSystems()}
        assert inner == CONTROLLER_SYSTEMS[implementation]
    assert loop.implementation == implementation
    # One interface: the same named ports, one logger whose layout names them.
    exported = tuple(loop.diagram.get_output_port(i).get_name()
                     for i in range(loop.diagram.num_output_ports()))
    assert exported == PAPER_PORTS and tuple(loop.layout) == PAPER_PORTS
    # No algebraic loop: the diagram's state-only outputs break it, so the
    # derivative evaluation succeeds.
    ctx = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(ctx)
    xdot = loop.diagram.EvalTimeDerivatives(ctx).CopyToVector()
    assert xdot.shape == (8,) and np.all(np.isfinite(xdot))


def test_short_run_completes_inside_the_envelope(short_run):
    res = short_run
    assert res.status == "complete" and res.t_end == pytest.approx(1.0)
    sg = res.signals
    env = res.config.scenario.envelope
    lo, hi = envelope_bounds(sg["sigma_joints"], env.k1, env.k2)
    assert np.all(sg["z1"] > lo) and np.all(sg["z1"] < hi)
    np.testing.assert_allclose(sg["z1"], sg["q"] - sg["q_des"], atol=1e-12)


def test_short_run_respects_saturation(short_run):
    sg = short_run.signals
    u_max = short_run.config.u_max()
    assert np.all(np.abs(sg["u"]) <= u_max)
    np.testing.assert_array_equal(sg["u"], np.clip(sg["v"], -u_max, u_max))
    assert np.abs(sg["v"]).max() > u_max.max()  # the paper's case saturates


def test_short_run_logs_every_signal_at_log_period(short_run):
    res = short_run
    assert len(res.t) == 1001
    np.testing.assert_allclose(np.diff(res.t), 1e-3, atol=1e-12)
    assert res.signals["theta_hat"].shape == (1001,)
    assert res.signals["hbar"].shape == (1001, 2)
    # initial conditions of Section 4: hbar, theta_hat, tau_hat start at zero
    assert res.signals["theta_hat"][0] == 0.0 and res.signals["tau_hat"][0] == 0.0
    np.testing.assert_array_equal(res.signals["hbar"][0], [0.0, 0.0])
    np.testing.assert_allclose(res.signals["q"][0], [1.4, 0.8])
    assert res.signals["theta_hat"][-1] > 0 and res.signals["tau_hat"][-1] > 0


def test_auxiliary_state_only_moves_while_saturated(short_run):
    sg = short_run.signals
    sat = np.any(np.abs(sg["v"]) >= short_run.config.u_max(), axis=1)
    assert sat.any() and (~sat).any()
    assert np.abs(sg["hbar"][sat]).max() > 0.1


@pytest.mark.parametrize("implementation", [  # the per-equation reference takes 1-2.5 s
    *IMPLEMENTATIONS[:2], pytest.param("reference", marks=pytest.mark.slow)])
@pytest.mark.parametrize("simulator", [
    "",  # default: error control shrinks the step at the boundary, where (20) is singular
    "simulator:\n  use_error_control: false\n  max_step_size: 4.0e-4\n",  # stage leaves (16)
])
def test_leaving_the_envelope_stops_the_run_incomplete(simulator, implementation):
    # With 1 N m of torque the arm falls under gravity and z1 reaches the envelope.
    cfg = config_from_yaml_text("scenario:\n  t_final: 3.0\n  u_max: 1.0\n"
                                f"controller:\n  implementation: {implementation}\n" + simulator)
    res = simulate(cfg)
    assert res.status == "incomplete", res.reason
    assert "joint 2" in res.reason and "prescribed envelope (16)" in res.reason
    assert 0.3 < res.t_end < 0.5  # z1 of joint 2 meets k22 sigma near t = 0.385 s
    assert len(res.t) > 0 and res.t[-1] <= res.t_end


def test_integrator_failure_is_reported_failed():
    # At accuracy 1e-16 (below double rounding) error control cannot step past the
    # switch of sign(s) near t = 0.045 s: Drake's integrator raises, inside the envelope.
    cfg = config_from_yaml_text("scenario:\n  t_final: 0.1\n"
                                "simulator:\n  integration_scheme: runge_kutta5\n"
                                "  accuracy: 1.0e-16\n")
    res = simulate(cfg)
    assert res.status == "failed", res.reason
    assert res.reason.startswith("integration failed at t = ")
    assert "Error control wants to select step smaller than minimum allowed" in res.reason
    assert 0.0 < res.t_end < 0.1
    assert len(res.t) > 0 and res.t[-1] <= res.t_end  # the samples up to the failure are kept


def test_diverging_fixed_step_run_is_stopped_incomplete():
    # A fixed explicit step far too large for (41) blows the loop up; the divergence
    # check stops it before the integrator sees non-finite numbers.
    cfg = config_from_yaml_text("scenario:\n  t_final: 1.0\n"
                                "simulator:\n  use_error_control: false\n  max_step_size: 0.05\n")
    res = simulate(cfg)
    assert res.status == "incomplete", res.reason
    assert "diverged" in res.reason and res.t_end < 1.0


def test_disturbance_block_is_the_math_disturbance(paper_config):
    """The diagram's Sine block draws tau_d of :func:`drake_fxt.math.disturbance.disturbance`."""
    from drake_fxt.math.disturbance import disturbance

    cfg = dataclasses.replace(with_implementation(paper_config, "reference"),
                              scenario=dataclasses.replace(paper_config.scenario,
                                                           disturbance_amplitude=0.7))
    block = make_closed_loop(cfg, log=False).systems["disturbance"]
    ctx = block.CreateDefaultContext()
    for t in (0.0, 0.4, 2.0, 5.5):
        ctx.SetTime(t)
        np.testing.assert_allclose(block.get_output_port(0).Eval(ctx),
                                   np.full(2, disturbance(t, 0.7)), rtol=1e-15, atol=1e-15)
    assert disturbance(np.pi / 2, 0.7) == pytest.approx(0.7)  # a sin t, t in s


def test_arm_gravity_is_the_papers(paper_config):
    from drake_fxt.math.plant_model import PAPER_G
    from drake_fxt.plant.arm import make_arm_plant

    np.testing.assert_array_equal(make_arm_plant().gravity_field().gravity_vector(),
                                  [0.0, 0.0, -PAPER_G])
    loop = make_closed_loop(with_implementation(paper_config, "compiled"), log=False)
    assert loop.systems["plant"].gravity_field().gravity_vector()[2] == -PAPER_G


def _state_parts(loop, implementation):
    """The systems holding [q; qdot], [hbar], [theta_hat; tau_hat], with their sizes."""
    sy = loop.systems
    if implementation == "fused":
        return [(sy["closed_loop"], 8)]
    if implementation == "compiled":
        return [(sy["plant"], 4), (sy["controller"], 4)]
    inner = sy["controller"]  # the reference controller's Diagram: one system per law
    return [(sy["plant"], 4), (inner.GetSubsystemByName("auxiliary_system"), 2),
            (inner.GetSubsystemByName("adaptive_laws"), 2)]


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_diagram_derivatives_equal_the_numpy_closed_loop(paper_config, rng, implementation):
    """The wiring (signs, saturation, disturbance, plant) against an independent composition.

    For ``fused`` this also checks the compiled arm against the NumPy closed form
    and the compiled chain against :mod:`drake_fxt.math`, through the whole loop.
    """
    from drake_fxt.reference import closed_loop_rhs

    loop = make_closed_loop(with_implementation(paper_config, implementation), log=False)
    f = closed_loop_rhs(paper_config)
    ctx = loop.diagram.CreateDefaultContext()
    parts = _state_parts(loop, implementation)
    for _ in range(20):
        t = rng.uniform(0, 5)
        x = np.concatenate([[0.6 + 0.5 * np.cos(t), 0.3 + 0.8 * np.sin(t)]
                            + rng.uniform(-0.01, 0.01, 2),
                            rng.normal(0, 1, 2), rng.normal(0, 0.5, 2), rng.uniform(0, 2, 2)])
        ctx.SetTime(t)
        k = 0
        for system, size in parts:
            sub = system.GetMyMutableContextFromRoot(ctx)
            sub.SetContinuousState(x[k:k + size])
            k += size
        full = ctx.get_continuous_state_vector().CopyToVector()
        perm = [int(np.flatnonzero(full == xi)[0]) for xi in x]  # where each value went
        xdot = loop.diagram.EvalTimeDerivatives(ctx).CopyToVector()[perm]
        np.testing.assert_allclose(xdot, f(t, x), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_logged_columns_are_the_named_ports(paper_config, implementation):
    """The one logger's layout puts each named port's value in its columns."""
    from pydrake.systems.analysis import Simulator

    loop = make_closed_loop(with_implementation(paper_config, implementation))
    sim = Simulator(loop.diagram)
    loop.set_initial_conditions(sim.get_mutable_context())
    sim.AdvanceTo(0.01)
    ctx = sim.get_context()
    log = loop.logger.FindLog(ctx)
    assert log.sample_times()[-1] == pytest.approx(0.01)
    for name, rows in loop.layout.items():
        np.testing.assert_allclose(log.data()[rows, -1], loop.signal(name, ctx),
                                   rtol=1e-12, atol=1e-12, err_msg=name)

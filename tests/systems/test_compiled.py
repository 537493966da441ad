"""The compiled hot path (drake_fxt.compiled) against the NumPy reference, to 1e-12.

The C code is a second form of the equations of drake_fxt.math; these tests
are what makes that allowed (docs/performance.md): every block of the chain,
the arm, and the whole loop agree on random inputs, for the paper's constants
and for each ablation.
"""

import dataclasses

import numpy as np
import pytest
from _helpers import feedthrough

from drake_fxt.compiled import (
    DIVERGED_CODE,
    NONFINITE,
    OK,
    OUTPUTS,
    Trajectory,
    closed_loop,
    evaluate,
    forward_dynamics,
    pack_params,
    pack_plant,
)
from drake_fxt.config import with_kind
from drake_fxt.controllers.paper import control_params
from drake_fxt.math.adaptation import tau_hat_dot, theta_hat_dot
from drake_fxt.math.auxiliary import hbar_dot
from drake_fxt.math.control import controller_signals
from drake_fxt.math.envelope import performance_function
from drake_fxt.math.plant_model import PAPER_G, PAPER_P
from drake_fxt.math.plant_model import forward_dynamics as np_forward_dynamics
from drake_fxt.math.rbf import rbf_factor_max, rbf_sq_norm, scaled_input_map
from drake_fxt.math.trajectory import sinusoidal_reference
from drake_fxt.plant.arm import lumped_parameters, make_arm_plant, set_arm_parameters

RTOL = 1e-12


def _traj(cfg):
    qd = cfg.scenario.q_desired
    return Trajectory(qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency)


def _variants(cfg):
    """The paper's constants, each ablation, and smoothed signs with U > 0."""
    c = cfg.controller
    base = control_params(c.params)
    yield "paper", base
    yield "no_prescribed_performance", dataclasses.replace(base, prescribed_performance=False)
    yield "linear_surface", dataclasses.replace(base, m2=1, n2=1, p2=1, q2=1)
    yield "smooth_sign_U", dataclasses.replace(base, sign_width=0.05, U=2.0)


#: The per-joint constants of ControlParams.
PER_JOINT = ("M0", "H1", "H2", "Lambda1", "Lambda2", "K1", "K2", "k1", "k2", "sigma0",
             "sigma_inf", "varpi", "eta")


def _params_for(P0, n, rng):
    """P0's constants for n joints, each per-joint value scaled at random by 0.8 .. 1.2."""
    def grow(a):
        return np.resize(np.asarray(a, float), n) * rng.uniform(0.8, 1.2, n)

    return dataclasses.replace(P0, **{k: grow(getattr(P0, k)) for k in PER_JOINT})


def _state_near(P, t, qd, qd_dot, rng):
    """q, qdot, hbar, theta_hat, tau_hat with z1 = q - qd strictly inside the envelope (16)."""
    n = P.n
    sigma = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)[0]
    frac = rng.uniform(-0.98, 0.98, n)
    z1 = np.where(frac < 0, frac * P.k1, frac * P.k2) * sigma
    q, qdot = qd + z1, qd_dot + rng.normal(0.0, 2.0, n)
    hbar = rng.normal(0.0, 1.0, n) * 10.0 ** rng.uniform(-4, 1, n)
    hbar[rng.random(n) < 0.2] = 0.0  # hbar is exactly 0 whenever v is not saturated
    theta, tau = rng.uniform(-1.0, 5.0, 2)
    return q, qdot, hbar, theta, tau


def _random_state(P, traj, rng):
    """A time and a state with z1 strictly inside the envelope (16) around the sinusoid."""
    t = rng.uniform(0.0, 20.0)
    qd, qd_dot, _ = sinusoidal_reference(t, traj.offset, traj.cos_amplitude,
                                         traj.sin_amplitude, traj.frequency)
    return (t, *_state_near(P, t, qd, qd_dot, rng))


def _random_desired(P, rng):
    """A time, a desired state [q_d; q_d_dot; q_d_ddot] drawn at random, a state inside (16)."""
    n = P.n
    t = rng.uniform(0.0, 20.0)
    d = np.r_[rng.uniform(-3.0, 3.0, n), rng.normal(0.0, 2.0, n), rng.normal(0.0, 10.0, n)]
    return (t, d, *_state_near(P, t, d[:n], d[n:2 * n], rng))


def _math(P, t, q, qdot, desired, hbar, theta, tau, u):
    """The NumPy functions of drake_fxt.math: signals (41), hbar_dot (24), (42), (43)."""
    n = P.n
    sg = controller_signals(t, q, qdot, desired[:n], desired[n:2 * n], desired[2 * n:], hbar,
                            theta, tau, P)
    hd = hbar_dot(hbar, u, sg.v, P.H1, P.H2, P.M0, P.m1, P.n1, P.p1, P.q1, P.U, P.sign_width)
    th = theta_hat_dot(theta, sg.s, sg.rbf_sq, P.kN, P.r1, P.r2, P.m3, P.n3, P.p3, P.q3)
    ta = tau_hat_dot(tau, sg.s, P.kd, P.r3, P.r4, P.m3, P.n3, P.p3, P.q3)
    return sg, hd, th, ta


def _reference(P, traj, t, q, qdot, hbar, theta, tau, u):
    ref = sinusoidal_reference(t, traj.offset, traj.cos_amplitude, traj.sin_amplitude,
                               traj.frequency)
    return (ref, *_math(P, t, q, qdot, np.concatenate(ref), hbar, theta, tau, u))


def _assert_matches_math(c, P, t, q, qdot, desired, hbar, theta, tau, u, u_max=None):
    """Every signal and derivative of the compiled call ``c`` against :func:`_math`.

    ``u`` is the applied torque that was passed, or None when ``c`` applied
    sat(v) with the bounds ``u_max``.
    """
    n = P.n
    sg = _math(P, t, q, qdot, desired, hbar, theta, tau, 0.0)[0]
    if u is None:  # the Saturation block's law, on the compiled v
        np.testing.assert_array_equal(c["u"], np.clip(c["v"], -u_max, u_max))
        u = np.clip(sg.v, -u_max, u_max)
    sg, hd, th, ta = _math(P, t, q, qdot, desired, hbar, theta, tau, u)
    big = np.abs(P.M0 * sg.h * sg.S2)
    for name, want in (("z1", sg.z1), ("S1", sg.S1), ("sigma", sg.sigma), ("s", sg.s),
                       ("rbf_sq", sg.rbf_sq), ("q_d", desired[:n]),
                       ("q_d_dot", desired[n:2 * n]), ("q_d_ddot", desired[2 * n:])):
        _close(c[name], want)
    _close(c["v"], sg.v, scale=1.0 + big)
    _close(c["u"], u, scale=1.0 + big)
    _close(c["hbar_dot"], hd, scale=1.0 + big / P.M0)
    _close(c.theta_hat_dot, th)
    _close(c.tau_hat_dot, ta)


def _close(got, want, scale=None):
    """|got - want| <= 1e-12 (|want| + scale), elementwise.

    ``scale`` covers sums with cancellation: v of (41) adds terms such as
    M0 h S2 that are much larger than v itself near the envelope, where h of
    (21) is large; both forms round those terms alike but not identically.
    """
    got, want = np.asarray(got, float), np.asarray(want, float)
    bound = RTOL * (np.abs(want) + (1.0 if scale is None else scale))
    assert np.all(np.abs(got - want) <= bound), (got, want, np.abs(got - want) / bound)


@pytest.mark.parametrize("variant", ["paper", "no_prescribed_performance", "linear_surface",
                                     "smooth_sign_U"])
def test_chain_and_derivatives_agree_with_the_numpy_math(paper_config, rng, variant):
    P = dict(_variants(paper_config))[variant]
    traj = _traj(paper_config)
    params = pack_params(P, traj)
    u_max = paper_config.u_max()
    for _ in range(300):
        t, q, qdot, hbar, theta, tau = _random_state(P, traj, rng)
        ext_u = rng.uniform(-50.0, 50.0, P.n)
        for u_in, umax in ((ext_u, None), (None, u_max)):
            c = evaluate(params, t, np.r_[q, qdot], np.r_[hbar, theta, tau], u=u_in, umax=umax)
            assert c.code == OK
            ref = sinusoidal_reference(t, traj.offset, traj.cos_amplitude, traj.sin_amplitude,
                                       traj.frequency)
            _assert_matches_math(c, P, t, q, qdot, np.concatenate(ref), hbar, theta, tau, u_in,
                                 u_max)


def test_more_joints_agree(paper_config, rng):
    """The chain is written for n joints: three joints, parameters drawn at random."""
    n = 3
    P = _params_for(control_params(paper_config.controller.params), n, rng)
    traj = Trajectory(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n),
                      rng.uniform(0.5, 2, n))
    params = pack_params(P, traj)
    for _ in range(100):
        t, q, qdot, hbar, theta, tau = _random_state(P, traj, rng)
        u = rng.uniform(-50.0, 50.0, n)
        c = evaluate(params, t, np.r_[q, qdot], np.r_[hbar, theta, tau], u=u)
        ref = sinusoidal_reference(t, traj.offset, traj.cos_amplitude, traj.sin_amplitude,
                                   traj.frequency)
        _assert_matches_math(c, P, t, q, qdot, np.concatenate(ref), hbar, theta, tau, u)


@pytest.mark.parametrize("n", [2, 3, 7])
def test_chain_with_a_desired_state_agrees_with_the_numpy_math(paper_config, rng, n):
    """Any trajectory: q_d, q_d_dot, q_d_ddot passed in, drawn at random, n = 2, 3, 7."""
    P0 = control_params(paper_config.controller.params)
    P = P0 if n == 2 else _params_for(P0, n, rng)
    params = pack_params(P)  # no built-in trajectory: its blocks are NaN
    u_max = rng.uniform(20.0, 80.0, n)
    for _ in range(200):
        t, d, q, qdot, hbar, theta, tau = _random_desired(P, rng)
        ext_u = rng.uniform(-50.0, 50.0, n)
        for u_in, umax in ((ext_u, None), (None, u_max)):
            c = evaluate(params, t, np.r_[q, qdot], np.r_[hbar, theta, tau], u=u_in, umax=umax,
                         desired=d)
            assert c.code == OK
            np.testing.assert_array_equal(np.r_[c["q_d"], c["q_d_dot"], c["q_d_ddot"]], d)
            _assert_matches_math(c, P, t, q, qdot, d, hbar, theta, tau, u_in, u_max)


@pytest.mark.parametrize("variant", ["paper", "no_prescribed_performance", "linear_surface",
                                     "smooth_sign_U"])
def test_desired_equal_to_the_sinusoid_is_the_built_in_path_bit_for_bit(paper_config, rng,
                                                                         variant):
    """The built-in sinusoid's own values, passed as ``desired``: every output identical."""
    P = dict(_variants(paper_config))[variant]
    traj = _traj(paper_config)
    with_traj, without = pack_params(P, traj), pack_params(P)
    u_max = paper_config.u_max()
    for _ in range(100):
        t, q, qdot, hbar, theta, tau = _random_state(P, traj, rng)
        x, xc = np.r_[q, qdot], np.r_[hbar, theta, tau]
        built_in = evaluate(with_traj, t, x, xc, umax=u_max)
        d = np.r_[built_in["q_d"], built_in["q_d_dot"], built_in["q_d_ddot"]]
        for params in (with_traj, without):
            given = evaluate(params, t, x, xc, umax=u_max, desired=d)
            assert given.code == built_in.code == OK
            for name in built_in.values:
                np.testing.assert_array_equal(given[name], built_in[name], err_msg=name)
            assert given.theta_hat_dot == built_in.theta_hat_dot
            assert given.tau_hat_dot == built_in.tau_hat_dot


def test_ablation_flags_freeze_their_states(paper_config, rng):
    P = control_params(paper_config.controller.params)
    traj = _traj(paper_config)
    t, q, qdot, hbar, theta, tau = _random_state(P, traj, rng)
    x, xc, u = np.r_[q, qdot], np.r_[hbar, theta, tau], rng.uniform(-50, 50, 2)
    no_aux = evaluate(pack_params(P, traj, auxiliary=False), t, x, xc, u=u)
    sg = controller_signals(t, q, qdot, *sinusoidal_reference(
        t, traj.offset, traj.cos_amplitude, traj.sin_amplitude, traj.frequency),
        np.zeros(2), theta, tau, P)
    _close(no_aux["v"], sg.v, scale=1.0 + np.abs(P.M0 * sg.h * sg.S2))
    np.testing.assert_array_equal(no_aux["hbar_dot"], 0.0)
    no_adapt = evaluate(pack_params(P, traj, adaptation=False), t, x, xc, u=u)
    sg = controller_signals(t, q, qdot, *sinusoidal_reference(
        t, traj.offset, traj.cos_amplitude, traj.sin_amplitude, traj.frequency),
        hbar, 0.0, 0.0, P)
    _close(no_adapt["v"], sg.v, scale=1.0 + np.abs(P.M0 * sg.h * sg.S2))
    assert no_adapt.theta_hat_dot == 0.0 and no_adapt.tau_hat_dot == 0.0


def test_bad_states_are_reported(paper_config):
    P = control_params(paper_config.controller.params)
    traj = _traj(paper_config)
    params = pack_params(P, traj)
    t = 1.0
    qd = sinusoidal_reference(t, traj.offset, traj.cos_amplitude, traj.sin_amplitude,
                              traj.frequency)[0]
    sigma = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)[0]
    xc = np.zeros(4)
    inside = np.r_[qd, 0.0, 0.0]
    assert evaluate(params, t, inside, xc).code == OK
    outside = np.r_[qd + [0.0, 1.01 * P.k2[1] * sigma[1]], 0.0, 0.0]
    assert evaluate(params, t, outside, xc).code == 1  # joint 2, 0-based
    below = np.r_[qd - [1.000001 * P.k1[0] * sigma[0], 0.0], 0.0, 0.0]
    assert evaluate(params, t, below, xc).code == 0
    # order: a non-finite state before a diverged one before the envelope
    both = np.r_[qd + [0.0, 1.01 * P.k2[1] * sigma[1]], 2e6, np.nan]
    assert evaluate(params, t, both, xc).code == NONFINITE
    assert evaluate(params, t, np.r_[both[:3], 0.0], xc).code == DIVERGED_CODE
    assert evaluate(params, t, np.r_[qd, np.nan, 0.0], xc).code == NONFINITE
    assert evaluate(params, t, inside, np.array([0.0, 0.0, np.inf, 0.0])).code == NONFINITE
    assert evaluate(params, t, np.r_[qd, 2e6, 0.0], xc).code == DIVERGED_CODE


def test_arm_agrees_with_the_closed_form_and_the_multibody_plant(rng):
    plant = make_arm_plant()
    ctx = plant.CreateDefaultContext()
    p, g = lumped_parameters(plant, ctx)
    np.testing.assert_allclose(p, PAPER_P, rtol=1e-12)
    assert g == PAPER_G
    vec = pack_plant(p, g, 0.0, [50.0])
    for _ in range(100):
        q, v, tau = rng.uniform(-3, 3, 2), rng.normal(0, 3, 2), rng.normal(0, 50, 2)
        _close(forward_dynamics(vec, q, v, tau), np_forward_dynamics(q, v, tau), scale=1.0)
    # with a mismatch the parameters change, and the compiled arm follows Drake's plant
    set_arm_parameters(plant, ctx, (1.1, 0.9), 0.25)
    p, g = lumped_parameters(plant, ctx)
    assert not np.allclose(p, PAPER_P)
    vec = pack_plant(p, g, 0.0, [50.0])
    for _ in range(50):
        q, v, tau = rng.uniform(-3, 3, 2), rng.normal(0, 3, 2), rng.normal(0, 50, 2)
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        plant.get_actuation_input_port().FixValue(ctx, tau)
        drake_qdd = plant.EvalTimeDerivatives(ctx).CopyToVector()[2:]
        np.testing.assert_allclose(forward_dynamics(vec, q, v, tau), drake_qdd, rtol=1e-10,
                                   atol=1e-10)


@pytest.mark.parametrize("mismatch", [((1.0, 1.0), 0.0), ((1.1, 0.9), 0.25)])
def test_arm_dynamics_is_the_closed_form_and_the_fused_fast_path(rng, mismatch):
    """The one dynamics object on the paper's arm equals both closed forms to 1e-12.

    ArmDynamics of the shipped model (as the baselines, ``verify`` and the feasibility
    column build it) against Section 4 in NumPy and the C closed form of the fused loop.
    """
    from drake_fxt.math.plant_model import coriolis_matrix, gravity_vector, mass_matrix
    from drake_fxt.plant.arm import simulated_arm
    from drake_fxt.plant.dynamics import ArmDynamics
    from drake_fxt.plant.model import paper_model

    arm, ctx = simulated_arm(paper_model(), *mismatch)
    p, g = lumped_parameters(arm.plant, ctx)
    vec = pack_plant(p, g, 0.0, [50.0])
    for dyn in (ArmDynamics.of_arm(arm, ctx), ArmDynamics(arm.plant, ctx)):
        np.testing.assert_array_equal(dyn.damping, [0.0, 0.0])
        for _ in range(50):
            q, v, tau = rng.uniform(-3, 3, 2), rng.normal(0, 3, 2), rng.normal(0, 50, 2)
            M, Cv, G = dyn.terms(q, v)
            _close(M, mass_matrix(q, p), scale=1.0)
            _close(Cv, coriolis_matrix(q, v, p) @ v, scale=1.0)
            _close(G, gravity_vector(q, p, g), scale=1.0)
            want = np_forward_dynamics(q, v, tau, p, g)
            _close(dyn.forward_dynamics(q, v, tau), want, scale=1.0)
            _close(forward_dynamics(vec, q, v, tau), want, scale=1.0)


def test_lumped_parameters_reject_another_arm():
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from drake_fxt.plant.arm import ARM_MODEL

    # the same arm with its second joint about z: not the planar arm of Section 4
    sdf = ARM_MODEL.read_text()
    head, tail = sdf.split('<joint name="joint2"', 1)
    tail = tail.replace("<xyz>1 0 0</xyz>", "<xyz>0 0 1</xyz>", 1)
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModelsFromString(head + '<joint name="joint2"' + tail, "sdf")
    plant.Finalize()
    with pytest.raises(ValueError, match="not the planar 2-link arm"):
        lumped_parameters(plant, plant.CreateDefaultContext())


@pytest.mark.parametrize("ablation", [None, "prescribed_performance", "fixed_time_surface"])
def test_whole_loop_agrees_with_the_numpy_closed_loop(paper_config, rng, ablation):
    from drake_fxt.reference import closed_loop_rhs

    cfg = paper_config
    if ablation is not None:
        p = cfg.controller.params
        cfg = with_kind(cfg, "paper", dataclasses.replace(
            p, ablation=dataclasses.replace(p.ablation, **{ablation: False})))
    P = control_params(cfg.controller.params)
    traj = _traj(cfg)
    f = closed_loop_rhs(cfg)
    params = pack_params(P, traj)
    plant = pack_plant(PAPER_P, PAPER_G, cfg.scenario.disturbance_amplitude, cfg.u_max())
    for _ in range(200):
        t, q, qdot, hbar, theta, tau = _random_state(P, traj, rng)
        X = np.r_[q, qdot, hbar, theta, tau]
        c = closed_loop(params, plant, t, X)
        assert c.code == OK
        want = f(t, X)
        sg = controller_signals(t, q, qdot, *sinusoidal_reference(
            t, traj.offset, traj.cos_amplitude, traj.sin_amplitude, traj.frequency),
            hbar, theta, tau, P)
        big = np.abs(P.M0 * sg.h * sg.S2)
        _close(c.xdot[:2], want[:2])
        # qddot and hbar_dot see v (through u = sat(v) and u - v): v's rounding scale
        _close(c.xdot[2:4], want[2:4], scale=1.0 + np.max(big))
        _close(c.xdot[4:6], want[4:6], scale=1.0 + big / P.M0)
        _close(c.xdot[6:], want[6:])


def test_bad_arguments_name_the_field(paper_config):
    P = control_params(paper_config.controller.params)
    traj = _traj(paper_config)
    params = pack_params(P, traj)
    with pytest.raises(ValueError, match="xc: expected 4 values, got 3"):
        evaluate(params, 0.0, np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError, match="params: not a vector made by pack_params"):
        evaluate(params[:-1], 0.0, np.zeros(4), np.zeros(4))
    with pytest.raises(ValueError, match="p: the 2-link arm has 5 lumped parameters"):
        pack_plant([1.0, 2.0], 9.8, 0.0, [50.0])
    big = dataclasses.replace(P, M0=np.ones(40))
    with pytest.raises(ValueError, match="at most 32 joints"):
        pack_params(big, traj)


def _fix(system, ctx, t, xc, **inputs):
    """Set time and state of ``ctx`` and fix the named inputs of ``system``."""
    ctx.SetTime(t)
    ctx.SetContinuousState(xc)
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(ctx, value)


def _assert_system_matches_math(system, ctx, P, t, q, qdot, d, hbar, theta, tau, u):
    """The controller's outputs and derivatives at ``ctx`` against :func:`_math`."""
    n = P.n
    sg, hd, th, ta = _math(P, t, q, qdot, d, hbar, theta, tau, u)
    big = np.abs(P.M0 * sg.h * sg.S2)
    _close(system.GetOutputPort("commanded_torque").Eval(ctx), sg.v, scale=1.0 + big)
    _close(system.GetOutputPort("sliding_surface").Eval(ctx), sg.s)
    np.testing.assert_array_equal(system.GetOutputPort("controller_state").Eval(ctx),
                                  np.r_[hbar, theta, tau])
    xdot = system.EvalTimeDerivatives(ctx).CopyToVector()
    _close(xdot[:n], hd, scale=1.0 + big / P.M0)
    _close(xdot[n:], [th, ta])


def test_compiled_controller_system_with_fixed_inputs(paper_config, rng):
    """The desired state comes from the desired_state input (n = 3, random values)."""
    from drake_fxt.systems.compiled import CompiledFixedTimeController

    n = 3
    P = _params_for(control_params(paper_config.controller.params), n, rng)
    sys = CompiledFixedTimeController(P)
    assert [sys.get_input_port(i).get_name() for i in range(sys.num_input_ports())] == [
        "plant_state", "desired_state", "applied_torque"]
    ctx = sys.CreateDefaultContext()
    np.testing.assert_array_equal(ctx.get_continuous_state_vector().CopyToVector(), 0.0)
    for _ in range(20):
        t, d, q, qdot, hbar, theta, tau = _random_desired(P, rng)
        u = rng.uniform(-50, 50, n)
        _fix(sys, ctx, t, np.r_[hbar, theta, tau], plant_state=np.r_[q, qdot],
             desired_state=d, applied_torque=u)
        _assert_system_matches_math(sys, ctx, P, t, q, qdot, d, hbar, theta, tau, u)
    # a new desired state alone (same time and states): the outputs follow it
    d2 = d + rng.normal(0.0, 0.01, 3 * n)
    sys.GetInputPort("desired_state").FixValue(ctx, d2)
    _assert_system_matches_math(sys, ctx, P, t, q, qdot, d2, hbar, theta, tau, u)
    ft = feedthrough(sys)
    for src in ("plant_state", "desired_state"):
        assert ft[(src, "commanded_torque")] and ft[(src, "sliding_surface")]
        assert not ft[(src, "controller_state")]
    assert not ft[("applied_torque", "commanded_torque")]  # no algebraic loop via sat(v)
    assert not ft[("applied_torque", "sliding_surface")]
    assert not ft[("applied_torque", "controller_state")]
    # outside the envelope the system raises, as FixedTimeController does
    from drake_fxt.systems.paper_systems import EnvelopeViolationError

    sys.GetInputPort("plant_state").FixValue(ctx, np.r_[q + 5.0, qdot])
    with pytest.raises(EnvelopeViolationError, match="joint 1 left the prescribed envelope"):
        sys.GetOutputPort("commanded_torque").Eval(ctx)


def test_compiled_controller_gains_live_in_the_context(paper_config, rng):
    """set_control_params changes one context only; a clone keeps it; sizes are checked."""
    from drake_fxt.systems.compiled import CompiledFixedTimeController
    from drake_fxt.systems.paper_systems import EnvelopeViolationError

    n = 3
    P = _params_for(control_params(paper_config.controller.params), n, rng)
    P2 = _params_for(P, n, rng)
    sys = CompiledFixedTimeController(P)
    ctx, other = sys.CreateDefaultContext(), sys.CreateDefaultContext()
    sys.set_control_params(ctx, P2)
    clone = ctx.Clone()
    t, d, q, qdot, hbar, theta, tau = _random_desired(P2, rng)
    u = rng.uniform(-50, 50, n)
    for c in (ctx, other, clone):
        _fix(sys, c, t, np.r_[hbar, theta, tau], plant_state=np.r_[q, qdot], desired_state=d,
             applied_torque=u)
    _assert_system_matches_math(sys, ctx, P2, t, q, qdot, d, hbar, theta, tau, u)
    _assert_system_matches_math(sys, clone, P2, t, q, qdot, d, hbar, theta, tau, u)
    v_other = sys.GetOutputPort("commanded_torque").Eval(other)
    assert np.max(np.abs(v_other - sys.GetOutputPort("commanded_torque").Eval(ctx))) > 1e-6
    # the output's cache follows the parameter: back to P, the same value as a fresh context
    sys.set_control_params(ctx, P)
    np.testing.assert_array_equal(sys.GetOutputPort("commanded_torque").Eval(ctx), v_other)
    # the envelope's message names the bounds of the context's k1, k2
    wide = dataclasses.replace(P2, k2=P2.k2 * 3.0)
    sys.set_control_params(ctx, wide)
    sys.GetInputPort("plant_state").FixValue(ctx, np.r_[q + 50.0, qdot])
    sigma = performance_function(t, wide.sigma0, wide.sigma_inf, wide.varpi)[0]
    with pytest.raises(EnvelopeViolationError) as err:
        sys.GetOutputPort("commanded_torque").Eval(ctx)
    assert err.value.upper == pytest.approx(wide.k2[err.value.joint] * sigma[err.value.joint])
    with pytest.raises(ValueError, match="P has 2 joints .* made for 3"):
        sys.set_control_params(ctx, control_params(paper_config.controller.params))


def test_non_finite_desired_state_is_an_error_naming_the_input(paper_config, rng):
    from drake_fxt.compiled import DESIRED_NONFINITE
    from drake_fxt.systems.compiled import CompiledFixedTimeController, DesiredStateError

    P = control_params(paper_config.controller.params)
    t, d, q, qdot, hbar, theta, tau = _random_desired(P, rng)
    d[4] = np.nan  # q_d_dot of joint 1
    c = evaluate(pack_params(P), t, np.r_[q, qdot], np.r_[hbar, theta, tau], desired=d)
    assert c.code == DESIRED_NONFINITE
    # before a non-finite plant state too: it does not come from the integrator's trial stage
    c = evaluate(pack_params(P), t, np.r_[q, np.nan, 0.0], np.r_[hbar, theta, tau], desired=d)
    assert c.code == DESIRED_NONFINITE
    sys = CompiledFixedTimeController(P)
    ctx = sys.CreateDefaultContext()
    _fix(sys, ctx, t, np.r_[hbar, theta, tau], plant_state=np.r_[q, qdot], desired_state=d,
         applied_torque=np.zeros(2))
    for port in ("commanded_torque", "sliding_surface"):
        with pytest.raises(DesiredStateError, match="desired_state: a non-finite value at t"):
            sys.GetOutputPort(port).Eval(ctx)
    with pytest.raises(DesiredStateError):
        sys.EvalTimeDerivatives(ctx)


def _contexts_and_outputs(P, rng, count):
    """A controller, ``count`` contexts of it at random inputs, and each one's outputs alone."""
    from drake_fxt.systems.compiled import CompiledFixedTimeController

    sys = CompiledFixedTimeController(P)
    contexts = []
    for _ in range(count):
        ctx = sys.CreateDefaultContext()
        t, d, q, qdot, hbar, theta, tau = _random_desired(P, rng)
        _fix(sys, ctx, t, np.r_[hbar, theta, tau], plant_state=np.r_[q, qdot],
             desired_state=d, applied_torque=rng.uniform(-50, 50, P.n))
        ctx.DisableCaching()
        contexts.append(ctx)
    return sys, contexts, [_uncached_outputs(sys, ctx) for ctx in contexts]


def _uncached_outputs(sys, ctx):
    """v, s and the derivatives at ``ctx`` (caching off: each is a compiled call)."""
    return [sys.GetOutputPort("commanded_torque").Eval(ctx),
            sys.GetOutputPort("sliding_surface").Eval(ctx),
            sys.EvalTimeDerivatives(ctx).CopyToVector()]


def test_contexts_of_one_controller_evaluated_interleaved_keep_their_own_outputs(P, rng):
    """Each compiled call is read before the next, so contexts may share a thread's buffer."""
    sys, contexts, alone = _contexts_and_outputs(P, rng, 3)
    for k in range(30):
        i = (5 * k) % 3
        for got, want in zip(_uncached_outputs(sys, contexts[i]), alone[i], strict=True):
            np.testing.assert_array_equal(got, want)


def test_threads_evaluating_their_own_contexts_do_not_share_scratch(P, rng):
    """Two threads, one context each, switching as often as Python allows: each its outputs."""
    import sys as python
    import threading

    ctrl, contexts, alone = _contexts_and_outputs(P, rng, 2)
    wrong = []

    def work(i):
        for _ in range(1500):
            got = _uncached_outputs(ctrl, contexts[i])
            if not all(np.array_equal(g, w) for g, w in zip(got, alone[i], strict=True)):
                wrong.append(i)
                return

    interval = python.getswitchinterval()
    python.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        python.setswitchinterval(interval)
    assert wrong == []


def test_deprecated_trajectory_argument(paper_config, rng):
    """CompiledFixedTimeController(P, trajectory): the built-in sinusoid while unconnected."""
    from drake_fxt.systems.compiled import CompiledFixedTimeController

    P = control_params(paper_config.controller.params)
    traj = _traj(paper_config)
    sys = CompiledFixedTimeController(P, traj)
    ctx = sys.CreateDefaultContext()
    t, q, qdot, hbar, theta, tau = _random_state(P, traj, rng)
    u = rng.uniform(-50, 50, 2)
    _fix(sys, ctx, t, np.r_[hbar, theta, tau], plant_state=np.r_[q, qdot], applied_torque=u)
    ref = sinusoidal_reference(t, traj.offset, traj.cos_amplitude, traj.sin_amplitude,
                               traj.frequency)
    _assert_system_matches_math(sys, ctx, P, t, q, qdot, np.concatenate(ref), hbar, theta, tau,
                                u)
    sys.GetInputPort("desired_state").FixValue(ctx, np.concatenate(ref))
    with pytest.raises(ValueError, match="desired_state is connected and a trajectory was given"):
        sys.GetOutputPort("commanded_torque").Eval(ctx)


def _controller_diagram(P, desired, plant_state, xc0=None, **kwargs):
    """The controller alone, its inputs from constant sources; nothing logged."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_fxt.systems.compiled import CompiledFixedTimeController

    builder = DiagramBuilder()
    ctrl = builder.AddNamedSystem("controller", CompiledFixedTimeController(P, **kwargs))
    for name, value in (("plant_state", plant_state), ("desired_state", desired),
                        ("applied_torque", np.zeros(P.n))):
        src = builder.AddSystem(ConstantVectorSource(np.asarray(value, float)))
        builder.Connect(src.get_output_port(), ctrl.GetInputPort(name))
    sim = Simulator(builder.Build())
    sim.get_mutable_integrator().set_fixed_step_mode(True)
    sim.get_mutable_integrator().set_maximum_step_size(1e-3)
    if xc0 is not None:
        ctrl.GetMyMutableContextFromRoot(sim.get_mutable_context()).SetContinuousState(xc0)
    return sim, ctrl


def test_a_bad_accepted_state_stops_the_run_with_nothing_logged(paper_config):
    """The per-step check: at initialisation and after every step, whatever is logged."""
    from drake_fxt.systems.compiled import StateDivergedError

    # no envelope (16): a far-off state is then evaluated without EnvelopeViolationError
    P = dataclasses.replace(control_params(paper_config.controller.params),
                            prescribed_performance=False)
    d, x = np.zeros(6), np.r_[0.1, -0.1, 0.0, 0.0]
    for plant_state, xc0 in ((np.r_[x[:2], 2e6, 0.0], None), (x, [0.0, 0.0, -2e6, 0.0])):
        sim, _ = _controller_diagram(P, d, plant_state, xc0)
        with pytest.raises(StateDivergedError, match=r"diverged \(\|x\| > 1e\+06\) at t = 0 s"):
            sim.Initialize()
        sim, _ = _controller_diagram(P, d, plant_state, xc0, check_every_step=False)
        sim.Initialize()  # no other part of the system stops it
    # a state that becomes non-finite during the run: stopped after that step
    for check in (True, False):
        sim, ctrl = _controller_diagram(P, d, x, check_every_step=check)
        sim.Initialize()
        sim.AdvanceTo(0.002)
        ctrl.GetMyMutableContextFromRoot(sim.get_mutable_context()).SetContinuousState(
            [np.nan, 0.0, 0.0, 0.0])
        if check:
            with pytest.raises(StateDivergedError, match="non-finite at t = 0.003 s"):
                sim.AdvanceTo(0.01)
        else:
            sim.AdvanceTo(0.01)
            assert sim.get_context().get_time() == 0.01


def test_controller_fed_by_a_trajectory_source(paper_config):
    """A Drake TrajectorySource (port y0, output_derivative_order=2) drives the arm."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Saturation, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from drake_fxt.plant.arm import add_arm
    from drake_fxt.systems.compiled import CompiledFixedTimeController

    P = control_params(paper_config.controller.params)
    u_max = paper_config.u_max()
    pp = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 1.0, 2.0], np.array([[1.4, 0.9, 0.5], [0.8, 1.2, 0.6]]), np.zeros(2),
        np.zeros(2))
    builder = DiagramBuilder()
    plant = add_arm(builder)
    src = builder.AddNamedSystem("desired", TrajectorySource(pp, output_derivative_order=2))
    ctrl = builder.AddNamedSystem("controller", CompiledFixedTimeController(P))
    sat = builder.AddNamedSystem("saturation", Saturation(-u_max, u_max))
    builder.Connect(plant.GetOutputPort("state"), ctrl.GetInputPort("plant_state"))
    builder.Connect(src.GetOutputPort("y0"), ctrl.GetInputPort("desired_state"))
    builder.Connect(ctrl.GetOutputPort("commanded_torque"), sat.get_input_port())
    builder.Connect(sat.get_output_port(), ctrl.GetInputPort("applied_torque"))
    builder.Connect(sat.get_output_port(), plant.get_actuation_input_port())
    sim = Simulator(builder.Build())
    ApplySimulatorConfig(paper_config.simulator, sim)
    root = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), pp.value(0.0).ravel())
    sim.AdvanceTo(1.5)
    t = root.get_time()
    pctx = plant.GetMyContextFromRoot(root)
    q, qdot = plant.GetPositions(pctx), plant.GetVelocities(pctx)
    d = np.concatenate([pp.EvalDerivative(t, k).ravel() for k in range(3)])
    # the controller used this trajectory: its output is the math's with pp's values
    xc = ctrl.GetOutputPort("controller_state").Eval(ctrl.GetMyContextFromRoot(root))
    sg = _math(P, t, q, qdot, d, xc[:2], xc[2], xc[3], 0.0)[0]
    _close(ctrl.GetOutputPort("commanded_torque").Eval(ctrl.GetMyContextFromRoot(root)), sg.v,
           scale=1.0 + np.abs(P.M0 * sg.h * sg.S2))
    # and tracked it: joint 1's q_d fell by 0.78 rad, the tracking error is below 0.05 rad
    assert pp.value(0.0)[0, 0] - d[0] > 0.75
    assert np.all(np.abs(q - d[:2]) < 0.05)


def test_fused_loop_system_outputs(paper_config, rng):
    from drake_fxt.closed_loop import make_closed_loop
    from drake_fxt.systems.compiled import FUSED_SIGNALS, StateDivergedError

    loop = make_closed_loop(paper_config, log=False)
    sys = loop.systems["closed_loop"]
    assert sys.num_input_ports() == 0
    ctx = sys.CreateDefaultContext()
    P = control_params(paper_config.controller.params)
    traj = _traj(paper_config)
    t, q, qdot, hbar, theta, tau = _random_state(P, traj, rng)
    ctx.SetTime(t)
    X = np.r_[q, qdot, hbar, theta, tau]
    ctx.SetContinuousState(X)
    np.testing.assert_array_equal(sys.GetOutputPort("closed_loop_state").Eval(ctx), X)
    sig = sys.GetOutputPort("signals").Eval(ctx).reshape(len(FUSED_SIGNALS), 2)
    ref, sg, *_ = _reference(P, traj, t, q, qdot, hbar, theta, tau, 0.0)
    big = np.abs(P.M0 * sg.h * sg.S2)
    _close(sig[FUSED_SIGNALS.index("v")], sg.v, scale=1.0 + big)
    np.testing.assert_array_equal(sig[FUSED_SIGNALS.index("u")],
                                  np.clip(sig[FUSED_SIGNALS.index("v")], -50.0, 50.0))
    _close(sig[FUSED_SIGNALS.index("s")], sg.s)
    for k, name in enumerate(("q_d", "q_d_dot", "q_d_ddot")):
        _close(sig[FUSED_SIGNALS.index(name)], ref[k])
    # a diverged state: the derivatives are still computed (a trial stage is then
    # rejected by error control); the logged signals raise (an accepted state)
    ctx.SetContinuousState(np.r_[q, 3e6, 0.0, hbar, theta, tau])
    assert sys.EvalTimeDerivatives(ctx).CopyToVector().shape == (8,)
    with pytest.raises(StateDivergedError, match="diverged"):
        sys.GetOutputPort("signals").Eval(ctx)
    ctx.SetContinuousState(np.r_[q, np.nan, 0.0, hbar, theta, tau])
    assert np.isnan(sys.EvalTimeDerivatives(ctx).CopyToVector()).any()
    with pytest.raises(StateDivergedError, match="non-finite"):
        sys.GetOutputPort("signals").Eval(ctx)


def test_fused_loop_needs_the_two_link_arm(paper_config):
    from drake_fxt.systems.compiled import CompiledClosedLoop

    P = control_params(paper_config.controller.params)
    P3 = dataclasses.replace(P, M0=np.ones(3))
    with pytest.raises(ValueError, match="fused loop's arm has 2 joints, got 3"):
        CompiledClosedLoop(P3, _traj(paper_config), pack_plant(PAPER_P, PAPER_G, 0.0, [50.0]))


def test_nan_torque_stays_nan_through_the_saturation(paper_config):
    """sat(NaN) is NaN in Drake's Saturation and in np.clip: the compiled law agrees."""
    # m2 < n2: |S1|^((m2-n2)/n2) at S1 = 0 is inf, times 0
    P = dataclasses.replace(control_params(paper_config.controller.params),
                            prescribed_performance=False, m2=17, n2=23)
    traj = _traj(paper_config)
    t = 0.3
    qd, qd_dot, _ = sinusoidal_reference(t, traj.offset, traj.cos_amplitude,
                                         traj.sin_amplitude, traj.frequency)
    c = evaluate(pack_params(P, traj), t, np.r_[qd, qd_dot], np.zeros(4), umax=[50.0, 50.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        sg = controller_signals(t, qd, qd_dot, *sinusoidal_reference(
            t, traj.offset, traj.cos_amplitude, traj.sin_amplitude, traj.frequency),
            np.zeros(2), 0.0, 0.0, P)
    assert np.isnan(sg.v).all() and np.isnan(np.clip(sg.v, -50, 50)).all()
    assert np.isnan(c["v"]).all() and np.isnan(c["u"]).all()


def test_kernel_binds_once_and_checks_its_arguments(paper_config):
    from drake_fxt.compiled import out_size, require_extension

    ext = require_extension()
    P = control_params(paper_config.controller.params)
    params = pack_params(P, _traj(paper_config))
    out, xdot = np.zeros(out_size(2)), np.zeros(8)
    plant = pack_plant(PAPER_P, PAPER_G, 0.3, [50.0])
    k = ext.Kernel(params, plant, out, xdot)
    X = np.r_[1.4, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert k.closed_loop(0.0, X) == OK
    np.testing.assert_array_equal(xdot, closed_loop(params, plant, 0.0, X).xdot)
    with pytest.raises(RuntimeError, match="already initialised"):
        k.__init__(params, plant, out, xdot)
    assert k.closed_loop(0.0, X) == OK  # still bound to the first buffers
    with pytest.raises(RuntimeError, match="not initialised"):
        ext.Kernel.__new__(ext.Kernel).closed_loop(0.0, X)
    no_plant = ext.Kernel(params, None, out, None)
    with pytest.raises(ValueError, match="no plant"):
        no_plant.closed_loop(0.0, X)
    with pytest.raises(ValueError, match="X: expected 8 values, got 7"):
        k.closed_loop(0.0, X[:7])
    with pytest.raises(ValueError, match="out: expected 24 values, got 23"):
        ext.Kernel(params, plant, out[:23].copy(), xdot)
    with pytest.raises(TypeError, match="x: expected a contiguous float64 array"):
        no_plant.evaluate(0.0, np.zeros(4, dtype=np.float32), np.zeros(4), None)
    with pytest.raises(TypeError):
        k.closed_loop("now", X)
    bad = params.copy()
    bad[0] = 2.5
    with pytest.raises(ValueError, match="params: not a vector made by pack_params"):
        ext.Kernel(bad, None, out, None)


def test_kernel_evaluate_arguments_and_check(paper_config, rng):
    """Keywords, the desired argument's checks, params without a trajectory, check(x, xc)."""
    from drake_fxt.compiled import out_size, require_extension

    ext = require_extension()
    P = control_params(paper_config.controller.params)
    out = np.zeros(out_size(2))
    t, d, q, qdot, hbar, theta, tau = _random_desired(P, rng)
    x, xc, umax = np.r_[q, qdot], np.r_[hbar, theta, tau], np.full(2, 50.0)
    k = ext.Kernel(pack_params(P, _traj(paper_config)), None, out, None)
    assert k.evaluate(t, x, xc, None, umax, d) == OK
    positional = out.copy()
    out[:] = np.nan
    assert k.evaluate(t, x, xc, None, desired=d, umax=umax) == OK
    np.testing.assert_array_equal(out, positional)
    assert k.evaluate(t=t, x=x, xc=xc, u=None, umax=umax, desired=d) == OK
    np.testing.assert_array_equal(out, positional)
    # desired=None: the built-in sinusoid (this state may be outside (16) around it)
    k.evaluate(t, x, xc, None, umax, None)
    traj = _traj(paper_config)
    q_d = slice(OUTPUTS.index("q_d") * 2, OUTPUTS.index("q_d") * 2 + 2)
    _close(out[q_d], sinusoidal_reference(t, traj.offset, traj.cos_amplitude,
                                          traj.sin_amplitude, traj.frequency)[0])
    for call, err, msg in (
            (lambda: k.evaluate(t, x, xc, None, umax, d[:5]), ValueError,
             "desired: expected 6 values, got 5"),
            (lambda: k.evaluate(t, x, xc, None, desired=d.astype(np.float32)), TypeError,
             "desired: expected a contiguous float64 array"),
            (lambda: k.evaluate(t, x, xc, None, umax, d, None, 0), TypeError,
             "at most 7 arguments"),
            (lambda: k.evaluate(t, x, xc, None, umax, d, 0), TypeError, "bytes-like"),
            (lambda: k.evaluate(t, x, xc, None, umax, d, np.zeros(3)), ValueError,
             "params: not a vector made by pack_params"),
            (lambda: k.evaluate(t, x, xc, None, umax, umax=umax), TypeError,
             "multiple values for argument 'umax'"),
            (lambda: k.evaluate(t, x, xc, None, wanted=d), TypeError,
             "unexpected keyword argument 'wanted'"),
            (lambda: k.evaluate(t, x, xc, desired=d), TypeError,
             "missing required argument 'u'")):
        with pytest.raises(err, match=msg):
            call()
    no_traj = ext.Kernel(pack_params(P), None, out, None)
    assert no_traj.evaluate(t, x, xc, None, umax, d) == OK
    np.testing.assert_array_equal(out, positional)
    with pytest.raises(ValueError, match=r"desired: required.*pack_params\(P, None\)"):
        no_traj.evaluate(t, x, xc, None, umax)
    with pytest.raises(ValueError, match="fused loop needs the built-in trajectory"):
        ext.Kernel(pack_params(P), pack_plant(PAPER_P, PAPER_G, 0.0, [50.0]), out,
                   np.zeros(8))
    # check(x, xc): the state codes of evaluate() without the chain
    assert k.check(x, xc) == OK
    assert k.check(np.r_[q, 2e6, 0.0], xc) == DIVERGED_CODE
    assert k.check(x, np.r_[hbar, -2e6, tau]) == DIVERGED_CODE
    assert k.check(np.r_[q, 2e6, 0.0], np.r_[hbar, np.nan, tau]) == NONFINITE
    assert k.check(np.r_[q, np.inf, 0.0], xc) == NONFINITE
    with pytest.raises(ValueError, match="xc: expected 4 values, got 3"):
        k.check(x, xc[:3])


def test_outputs_follow_time_and_state(paper_config, rng):
    """The declared prerequisites: a new time or state gives new outputs, not stale ones."""
    from drake_fxt.closed_loop import make_closed_loop
    from drake_fxt.systems.compiled import CompiledFixedTimeController

    P = control_params(paper_config.controller.params)
    traj = _traj(paper_config)
    t, q, qdot, hbar, theta, tau = _random_state(P, traj, rng)
    ctrl = CompiledFixedTimeController(P, traj)
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("plant_state").FixValue(ctx, np.r_[q, qdot])
    ctrl.GetInputPort("applied_torque").FixValue(ctx, np.zeros(2))
    ctx.SetTime(t)
    ctx.SetContinuousState(np.r_[hbar, theta, tau])
    ports = [ctrl.GetOutputPort(k) for k in ("commanded_torque", "sliding_surface")]
    before = [p.Eval(ctx).copy() for p in ports]
    ctx.SetTime(t + 1e-3)
    after_t = [p.Eval(ctx).copy() for p in ports]
    ctx.SetContinuousState(np.r_[hbar + 0.1, theta, tau])
    after_x = [p.Eval(ctx).copy() for p in ports]
    for b, a, x in zip(before, after_t, after_x, strict=True):
        assert not np.array_equal(a, b) and not np.array_equal(x, a)
    fused = make_closed_loop(paper_config, log=False).systems["closed_loop"]
    ctx = fused.CreateDefaultContext()
    ctx.SetTime(t)
    ctx.SetContinuousState(np.r_[q, qdot, hbar, theta, tau])
    port = fused.GetOutputPort("signals")
    b = port.Eval(ctx).copy()
    ctx.SetTime(t + 1e-3)
    a = port.Eval(ctx).copy()
    ctx.SetContinuousState(np.r_[q, qdot + 0.1, hbar, theta, tau])
    assert not np.array_equal(a, b) and not np.array_equal(port.Eval(ctx), a)


def _fused_and_compiled(cfg):
    """``(loop, root context)`` of the fused and of the compiled implementation of ``cfg``."""
    from drake_fxt.closed_loop import make_closed_loop

    out = []
    for impl in ("fused", "compiled"):
        c = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller,
                                                                    implementation=impl))
        loop = make_closed_loop(c, log=False)
        ctx = loop.diagram.CreateDefaultContext()
        loop.set_initial_conditions(ctx)
        out.append((loop, ctx))
    return out


def _set_both(fused, fctx, mbp, mctx, t, q, qdot, hbar, theta, tau):
    """The same time and state in the fused loop's and the compiled loop's contexts."""
    fctx.SetTime(t)
    mctx.SetTime(t)
    fused.systems["closed_loop"].GetMyMutableContextFromRoot(fctx).SetContinuousState(
        np.r_[q, qdot, hbar, theta, tau])
    plant = mbp.systems["plant"]
    pctx = plant.GetMyMutableContextFromRoot(mctx)
    plant.SetPositions(pctx, q)
    plant.SetVelocities(pctx, qdot)
    mbp.systems["controller"].GetMyMutableContextFromRoot(mctx).SetContinuousState(
        np.r_[hbar, theta, tau])


def test_fused_and_multibody_diagrams_agree_with_a_mismatched_arm(paper_config, rng):
    """The fused loop's arm, read off the plant with the mismatch, against the plant itself."""
    from drake_fxt.compare import with_mismatch

    cfg = with_mismatch(paper_config)
    (fused, fctx), (mbp, mctx) = _fused_and_compiled(cfg)
    P = control_params(cfg.controller.params)
    traj = _traj(cfg)
    for _ in range(30):
        _set_both(fused, fctx, mbp, mctx, *_random_state(P, traj, rng))
        def xdot(system, root):  # a subsystem's derivatives, its inputs from the diagram
            return system.EvalTimeDerivatives(system.GetMyContextFromRoot(root)).CopyToVector()

        f_x = xdot(fused.systems["closed_loop"], fctx)
        m_p = xdot(mbp.systems["plant"], mctx)
        m_c = xdot(mbp.systems["controller"], mctx)
        np.testing.assert_allclose(f_x, np.r_[m_p, m_c], rtol=1e-9, atol=1e-9)


def test_fused_named_outputs_are_the_other_implementations_ports(paper_config, rng):
    """named_outputs() and the diagram's named ports equal the compiled loop's, name by name."""
    from drake_fxt.systems.compiled import FUSED_NAMED_OUTPUTS

    (fused, fctx), (mbp, mctx) = _fused_and_compiled(paper_config)
    assert tuple(fused.systems["closed_loop"].named_outputs()) == FUSED_NAMED_OUTPUTS
    assert fused.signal_names == mbp.signal_names
    P = control_params(paper_config.controller.params)
    for _ in range(10):
        _set_both(fused, fctx, mbp, mctx, *_random_state(P, _traj(paper_config), rng))
        for name in fused.signal_names:
            got, want = fused.signal(name, fctx), mbp.signal(name, mctx)
            assert got.shape == want.shape, name
            _close(got, want)


def _scaled(P, rng):
    """P with the scaled RBF form (controller.rbf.form: scaled) over random joint ranges."""
    n = P.n
    lo = rng.uniform(-3.0, 0.0, n)
    offset, half = scaled_input_map(lo, lo + rng.uniform(0.5, 5.0, n), rng.uniform(0.5, 5.0, n))
    return dataclasses.replace(P, rbf_offset=offset, rbf_half_range=half,
                               rbf_factor_max=rbf_factor_max(P.rbf_centers, P.eta))


@pytest.mark.parametrize("form", ["paper", "scaled"])
@pytest.mark.parametrize("n", [2, 3, 7])
def test_rbf_forms_agree_with_the_numpy_math(paper_config, rng, n, form):
    """phi^T phi in C equals rbf_sq_norm to 1e-12 in both forms, and so does the chain on it.

    n = 2 with the paper form is the default config's own ControlParams.
    """
    P0 = control_params(paper_config.controller.params)
    P = P0 if n == 2 else _params_for(P0, n, rng)
    if form == "scaled":
        P = _scaled(P, rng)
    assert P.rbf_scaled == (form == "scaled")
    params = pack_params(P)
    u_max = rng.uniform(20.0, 80.0, n)
    for _ in range(100):
        t, d, q, qdot, hbar, theta, tau = _random_desired(P, rng)
        c = evaluate(params, t, np.r_[q, qdot], np.r_[hbar, theta, tau], u=None, umax=u_max,
                     desired=d)
        want = rbf_sq_norm(np.r_[q, qdot], P.rbf_centers, P.eta, P.rbf_offset,
                           P.rbf_half_range, P.rbf_factor_max)
        _close(c["rbf_sq"], want)
        if form == "scaled":  # the map and the divisors were used, and phi^T phi <= 1
            assert not np.allclose(want, rbf_sq_norm(np.r_[q, qdot], P.rbf_centers, P.eta))
            assert np.all(c["rbf_sq"] <= 1.0)
        _assert_matches_math(c, P, t, q, qdot, d, hbar, theta, tau, None, u_max)

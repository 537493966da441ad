"""Baseline systems against their math, the ablation switches, and a short comparison."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.controllers import InverseDynamicsController, PidController

from drake_fxt.closed_loop import make_closed_loop
from drake_fxt.compare import compare, controller_names, variant, with_mismatch
from drake_fxt.config import ConfigError, config_from_yaml_text
from drake_fxt.controllers.paper import control_params
from drake_fxt.math.baselines import (
    RBF_SMC_MAX_FEATURES,
    closed_form_dynamics,
    computed_torque,
    error_surface,
    pd_gravity,
    rbf_smc_feature_count,
    rbf_smc_torque,
    rbf_smc_weights_dot,
    scaled_parameters,
    sliding_mode_boundary_layer,
)
from drake_fxt.math.control import controller_signals
from drake_fxt.math.plant_model import (
    PAPER_G,
    PAPER_P,
    coriolis_matrix,
    gravity_vector,
    mass_matrix,
)
from drake_fxt.math.trajectory import sinusoidal_reference
from drake_fxt.plant.arm import make_arm_plant, set_arm_parameters, simulated_arm
from drake_fxt.plant.dynamics import ArmDynamics, model_plant
from drake_fxt.plant.model import MODELS_DIR
from drake_fxt.run import simulate
from drake_fxt.systems.baselines import GravityCompensation, RbfSmcController, SlidingModeController


def _state(rng, n=2):
    return tuple(rng.uniform(-1, 1, n) for _ in range(5))


def _feedthrough(system):
    return {(system.get_input_port(i).get_name(), system.get_output_port(j).get_name()):
            system.HasDirectFeedthrough(i, j)
            for i in range(system.num_input_ports()) for j in range(system.num_output_ports())}


@pytest.mark.parametrize("scale", [1.0, 0.8])
def test_inverse_dynamics_controller_is_computed_torque(scale, rng):
    model = make_arm_plant()
    mctx = model.CreateDefaultContext()
    set_arm_parameters(model, mctx, (scale, scale))
    kp, kd = np.array([400.0, 300.0]), np.array([40.0, 30.0])
    idc = InverseDynamicsController(model, kp, np.zeros(2), kd, True, mctx)
    ctx = idc.CreateDefaultContext()
    for _ in range(5):
        q, qdot, qd, qd_dot, qd_ddot = _state(rng)
        idc.get_input_port_estimated_state().FixValue(ctx, np.concatenate([q, qdot]))
        idc.get_input_port_desired_state().FixValue(ctx, np.concatenate([qd, qd_dot]))
        idc.get_input_port_desired_acceleration().FixValue(ctx, qd_ddot)
        np.testing.assert_allclose(
            idc.get_output_port_generalized_force().Eval(ctx),
            computed_torque(q, qdot, qd, qd_dot, qd_ddot, kp, kd,
                            closed_form_dynamics(scaled_parameters(scale))),
            atol=1e-9)


def test_pd_plus_gravity_parts(rng):
    kp, kd = np.array([400.0, 300.0]), np.array([40.0, 30.0])
    pid = PidController(kp, np.zeros(2), kd)
    model = make_arm_plant()
    grav = GravityCompensation(model)
    pctx, gctx = pid.CreateDefaultContext(), grav.CreateDefaultContext()
    q, qdot, qd, qd_dot, _ = _state(rng)
    x = np.concatenate([q, qdot])
    pid.get_input_port_estimated_state().FixValue(pctx, x)
    pid.get_input_port_desired_state().FixValue(pctx, np.concatenate([qd, qd_dot]))
    grav.GetInputPort("plant_state").FixValue(gctx, x)
    g = grav.GetOutputPort("gravity_torque").Eval(gctx)
    np.testing.assert_allclose(g, gravity_vector(q), atol=1e-9)
    np.testing.assert_allclose(pid.get_output_port_control().Eval(pctx) + g,
                               pd_gravity(q, qdot, qd, qd_dot, kp, kd), atol=1e-9)


def test_sliding_mode_controller_matches_math(paper_config, rng):
    """On the paper's arm the controller's model is the closed form of Section 4 (PAPER_P)."""
    args = (np.array([5.0, 4.0]), np.array([3.0, 2.0]), np.array([20.0, 10.0]), 0.05)
    sys = SlidingModeController(*args, *model_plant(paper_config, 1.0))
    ctx = sys.CreateDefaultContext()
    for _ in range(5):
        q, qdot, qd, qd_dot, qd_ddot = _state(rng)
        sys.GetInputPort("plant_state").FixValue(ctx, np.concatenate([q, qdot]))
        sys.GetInputPort("desired_state").FixValue(ctx, np.concatenate([qd, qd_dot, qd_ddot]))
        tau = sliding_mode_boundary_layer(q, qdot, qd, qd_dot, qd_ddot, *args,
                                          closed_form_dynamics(PAPER_P))
        np.testing.assert_allclose(sys.GetOutputPort("commanded_torque").Eval(ctx), tau,
                                   rtol=1e-12, atol=1e-12 * np.max(np.abs(tau)))
        np.testing.assert_allclose(sys.GetOutputPort("sliding_surface").Eval(ctx),
                                   error_surface(q, qdot, qd, qd_dot, args[0]))
    ft = _feedthrough(sys)
    assert all(ft.values())


def test_boundary_layer_saturates_the_switching_term():
    zero = np.zeros(2)
    no_model = closed_form_dynamics(np.zeros(5))
    big = sliding_mode_boundary_layer(np.array([1.0, 1.0]), zero, zero, zero, zero, [5, 5],
                                      [3, 3], [0, 0], 0.05, no_model)
    np.testing.assert_allclose(big, [-3.0, -3.0])  # |s| >> boundary layer: -K sign(s)
    small = sliding_mode_boundary_layer(np.array([1e-3, 0.0]), zero, zero, zero, zero, [5, 5],
                                        [3, 3], [0, 0], 0.05, no_model)
    np.testing.assert_allclose(small, [-3.0 * 5e-3 / 0.05, 0.0])


def test_rbf_smc_controller_matches_math(paper_config, rng):
    c = paper_config.controller.blocks["rbf_smc"]
    sys = RbfSmcController([5.0, 5.0], [20.0, 10.0], 20.0, 0.01, c.rbf_centers, c.eta)
    ctx = sys.CreateDefaultContext()
    assert sys.num_continuous_states() == 625 * 2
    W = rng.normal(0, 0.1, (625, 2))
    ctx.SetContinuousState(W.T.ravel())
    q, qdot, qd, qd_dot, qd_ddot = _state(rng)
    sys.GetInputPort("plant_state").FixValue(ctx, np.concatenate([q, qdot]))
    sys.GetInputPort("desired_state").FixValue(ctx, np.concatenate([qd, qd_dot, qd_ddot]))
    s = error_surface(q, qdot, qd, qd_dot, [5.0, 5.0])
    basis = sys.basis(q, qdot, np.asarray(c.eta, float))
    np.testing.assert_allclose(sys.GetOutputPort("commanded_torque").Eval(ctx),
                               rbf_smc_torque(s, basis, W, [20.0, 10.0]), rtol=1e-12)
    Wd = sys.EvalTimeDerivatives(ctx).CopyToVector().reshape(2, 625).T
    np.testing.assert_allclose(Wd, rbf_smc_weights_dot(s, basis, W, 20.0, 0.01), rtol=1e-12)
    assert sys.GetOutputPort("weight_norm").Eval(ctx)[0] == pytest.approx(np.sum(W * W))
    ft = _feedthrough(sys)
    assert ft[("plant_state", "commanded_torque")] and not ft[("plant_state", "weight_norm")]


# ------------------------------------------------ any arm: the model's M, C, G
THREE_LINK_YAML = """\
scenario:
  model: {file: package://drake_fxt/three_link_arm.urdf}
  t_final: 0.3
  q0: [0.1, 0.2, 0.3]
  q_desired: {offset: [0, 0, 0], cos_amplitude: [0.2, 0.2, 0.2], sin_amplitude: [0, 0, 0],
              frequency: [1, 1, 1]}
controller:
  kind: smc_boundary_layer
  M0: 1.0
  Lambda1: 1.0
  k1: 1.0
  k2: 1.0
  eta: 3.0
"""
THREE_LINK_URDF = MODELS_DIR / "three_link_arm.urdf"


@pytest.fixture(scope="module")
def three_link_cfg():
    return config_from_yaml_text(THREE_LINK_YAML)


def _rel_err(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / float(np.max(np.abs(b)))


@pytest.mark.parametrize("scale", [1.0, 0.8])
def test_arm_dynamics_is_the_closed_form_on_the_paper_arm(paper_config, scale, rng):
    dyn = ArmDynamics(*model_plant(paper_config, scale))
    p = scaled_parameters(scale)
    assert dyn.n == 2
    for _ in range(20):
        q, v, w = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        M, Cw, G = dyn(q, v, w)
        assert _rel_err(M, mass_matrix(q, p)) < 1e-12
        assert _rel_err(Cw, coriolis_matrix(q, v, p) @ w) < 1e-12  # w != v: not the bias term
        assert _rel_err(G, gravity_vector(q, p, PAPER_G)) < 1e-12


def _coriolis_matrix(dyn, q, v):
    """C(q, v) column by column: C e_j."""
    return np.column_stack([dyn.coriolis_times(q, v, e) for e in np.eye(dyn.n)])


def test_coriolis_of_the_three_link_arm_is_christoffel(three_link_cfg, rng):
    """Independent checks of the polarization on an arm with no closed form here.

    ``Mdot - 2C`` is skew-symmetric (finite-difference Mdot), which holds for the
    Christoffel C plus any skew matrix; the Christoffel symbols from finite
    differences of M pin C(q, v) w down for w != v.
    """
    dyn = ArmDynamics(*model_plant(three_link_cfg, 1.0))
    assert dyn.n == 3
    h = 1e-6
    for _ in range(10):
        q, v, w = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        C = _coriolis_matrix(dyn, q, v)
        Mdot = (dyn.mass_matrix(q + h * v) - dyn.mass_matrix(q - h * v)) / (2 * h)
        N = Mdot - 2 * C
        scale = np.max(np.abs(C))
        assert np.max(np.abs(Mdot)) > 1e-3 * scale  # the arm's inertia changes along v
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7 * scale)
        np.testing.assert_allclose(C @ v, dyn.bias(q, v), rtol=1e-12, atol=1e-12 * scale)
        assert not np.allclose(C, C.T, atol=1e-3 * scale)  # C itself is not symmetric
        # dM[k] = dM/dq_k; Gamma_ijk = (dM[k]_ij + dM[j]_ik - dM[i]_jk) / 2
        dM = np.array([(dyn.mass_matrix(q + h * e) - dyn.mass_matrix(q - h * e)) / (2 * h)
                       for e in np.eye(3)])
        gamma = 0.5 * (np.einsum("kij->ijk", dM) + np.einsum("jik->ijk", dM)
                       - np.einsum("ijk->ijk", dM))
        np.testing.assert_allclose(dyn.coriolis_times(q, v, w),
                                   np.einsum("ijk,j,k->i", gamma, w, v),
                                   atol=1e-7 * scale * np.max(np.abs(w)))


def test_arm_dynamics_leaves_the_context_and_refuses_floating_bases(three_link_cfg):
    plant, ctx = model_plant(three_link_cfg, 1.0)
    q_before = plant.GetPositions(ctx).copy()
    ArmDynamics(plant, ctx).mass_matrix([0.3, 0.2, 0.1])
    np.testing.assert_array_equal(plant.GetPositions(ctx), q_before)
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import SpatialInertia

    free = MultibodyPlant(0.0)
    free.AddRigidBody("box", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
    free.Finalize()
    with pytest.raises(ValueError, match="7 positions but 6 velocities"):
        ArmDynamics(free)


def test_joint_damping_is_not_in_the_bias_term(rng):
    """Drake applies joint damping as a force, not in CalcBiasTerm: C stays Coriolis only."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    text = THREE_LINK_URDF.read_text()
    assert text.count("<limit ") == 3
    plants = []
    for urdf in (text, text.replace("<limit ", '<dynamics damping="0.7"/><limit ')):
        plant = MultibodyPlant(0.0)
        Parser(plant).AddModelsFromString(urdf, "urdf")
        plant.Finalize()
        plants.append(plant)
    q, v, w = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
    plain, damped = (ArmDynamics(p) for p in plants)
    for a, b in zip(plain(q, v, w), damped(q, v, w), strict=True):
        np.testing.assert_array_equal(a, b)
    # the damping is there: the damped plant's acceleration differs by M^-1 (-0.7 v)
    qdd = []
    for plant in plants:
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        plant.get_actuation_input_port().FixValue(ctx, np.zeros(3))
        qdd.append(plant.EvalTimeDerivatives(ctx).CopyToVector()[3:])
    np.testing.assert_allclose(qdd[1] - qdd[0], np.linalg.solve(plain.mass_matrix(q), -0.7 * v),
                               rtol=1e-9)


def test_model_plant_is_the_config_model_without_the_plant_mismatch(three_link_cfg, rng):
    plant, ctx = model_plant(three_link_cfg, 1.0)
    assert plant.num_positions() == 3 and three_link_cfg.n == 3
    assert [plant.get_joint(j).name() for j in plant.GetJointIndices()
            if plant.get_joint(j).num_velocities()] == ["joint1", "joint2", "joint3"]
    nominal = ArmDynamics(plant, ctx)
    scaled = ArmDynamics(*model_plant(three_link_cfg, 0.8))
    cfg = config_from_yaml_text(THREE_LINK_YAML.replace(
        "  t_final: 0.3\n",
        "  t_final: 0.3\n  plant_mismatch: {link_mass_scale: [1.5, 1, 1.2], payload_mass: 2}\n"))
    of_mismatched_cfg = ArmDynamics(*model_plant(cfg, 1.0))
    arm, arm_ctx = simulated_arm(cfg.scenario.model, cfg.scenario.plant_mismatch.link_mass_scale,
                                 cfg.scenario.plant_mismatch.payload_mass)
    true_arm = ArmDynamics(arm.plant, arm_ctx)
    for _ in range(5):
        q, v, w = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        for a, b, c in zip(nominal(q, v, w), scaled(q, v, w), of_mismatched_cfg(q, v, w),
                           strict=True):
            # every link scaled with its centre of mass and unit inertia kept: M, C, G scale
            np.testing.assert_allclose(b, 0.8 * a, rtol=1e-12, atol=1e-12 * np.max(np.abs(a)))
            np.testing.assert_array_equal(c, a)
        assert _rel_err(true_arm.gravity(q), nominal.gravity(q)) > 0.05
    with pytest.raises(ValueError, match="positive finite"):
        model_plant(three_link_cfg, 0.0)


def _fix(system, ctx, q, qdot, qd, qd_dot, qd_ddot):
    system.GetInputPort("plant_state").FixValue(ctx, np.concatenate([q, qdot]))
    system.GetInputPort("desired_state").FixValue(ctx, np.concatenate([qd, qd_dot, qd_ddot]))


def test_sliding_mode_controller_on_three_links(three_link_cfg, rng):
    b = three_link_cfg.controller.blocks["smc_boundary_layer"]
    model, mctx = model_plant(three_link_cfg, 1.0)
    sys = SlidingModeController(b.Lambda, b.K, b.KD, b.boundary_layer, model, mctx)
    ctx = sys.CreateDefaultContext()
    assert sys.n == 3
    args = (b.Lambda, b.K, b.KD, b.boundary_layer)
    for _ in range(3):
        q, qdot, qd, qd_dot, qd_ddot = _state(rng, 3)
        _fix(sys, ctx, q, qdot, qd, qd_dot, qd_ddot)
        np.testing.assert_allclose(sys.GetOutputPort("commanded_torque").Eval(ctx),
                                   sliding_mode_boundary_layer(q, qdot, qd, qd_dot, qd_ddot,
                                                               *args, ArmDynamics(model, mctx)),
                                   rtol=1e-14)
        np.testing.assert_allclose(sys.GetOutputPort("sliding_surface").Eval(ctx),
                                   error_surface(q, qdot, qd, qd_dot, b.Lambda))
    assert all(_feedthrough(sys).values())
    # On the desired path (e = 0, s = 0) the law is the model's inverse dynamics, Drake's own.
    from pydrake.multibody.tree import MultibodyForces

    q, qdot, _, _, qdd = _state(rng, 3)
    _fix(sys, ctx, q, qdot, q, qdot, qdd)
    c = mctx.Clone()
    model.SetPositions(c, q)
    model.SetVelocities(c, qdot)
    forces = MultibodyForces(model)
    model.CalcForceElementsContribution(c, forces)  # gravity
    tau_id = model.CalcInverseDynamics(c, qdd, forces)
    np.testing.assert_allclose(sys.GetOutputPort("commanded_torque").Eval(ctx), tau_id,
                               rtol=1e-12, atol=1e-12 * np.max(np.abs(tau_id)))
    with pytest.raises(ValueError, match=r"SlidingModeController.K: expected 3 values"):
        SlidingModeController(b.Lambda, [1.0, 2.0], b.KD, b.boundary_layer, model, mctx)


def test_computed_torque_and_pd_gravity_on_three_links(three_link_cfg, rng):
    """Drake's blocks on the model of model_plant against the laws with its ArmDynamics."""
    model, mctx = model_plant(three_link_cfg, 0.8)
    dyn = ArmDynamics(model, mctx)
    kp, kd = np.array([400.0, 300.0, 200.0]), np.array([40.0, 30.0, 20.0])
    idc = InverseDynamicsController(model, kp, np.zeros(3), kd, True, mctx)
    grav = GravityCompensation(model, mctx)
    ictx, gctx = idc.CreateDefaultContext(), grav.CreateDefaultContext()
    q, qdot, qd, qd_dot, qd_ddot = _state(rng, 3)
    idc.get_input_port_estimated_state().FixValue(ictx, np.concatenate([q, qdot]))
    idc.get_input_port_desired_state().FixValue(ictx, np.concatenate([qd, qd_dot]))
    idc.get_input_port_desired_acceleration().FixValue(ictx, qd_ddot)
    np.testing.assert_allclose(idc.get_output_port_generalized_force().Eval(ictx),
                               computed_torque(q, qdot, qd, qd_dot, qd_ddot, kp, kd, dyn),
                               rtol=1e-10, atol=1e-10)
    grav.GetInputPort("plant_state").FixValue(gctx, np.concatenate([q, qdot]))
    g = grav.GetOutputPort("gravity_torque").Eval(gctx)
    np.testing.assert_allclose(-kp * (q - qd) - kd * (qdot - qd_dot) + g,
                               pd_gravity(q, qdot, qd, qd_dot, kp, kd, dyn), rtol=1e-14)
    nominal = ArmDynamics(*model_plant(three_link_cfg, 1.0))
    np.testing.assert_allclose(g, 0.8 * nominal.gravity(q), rtol=1e-12)


def test_baseline_gains_live_in_the_context(paper_config, rng):
    """set_gains changes one context; the outputs follow the math with the new gains."""
    c = paper_config.controller.blocks["rbf_smc"]
    sys = RbfSmcController([5.0, 5.0], [20.0, 10.0], 20.0, 0.01, c.rbf_centers, c.eta)
    ctx, other = sys.CreateDefaultContext(), sys.CreateDefaultContext()
    W = rng.normal(0, 0.1, (625, 2))
    q, qdot, qd, qd_dot, qd_ddot = _state(rng)
    new = {"Lambda": [3.0, 4.0], "Kv": [7.0, 8.0], "Gamma": 2.0, "kappa": 0.5, "eta": [1.5, 2.5]}
    sys.set_gains(ctx, **new)
    for cx in (ctx, other):
        cx.SetContinuousState(W.T.ravel())
        _fix(sys, cx, q, qdot, qd, qd_dot, qd_ddot)
    s = error_surface(q, qdot, qd, qd_dot, new["Lambda"])
    basis = sys.basis(q, qdot, np.array(new["eta"]))
    np.testing.assert_allclose(sys.GetOutputPort("commanded_torque").Eval(ctx),
                               rbf_smc_torque(s, basis, W, new["Kv"]), rtol=1e-12)
    Wd = sys.EvalTimeDerivatives(ctx).CopyToVector().reshape(2, 625).T
    np.testing.assert_allclose(Wd, rbf_smc_weights_dot(s, basis, W, 2.0, 0.5), rtol=1e-12)
    s0 = error_surface(q, qdot, qd, qd_dot, [5.0, 5.0])
    np.testing.assert_allclose(sys.GetOutputPort("sliding_surface").Eval(other), s0, rtol=1e-12)
    with pytest.raises(ValueError, match=r"RbfSmcController.Kv: expected 2 values, got 3"):
        sys.set_gains(ctx, **{**new, "Kv": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match="expected the gains Lambda, Kv, Gamma, kappa, eta"):
        sys.set_gains(ctx, Lambda=[1.0, 1.0])


def test_rbf_smc_controller_on_three_links(paper_config, rng):
    c = paper_config.controller.blocks["rbf_smc"]
    sys = RbfSmcController([5.0] * 3, [20.0, 10.0, 5.0], 20.0, 0.01, c.rbf_centers,
                           [3.0, 4.0, 5.0])
    p = len(c.rbf_centers) ** 6
    assert sys.p == p and sys.num_continuous_states() == 3 * p
    ctx = sys.CreateDefaultContext()
    W = rng.normal(0, 0.01, (p, 3))
    ctx.SetContinuousState(W.T.ravel())
    q, qdot, qd, qd_dot, qd_ddot = _state(rng, 3)
    _fix(sys, ctx, q, qdot, qd, qd_dot, qd_ddot)
    s = error_surface(q, qdot, qd, qd_dot, [5.0] * 3)
    basis = sys.basis(q, qdot, np.array([3.0, 4.0, 5.0]))
    assert basis[0].shape == (p,)
    np.testing.assert_allclose(sys.GetOutputPort("commanded_torque").Eval(ctx),
                               rbf_smc_torque(s, basis, W, [20.0, 10.0, 5.0]), rtol=1e-12)
    Wd = sys.EvalTimeDerivatives(ctx).CopyToVector().reshape(3, p).T
    np.testing.assert_allclose(Wd, rbf_smc_weights_dot(s, basis, W, 20.0, 0.01), rtol=1e-12)


def test_rbf_smc_refuses_a_grid_above_the_cap(paper_config):
    c = paper_config.controller.blocks["rbf_smc"]
    assert rbf_smc_feature_count(3, 5) == 5 ** 6 == RBF_SMC_MAX_FEATURES
    assert rbf_smc_feature_count(4, 3) == 3 ** 8  # the cap is on features, not on n
    with pytest.raises(ValueError, match=r"controller.kind rbf_smc: .* 5\^\(2\*4\) = 390625 "
                                         r"features per joint"):
        RbfSmcController([5.0] * 4, [20.0] * 4, 20.0, 0.01, c.rbf_centers, [3.0] * 4)


# ---------------------------------------------------------------- ablations
HBAR = (0.3, -0.2)


def _signals(P, hbar=HBAR):
    t = 0.7
    ref = sinusoidal_reference(t, [0.6, 0.3], [0.5, 0], [0, 0.8], [1, 1])
    q = ref[0] + np.array([0.05, -0.03])
    return controller_signals(t, q, np.array([0.1, 0.2]), *ref, np.asarray(hbar), 0.4, 0.2, P)


def test_prescribed_performance_switch(paper_config):
    on = control_params(paper_config.controller.params)
    off = control_params(variant(paper_config, "paper_no_prescribed_performance").controller.params)
    a, b = _signals(on), _signals(off)
    np.testing.assert_array_equal(b.S1, b.z1)
    np.testing.assert_array_equal(b.h, [1.0, 1.0])
    assert not np.allclose(a.S1, a.z1) and not np.allclose(a.v, b.v)


def test_linear_surface_switch(paper_config):
    P = control_params(variant(paper_config, "paper_linear_surface").controller.params)
    assert (P.m2, P.n2, P.p2, P.q2) == (1, 1, 1, 1)
    sg = _signals(P)
    np.testing.assert_allclose(sg.s, sg.S2 + (P.Lambda1 + P.Lambda2) * sg.S1
                               - np.array([0.3, -0.2]), rtol=1e-12)
    assert not np.allclose(sg.v, _signals(control_params(paper_config.controller.params)).v)


def test_auxiliary_terms_leave_v_when_hbar_is_zero(paper_config):
    P = control_params(paper_config.controller.params)
    assert not np.allclose(_signals(P).v, _signals(P, hbar=np.zeros(2)).v)


@pytest.fixture(scope="module")
def short_cfg():
    return config_from_yaml_text("scenario:\n  t_final: 0.3\n")


def test_ablated_reference_diagram_drops_its_systems(short_cfg):
    cfg = variant(short_cfg, "paper_no_auxiliary")
    cfg.controller.implementation = "reference"
    loop = make_closed_loop(cfg)
    names = {s.get_name() for s in loop.systems["controller"].GetSystems()}
    assert "auxiliary_system" not in names and "hbar_zero" in names
    assert "hbar" not in loop.layout and not loop.diagram.HasOutputPort("hbar")


def _v_from_the_math(res, rows, *, hbar=None, theta_hat=None, tau_hat=None):
    """v (41) at the logged ``rows``, from the logged state and the given (or logged) internals."""
    sg, P = res.signals, control_params(res.config.controller.params)
    out = []
    for k in rows:
        hb = sg["hbar"][k] if hbar is None else hbar
        th = sg["theta_hat"][k] if theta_hat is None else theta_hat
        ta = sg["tau_hat"][k] if tau_hat is None else tau_hat
        out.append(controller_signals(res.t[k], sg["q"][k], sg["qdot"][k], sg["q_des"][k],
                                      sg["qdot_des"][k], sg["qddot_des"][k], hb, th, ta, P).v)
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("implementation", ["fused", "compiled", "reference"])
def test_ablations_switch_their_part_off(short_cfg, implementation):
    def run(name):
        cfg = variant(short_cfg, name)
        cfg.controller.implementation = implementation
        # 30 ms covers every row compared below (the first 30 samples of the 1 ms log)
        cfg.scenario = dataclasses.replace(cfg.scenario, t_final=0.03)
        return simulate(cfg)

    rows = range(6, 30, 4)
    res_full = run("paper")
    assert np.abs(res_full.signals["hbar"]).max() > 0.1 and res_full.signals["theta_hat"][-1] > 0
    # The full controller's v is the math with its own hbar, theta_hat, tau_hat, and not
    # with those set to zero: the checks below can tell a part that is on from one that is off.
    np.testing.assert_allclose(res_full.signals["v"][rows], _v_from_the_math(res_full, rows),
                               rtol=1e-9, atol=1e-9)
    assert not np.allclose(res_full.signals["v"][rows], _v_from_the_math(res_full, rows,
                                                                         hbar=np.zeros(2)))
    assert not np.allclose(res_full.signals["v"][rows], _v_from_the_math(
        res_full, rows, theta_hat=0.0, tau_hat=0.0))

    res = run("paper_no_auxiliary")
    assert "hbar" not in res.signals and "hbar" not in res.arrays()  # absent, not zeros
    # the controller's own output is (41) with hbar = 0 all along
    np.testing.assert_allclose(res.signals["v"][rows],
                               _v_from_the_math(res, rows, hbar=np.zeros(2)), rtol=1e-9,
                               atol=1e-9)
    # without the auxiliary system v is not corrected for the saturation defect
    assert not np.allclose(res.signals["v"][6:30], res_full.signals["v"][6:30])

    res = run("paper_no_adaptation")
    assert not {"theta_hat", "tau_hat"} & set(res.signals)
    np.testing.assert_allclose(res.signals["v"][rows],
                               _v_from_the_math(res, rows, theta_hat=0.0, tau_hat=0.0),
                               rtol=1e-9, atol=1e-9)


def test_unknown_controller_name(short_cfg):
    with pytest.raises(ConfigError, match="valid names are"):
        variant(short_cfg, "pid")


def test_bad_controller_kind_in_config():
    with pytest.raises(ConfigError, match="controller.kind"):
        config_from_yaml_text("controller:\n  kind: lqr\n")
    with pytest.raises(ConfigError, match="controller.pd_gravity.kp"):
        config_from_yaml_text("controller:\n  kind: pd_gravity\n  pd_gravity: {kp: [1, -1]}\n")
    # a block of a kind that does not run is checked when a run switches to it
    cfg = config_from_yaml_text("controller:\n  pd_gravity: {kp: [1, -1]}\n")
    with pytest.raises(ConfigError, match="controller.pd_gravity.kp"):
        variant(cfg, "pd_gravity")
    with pytest.raises(ConfigError, match="payload_mass"):
        config_from_yaml_text("scenario:\n  plant_mismatch: {payload_mass: -1}\n")


def test_mismatch_changes_the_simulated_plant_only(short_cfg):
    loop = make_closed_loop(with_mismatch(variant(short_cfg, "computed_torque")))
    ctx = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(ctx)
    plant = loop.systems["plant"]
    pctx = plant.GetMyContextFromRoot(ctx)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), [0.0, 0.0])
    g_true = -plant.CalcGravityGeneralizedForces(pctx)
    g_model = gravity_vector([0.0, 0.0])
    from drake_fxt.compare import MISMATCH

    scale, payload = MISMATCH["link_mass_scale"], MISMATCH["payload_mass"]
    # link 2 horizontal: its gravity torque scales, the payload adds m g (1 m lever)
    assert g_true[1] == pytest.approx(scale * g_model[1] + payload * 9.8 * 1.0)
    assert scale != 1.0 and payload > 0
    # the controller's model is still the nominal arm: at rest on q_d = 0 it commands G_model
    controller = loop.systems["controller"]
    cctx = controller.CreateDefaultContext()
    controller.GetInputPort("plant_state").FixValue(cctx, np.zeros(4))
    controller.GetInputPort("desired_state").FixValue(cctx, np.zeros(6))
    np.testing.assert_allclose(controller.GetOutputPort("commanded_torque").Eval(cctx), g_model,
                               rtol=1e-12)


@pytest.mark.slow
def test_short_comparison_has_a_row_per_controller(tmp_path, short_cfg):
    import dataclasses

    names = controller_names()
    # every controller, without figures (output.figure_formats: [], which compare honours)
    bare = dataclasses.replace(short_cfg, output=dataclasses.replace(short_cfg.output,
                                                                     figure_formats=[]))
    rows = compare(bare, names, tmp_path / "all")
    assert [r["controller"] for r in rows] == names
    assert all(r["status"] == "complete" for r in rows)
    text = (tmp_path / "all" / "comparison.csv").read_text().splitlines()
    assert len(text) == 1 + len(names) and text[0].startswith("controller,status")
    assert (tmp_path / "all" / "comparison.md").stat().st_size > 0
    assert not list((tmp_path / "all").rglob("*.png"))
    for n in names:
        assert (tmp_path / "all" / n / "manifest.json").exists()
        d = np.load(tmp_path / "all" / n / "trajectory.npz")
        np.testing.assert_allclose(d["z1"], d["q"] - d["q_des"], atol=1e-12)
        assert np.all(np.abs(d["u"]) <= 50.0)
    # with figures, the overlays of the controllers chosen
    compare(short_cfg, ["paper", "computed_torque"], tmp_path / "two")
    for f in ("overlay_z1.png", "overlay_u.png", "overlay_s.png", "paper/fig01_q1.png",
              "computed_torque/fig01_q1.png"):
        assert (tmp_path / "two" / f).stat().st_size > 0


@pytest.mark.slow
def test_a_failing_controller_is_recorded_and_the_rest_run(tmp_path, short_cfg, monkeypatch):
    import drake_fxt.compare as cmp

    real = cmp.run_and_write

    def flaky(cfg, out, progress=False, wall_budget=None):
        if cfg.controller.kind == "pd_gravity":
            raise RuntimeError("synthetic failure")
        return real(cfg, out, progress=progress, wall_budget=wall_budget)

    monkeypatch.setattr(cmp, "run_and_write", flaky)
    rows = compare(short_cfg, ["pd_gravity", "computed_torque"], tmp_path)
    assert rows[0]["status"] == "failed" and "synthetic failure" in rows[0]["reason"]
    assert rows[1]["status"] == "complete"
    assert "synthetic failure" in (tmp_path / "comparison.md").read_text()

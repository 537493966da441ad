"""The Drake plant from the shipped SDF equals the paper's closed form (Section 4)."""

import numpy as np
import pytest

from drake_fxt.math.plant_model import coriolis_matrix, gravity_vector, mass_matrix
from drake_fxt.plant.arm import ARM_MODEL, make_arm_plant


@pytest.fixture(scope="module")
def plant():
    return make_arm_plant()


def test_dynamics_match_closed_form_at_random_states(plant, rng):
    ctx = plant.CreateDefaultContext()
    for _ in range(50):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2)
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        np.testing.assert_allclose(plant.CalcMassMatrix(ctx), mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(plant.CalcBiasTerm(ctx), coriolis_matrix(q, v) @ v, atol=1e-9)
        # Drake returns the generalized force of gravity, which is -G in (1).
        np.testing.assert_allclose(-plant.CalcGravityGeneralizedForces(ctx), gravity_vector(q),
                                   atol=1e-9)


def test_angle_and_gravity_conventions(plant):
    ctx = plant.CreateDefaultContext()
    tip = plant.GetBodyByName("link2").body_frame()
    world = plant.world_frame()
    # q1 = 0: link 1 horizontal, so the elbow is level with the shoulder.
    plant.SetPositions(ctx, [0.0, 0.0])
    elbow = plant.CalcPointsPositions(ctx, tip, [0, 0, 0], world).ravel()
    assert elbow[2] == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(elbow) == pytest.approx(1.0)
    # q1 = +pi/2 raises the arm straight up against gravity.
    plant.SetPositions(ctx, [np.pi / 2, 0.0])
    elbow = plant.CalcPointsPositions(ctx, tip, [0, 0, 0], world).ravel()
    assert elbow[2] == pytest.approx(1.0)
    # Horizontal arm: gravity pulls down, so holding it needs positive torque G > 0.
    plant.SetPositions(ctx, [0.0, 0.0])
    G = -plant.CalcGravityGeneralizedForces(ctx)
    np.testing.assert_allclose(G, [(3.04 + 0.87) * 9.8, 0.87 * 9.8])


def test_no_effort_limit_in_the_model(plant):
    assert plant.num_actuators() == 2
    for i in plant.GetJointActuatorIndices():
        assert plant.get_joint_actuator(i).effort_limit() == np.inf
    assert "<effort>" not in ARM_MODEL.read_text().split("-->", 1)[1]


def test_plant_is_continuous(plant):
    assert plant.time_step() == 0.0
    assert plant.num_continuous_states() == 4

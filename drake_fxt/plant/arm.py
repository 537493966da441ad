"""Load the paper's 2-link arm as a continuous-time MultibodyPlant."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from ..math.plant_model import PAPER_G

ARM_MODEL = Path(str(resources.files("drake_fxt.plant") / "models" / "two_link_arm.sdf"))


def add_arm(builder: DiagramBuilder, model_file: Path = ARM_MODEL) -> MultibodyPlant:
    """Add a continuous-time plant with the arm (and its SceneGraph) to ``builder``.

    The plant is named ``plant``.  Gravity is Drake's default, 9.81 m/s^2 along -z,
    replaced by the paper's 9.8.
    """
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    Parser(plant).AddModels(str(model_file))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -PAPER_G])
    plant.Finalize()
    return plant


def make_arm_plant(model_file: Path = ARM_MODEL) -> MultibodyPlant:
    """A stand-alone finalized plant with the arm (for tests and analysis)."""
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModels(str(model_file))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -PAPER_G])
    plant.Finalize()
    return plant


#: The links whose masses ``link_mass_scale`` scales, in joint order (the paper's arm).
LINKS = ("link1", "link2")
#: The paper arm's frame at the tip of link 2, 1 m along its axis (the paper gives no l2).
TIP_FRAME = "tip"


def set_arm_parameters(plant: MultibodyPlant, context, link_mass_scale=(1.0, 1.0),
                       payload_mass: float = 0.0, *, bodies: tuple[str, ...] = LINKS,
                       tip_frame: str = TIP_FRAME) -> None:
    """Write scaled link inertias and a tip payload into ``context``'s parameters.

    Body ``bodies[i]``'s mass is scaled by ``link_mass_scale[i]`` with its centre
    of mass and unit inertia kept, so its rotational inertia scales with it; a
    point mass ``payload_mass`` is added at the origin of ``tip_frame``, on the
    body that frame is attached to.  The model file's defaults are untouched, so
    other contexts keep the nominal arm.  The defaults are the paper's arm.
    """
    from pydrake.multibody.tree import SpatialInertia, UnitInertia

    scales = np.broadcast_to(np.asarray(link_mass_scale, float), (len(bodies),))
    for name, scale in zip(bodies, scales, strict=True):
        body = plant.GetBodyByName(name)
        M = body.default_spatial_inertia()
        body.SetSpatialInertiaInBodyFrame(
            context, SpatialInertia(M.get_mass() * float(scale), M.get_com(),
                                    M.get_unit_inertia()))
    if payload_mass > 0.0:
        frame = plant.GetFrameByName(tip_frame)
        body = frame.body()
        p = frame.GetFixedPoseInBodyFrame().translation().copy()
        M = body.CalcSpatialInertiaInBodyFrame(context)
        M += SpatialInertia(float(payload_mass), p, UnitInertia.PointMass(p))
        body.SetSpatialInertiaInBodyFrame(context, M)


def mismatch_bodies(arm) -> tuple[str, ...]:
    """The bodies ``plant_mismatch.link_mass_scale`` scales: each controlled joint's child."""
    return tuple(arm.plant.GetJointByName(j).child_body().name() for j in arm.joint_names)


def apply_mismatch(arm, context, link_mass_scale, payload_mass: float) -> None:
    """:func:`set_arm_parameters` for an :class:`~drake_fxt.plant.model.Arm`.

    ``link_mass_scale[i]`` scales the child body of controlled joint i (one
    value: every one of them); the payload sits at the arm's ``tip_frame``.
    """
    set_arm_parameters(arm.plant, context, link_mass_scale, payload_mass,
                       bodies=mismatch_bodies(arm), tip_frame=arm.tip_frame)


def simulated_arm(model, link_mass_scale=(1.0,), payload_mass: float = 0.0):
    """A stand-alone arm of ``model`` and a context with the mismatch applied.

    Parameters
    ----------
    model : drake_fxt.plant.model.ModelConfig
        A resolved model block (absolute paths, as a loaded config holds).
    link_mass_scale, payload_mass
        As ``scenario.plant_mismatch``.

    Returns
    -------
    (Arm, Context)
    """
    from .model import load_model

    arm = load_model(model, Path.cwd())
    ctx = arm.plant.CreateDefaultContext()
    apply_mismatch(arm, ctx, link_mass_scale, payload_mass)
    return arm, ctx


def lumped_parameters(plant: MultibodyPlant, context, *, check_states: int = 20,
                      rtol: float = 1e-9) -> tuple[np.ndarray, float]:
    """The lumped parameters ``p1..p5`` and ``g`` of Section 4, read off ``plant``.

    For a planar arm with two parallel revolute joints, eq. (1) has the form of
    :mod:`drake_fxt.math.plant_model` with ``M = [[p1 + p2 + 2 p3 c2, p2 + p3 c2],
    [p2 + p3 c2, p2]]`` and ``G = g [p4 c1 + p5 c12, p5 c12]``.  The parameters
    come from Drake's mass matrix at q2 = pi/2 and q2 = 0 and from its gravity
    forces at q = 0 (Drake returns -G), with the inertias of ``context`` (so a
    plant mismatch is included).  The closed form is then checked against
    Drake's M, C qdot and G at ``check_states`` random states; a plant that is
    not such an arm raises ValueError.
    """
    if (plant.num_positions() != 2 or plant.num_velocities() != 2
            or plant.num_actuators() != 2):
        raise ValueError(f"the closed-form arm needs 2 joints; the plant has "
                         f"{plant.num_positions()} positions")
    if np.any([np.any(plant.get_joint(j).default_damping_vector()) for j in plant.GetJointIndices()
               if plant.get_joint(j).num_velocities() > 0]):
        raise ValueError("the closed-form arm has no joint damping; the plant has some")
    ctx = context.Clone()
    g = -float(plant.gravity_field().gravity_vector()[2])

    def M(q):
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, [0.0, 0.0])
        return plant.CalcMassMatrix(ctx)

    p2 = M([0.0, np.pi / 2])[1, 1]
    p1 = M([0.0, np.pi / 2])[0, 0] - p2
    p3 = M([0.0, 0.0])[0, 1] - p2
    plant.SetPositions(ctx, [0.0, 0.0])
    G0 = -plant.CalcGravityGeneralizedForces(ctx)
    p5 = G0[1] / g
    p4 = G0[0] / g - p5
    p = np.array([p1, p2, p3, p4, p5])

    from ..math.plant_model import coriolis_matrix, gravity_vector, mass_matrix

    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(check_states):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        pairs = ((plant.CalcMassMatrix(ctx), mass_matrix(q, p)),
                 (plant.CalcBiasTerm(ctx), coriolis_matrix(q, v, p) @ v),
                 (-plant.CalcGravityGeneralizedForces(ctx), gravity_vector(q, p, g)))
        for drake_val, closed in pairs:
            scale = 1.0 + np.max(np.abs(drake_val))
            worst = max(worst, float(np.max(np.abs(drake_val - closed))) / scale)
    if worst > rtol:
        raise ValueError(f"the plant is not the planar 2-link arm of Section 4: its dynamics "
                         f"differ from the closed form by {worst:.3g} (relative) at random "
                         f"states; use controller.implementation: compiled or reference")
    return p, g

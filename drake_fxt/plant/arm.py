"""Load the paper's 2-link arm as a continuous-time MultibodyPlant."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

ARM_MODEL = Path(str(resources.files("drake_fxt.plant") / "models" / "two_link_arm.sdf"))


def add_arm(builder: DiagramBuilder, model_file: Path = ARM_MODEL) -> MultibodyPlant:
    """Add a continuous-time plant with the arm (and its SceneGraph) to ``builder``.

    The plant is named ``plant``.  Gravity is Drake's default, 9.81 m/s^2 along -z,
    replaced by the paper's 9.8.
    """
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    Parser(plant).AddModels(str(model_file))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -9.8])
    plant.Finalize()
    return plant


def make_arm_plant(model_file: Path = ARM_MODEL) -> MultibodyPlant:
    """A stand-alone finalized plant with the arm (for tests and analysis)."""
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModels(str(model_file))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -9.8])
    plant.Finalize()
    return plant


#: The links whose masses ``link_mass_scale`` scales, in joint order.
LINKS = ("link1", "link2")
#: Where a payload sits: the tip of link 2, 1 m along its axis (the paper gives no l2).
PAYLOAD_POSITION = (0.0, 1.0, 0.0)


def set_arm_parameters(plant: MultibodyPlant, context, link_mass_scale=(1.0, 1.0),
                       payload_mass: float = 0.0) -> None:
    """Write scaled link inertias and a tip payload into ``context``'s parameters.

    Link i's mass is scaled by ``link_mass_scale[i]`` with its centre of mass and
    unit inertia kept, so its rotational inertia scales with it; a point mass
    ``payload_mass`` is added to link 2 at :data:`PAYLOAD_POSITION`.  The model
    file's defaults are untouched, so other contexts keep the nominal arm.
    """
    from pydrake.multibody.tree import SpatialInertia, UnitInertia

    for name, scale in zip(LINKS, link_mass_scale, strict=True):
        body = plant.GetBodyByName(name)
        M = body.default_spatial_inertia()
        scaled = SpatialInertia(M.get_mass() * float(scale), M.get_com(), M.get_unit_inertia())
        if name == LINKS[-1] and payload_mass > 0.0:
            p = list(PAYLOAD_POSITION)
            scaled += SpatialInertia(float(payload_mass), p, UnitInertia.PointMass(p))
        body.SetSpatialInertiaInBodyFrame(context, scaled)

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

"""PD plus gravity compensation: Drake's ``PidController`` and the model's G(q) (1).

``controller.kind: pd_gravity``; ``tau = kp (q_d - q) + kd (qd_d - qd) + G_model(q)``.
"""

# NOTE: no ``from __future__ import annotations``: pydrake's YAML loader reads
# the real types of the params fields.

import dataclasses as dc

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, Demultiplexer

from ...systems.baselines import GravityCompensation
from .. import Controller, Setting, per_joint
from ..dot import edge, node
from ..model import check_gains


@dc.dataclass
class PdGravityParams:
    """``kp``, ``kd`` per joint."""

    kp: list[float] = per_joint(1600.0, 1600.0)
    kd: list[float] = per_joint(80.0, 80.0)


def make(plant: MultibodyPlant, params: PdGravityParams) -> Diagram:
    """PidController (ki = 0) plus the gravity of the nominal model."""
    n = plant.num_positions()
    builder = DiagramBuilder()
    pid = builder.AddNamedSystem("pd", PidController(np.asarray(params.kp, float), np.zeros(n),
                                                     np.asarray(params.kd, float)))
    grav = builder.AddNamedSystem("gravity_compensation",
                                  GravityCompensation(plant, plant.CreateDefaultContext()))
    add = builder.AddNamedSystem("sum", Adder(2, n))
    demux = builder.AddNamedSystem("desired_split", Demultiplexer([2 * n, n]))
    builder.ExportInput(pid.get_input_port_estimated_state(), "plant_state")
    builder.ConnectInput("plant_state", grav.GetInputPort("plant_state"))
    builder.ExportInput(demux.get_input_port(), "desired_state")
    builder.Connect(demux.get_output_port(0), pid.get_input_port_desired_state())
    builder.Connect(pid.get_output_port_control(), add.get_input_port(0))
    builder.Connect(grav.GetOutputPort("gravity_torque"), add.get_input_port(1))
    builder.ExportOutput(add.get_output_port(), "commanded_torque")
    diagram = builder.Build()
    diagram.set_name("pd_gravity")
    return diagram


def prepare(params: PdGravityParams, setting: Setting, where: str) -> PdGravityParams:
    """Check: n positive gains each."""
    check_gains(params, ("kp", "kd"), setting.n, setting.label, where)
    return params


def blocks(params: PdGravityParams) -> tuple[str, list[str]]:
    """The label and the blocks of the diagram."""
    return "PD + gravity", [
        node("pd", "PD\\n(PidController, ki = 0)"),
        node("gravity", "gravity compensation\\ng(q) of the nominal model"),
        node("controller", "+", shape="circle"),
        edge("trajectory", "pd", "q_d, q̇_d"), edge("plant", "pd", "q, q̇"),
        edge("plant", "gravity", "q"), edge("pd", "controller"),
        edge("gravity", "controller"), edge("controller", "saturation", "v")]


CONTROLLERS = {"pd_gravity": Controller(
    params=PdGravityParams, make=make, prepare=prepare, blocks=blocks,
    description="PD plus gravity compensation (Drake's PidController)")}

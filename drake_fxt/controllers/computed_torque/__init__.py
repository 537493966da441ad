"""Computed torque (Drake's ``InverseDynamicsController``): ``kind: computed_torque``.

``tau = M_model(q)(qdd_d + kd (qd_d - qd) + kp (q_d - q)) + C_model qd + G_model``,
the model's link masses scaled by ``model_mass_scale`` (``computed_torque_mismatched``:
0.8 by default).
"""

# NOTE: no ``from __future__ import annotations``: pydrake's YAML loader reads
# the real types of the params fields.

import dataclasses as dc

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from ...checks import number
from .. import Controller, Setting, per_joint
from ..dot import edge, node
from ..model import check_gains, scaled_model_context


@dc.dataclass
class ComputedTorqueParams:
    """``kp``, ``kd`` per joint; ``model_mass_scale`` of the model's link masses."""

    kp: list[float] = per_joint(400.0, 400.0)
    kd: list[float] = per_joint(40.0, 40.0)
    model_mass_scale: float = 1.0


@dc.dataclass
class ComputedTorqueMismatchedParams(ComputedTorqueParams):
    """:class:`ComputedTorqueParams` with a model 20 % lighter than the arm."""

    model_mass_scale: float = 0.8


def make(plant: MultibodyPlant, params: ComputedTorqueParams) -> Diagram:
    """The InverseDynamicsController with ``desired_state`` split into its two inputs."""
    n = plant.num_positions()
    ctx = scaled_model_context(plant, params.model_mass_scale, "params.model_mass_scale")
    builder = DiagramBuilder()
    idc = builder.AddNamedSystem("inverse_dynamics", InverseDynamicsController(
        plant, np.asarray(params.kp, float), np.zeros(n), np.asarray(params.kd, float), True,
        ctx))
    demux = builder.AddNamedSystem("desired_split", Demultiplexer([2 * n, n]))
    builder.ExportInput(idc.get_input_port_estimated_state(), "plant_state")
    builder.ExportInput(demux.get_input_port(), "desired_state")
    builder.Connect(demux.get_output_port(0), idc.get_input_port_desired_state())
    builder.Connect(demux.get_output_port(1), idc.get_input_port_desired_acceleration())
    builder.ExportOutput(idc.get_output_port_generalized_force(), "commanded_torque")
    diagram = builder.Build()
    diagram.set_name("computed_torque")
    return diagram


def prepare(params: ComputedTorqueParams, setting: Setting, where: str
            ) -> ComputedTorqueParams:
    """Check: n positive gains each; a positive model mass scale."""
    check_gains(params, ("kp", "kd"), setting.n, setting.label, where)
    number(params.model_mass_scale, f"{where}.model_mass_scale")
    return params


def blocks(params: ComputedTorqueParams) -> tuple[str, list[str]]:
    """The label and the block of the diagram."""
    scale = params.model_mass_scale
    label = "computed torque" + ("" if scale == 1 else f", model masses x{scale:g}")
    return label, [node("controller", "computed torque\\n(InverseDynamicsController)\\n"
                        f"kp, kd; model link masses x{scale:g}"),
                   edge("trajectory", "controller", "q_d, q̇_d, q̈_d"),
                   edge("plant", "controller", "q, q̇"), edge("controller", "saturation", "v")]


def _controller(params: type, description: str) -> Controller:
    return Controller(params=params, make=make, prepare=prepare, blocks=blocks,
                      description=description)


CONTROLLERS = {
    "computed_torque": _controller(ComputedTorqueParams,
                                   "computed torque (Drake's InverseDynamicsController)"),
    "computed_torque_mismatched": _controller(
        ComputedTorqueMismatchedParams, "computed torque with a model 20 % lighter"),
}

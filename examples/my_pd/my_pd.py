"""A drake-fxt controller plug-in: PD plus gravity compensation, ``controller.kind: my_pd``.

``tau = kp (q_d - q) + kd (qdot_d - qdot) + G(q)``, with G from the
controller's own plant (Drake's ``CalcGravityGeneralizedForces`` returns -G).
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem

from drake_fxt.controllers import Controller, per_joint

# No ``from __future__ import annotations``: pydrake's YAML loader reads the field types.


@dc.dataclass
class MyPdParams:
    """The block ``controller.my_pd``: one gain per joint (one value: every joint)."""

    kp: list[float] = per_joint(900.0)
    kd: list[float] = per_joint(60.0)


class PdGravity(LeafSystem):
    """Inputs ``plant_state`` [q; qdot] and ``desired_state`` [q_d; qdot_d; qddot_d]."""

    def __init__(self, plant, params: MyPdParams) -> None:
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()  # read-only model; one per system
        self._n = n = plant.num_positions()
        self._kp = np.asarray(params.kp, float)
        self._kd = np.asarray(params.kd, float)
        x = self.DeclareVectorInputPort("plant_state", 2 * n)
        d = self.DeclareVectorInputPort("desired_state", 3 * n)
        self.DeclareVectorOutputPort("commanded_torque", n, self._calc,
                                     prerequisites_of_calc={x.ticket(), d.ticket()})
        self.DeclareVectorOutputPort("position_error", n, self._error,
                                     prerequisites_of_calc={x.ticket(), d.ticket()})

    def _error(self, context, output: BasicVector) -> None:
        n = self._n
        output.SetFromVector(self.get_input_port(1).Eval(context)[:n]
                             - self.get_input_port(0).Eval(context)[:n])

    def _calc(self, context, output: BasicVector) -> None:
        n = self._n
        x = self.get_input_port(0).Eval(context)
        d = self.get_input_port(1).Eval(context)
        self._plant.SetPositions(self._context, x[:n])
        gravity = -self._plant.CalcGravityGeneralizedForces(self._context)  # G(q)
        output.SetFromVector(self._kp * (d[:n] - x[:n]) + self._kd * (d[n:2 * n] - x[n:])
                             + gravity)


def make(plant, params: MyPdParams) -> Diagram:
    """The controller Diagram: inputs plant_state, desired_state; output commanded_torque."""
    builder = DiagramBuilder()
    pd = builder.AddNamedSystem("pd_gravity", PdGravity(plant, params))
    builder.ExportInput(pd.get_input_port(0), "plant_state")
    builder.ExportInput(pd.get_input_port(1), "desired_state")
    builder.ExportOutput(pd.GetOutputPort("commanded_torque"), "commanded_torque")
    builder.ExportOutput(pd.GetOutputPort("position_error"), "position_error")
    return builder.Build()


CONTROLLER = Controller(params=MyPdParams, make=make,
                        description="PD plus gravity (a plug-in example)")

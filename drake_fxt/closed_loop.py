"""The closed-loop diagram factory: ``make_closed_loop(config) -> ClosedLoop``.

Data flow (every port connected by name)::

    desired_trajectory --desired_state--> controller
    plant --state--> controller, adaptive_laws
    auxiliary_system --hbar--> controller
    adaptive_laws --theta_hat, tau_hat--> controller
    controller --commanded_torque (v)--> saturation --applied_torque (u)--> torque_adder
    disturbance (tau_d = a sin t) --> torque_adder --> plant actuation
    controller --sliding_surface (s)--> adaptive_laws
    v, u --> auxiliary_system

Each logged signal goes to a ``VectorLogSink`` named ``log_<signal>``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import Adder, Saturation, Sine, VectorLogSink

from .config import Config
from .plant.arm import add_arm
from .systems.paper_systems import (
    AdaptiveLaws,
    AuxiliarySystem,
    DesiredTrajectorySource,
    FixedTimeController,
)


@dataclass
class ClosedLoop:
    """The built diagram and handles to the parts that callers need."""

    diagram: Diagram
    config: Config
    plant: MultibodyPlant
    controller: FixedTimeController
    auxiliary: AuxiliarySystem
    adaptive: AdaptiveLaws
    desired: DesiredTrajectorySource
    saturation: Saturation
    loggers: dict[str, VectorLogSink] = field(default_factory=dict)

    def set_initial_conditions(self, root_context: Context) -> None:
        """Write q(0), qdot(0) of the scenario into the plant's part of ``root_context``.

        hbar(0), theta_hat(0) and tau_hat(0) are the systems' defaults (zero).
        """
        sc = self.config.scenario
        plant_ctx = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetPositions(plant_ctx, np.asarray(sc.q0, float))
        self.plant.SetVelocities(plant_ctx, np.asarray(sc.qdot0, float))


# Signals logged, as (log name, system attribute or name, output port name).
LOGGED = (
    ("plant_state", "plant", "state"),
    ("desired_state", "desired_trajectory", "desired_state"),
    ("commanded_torque", "controller", "commanded_torque"),
    ("applied_torque", "saturation", "y0"),
    ("sliding_surface", "controller", "sliding_surface"),
    ("tracking_error", "controller", "tracking_error"),
    ("transformed_error", "controller", "transformed_error"),
    ("performance_bound", "controller", "performance_bound"),
    ("hbar", "auxiliary_system", "hbar"),
    ("theta_hat", "adaptive_laws", "theta_hat"),
    ("tau_hat", "adaptive_laws", "tau_hat"),
)


def make_closed_loop(config: Config, *, log: bool = True) -> ClosedLoop:
    """Build the paper's closed loop for ``config``.

    Parameters
    ----------
    config : Config
        A validated configuration (:func:`drake_fxt.config.load_config`).
    log : bool
        Add a ``VectorLogSink`` for every signal of :data:`LOGGED`.

    Returns
    -------
    ClosedLoop
        The diagram (named ``paper_closed_loop``) and handles to its parts.
    """
    P = config.controller.params()
    n = P.n
    u_max = config.u_max()
    sc = config.scenario

    builder = DiagramBuilder()
    plant = add_arm(builder)
    if plant.num_velocities() != n or plant.num_actuators() != n:
        raise ValueError(f"scenario.q0: has {n} joints but the arm model has "
                         f"{plant.num_velocities()} joints and {plant.num_actuators()} actuators")

    def add(system: LeafSystem, name: str) -> LeafSystem:
        return builder.AddNamedSystem(name, system)

    qd = sc.q_desired
    desired = add(DesiredTrajectorySource(qd.offset, qd.cos_amplitude, qd.sin_amplitude,
                                          qd.frequency), "desired_trajectory")
    controller = add(FixedTimeController(P), "controller")
    auxiliary = add(AuxiliarySystem(P), "auxiliary_system")
    adaptive = add(AdaptiveLaws(P), "adaptive_laws")
    saturation = add(Saturation(-u_max, u_max), "saturation")
    disturbance = add(Sine(sc.disturbance_amplitude, 1.0, 0.0, n), "disturbance")
    adder = add(Adder(2, n), "torque_adder")

    def connect(src: LeafSystem, out: str, dst: LeafSystem, inp: str) -> None:
        builder.Connect(src.GetOutputPort(out), dst.GetInputPort(inp))

    connect(plant, "state", controller, "plant_state")
    connect(desired, "desired_state", controller, "desired_state")
    connect(auxiliary, "hbar", controller, "hbar")
    connect(adaptive, "theta_hat", controller, "theta_hat")
    connect(adaptive, "tau_hat", controller, "tau_hat")
    connect(controller, "commanded_torque", saturation, "u0")
    connect(controller, "commanded_torque", auxiliary, "commanded_torque")
    connect(saturation, "y0", auxiliary, "applied_torque")
    connect(controller, "sliding_surface", adaptive, "sliding_surface")
    connect(plant, "state", adaptive, "plant_state")
    connect(saturation, "y0", adder, "u0")
    connect(disturbance, "y0", adder, "u1")
    builder.Connect(adder.get_output_port(), plant.get_actuation_input_port())

    loggers: dict[str, VectorLogSink] = {}
    if log:
        named = {"plant": plant, "desired_trajectory": desired, "controller": controller,
                 "saturation": saturation, "auxiliary_system": auxiliary,
                 "adaptive_laws": adaptive, "disturbance": disturbance}
        for sig_name, sys_name, port_name in LOGGED:
            port: OutputPort = named[sys_name].GetOutputPort(port_name)
            sink = builder.AddNamedSystem(
                f"log_{sig_name}", VectorLogSink(port.size(), config.output.log_period))
            builder.Connect(port, sink.get_input_port())
            loggers[sig_name] = sink

    diagram = builder.Build()
    diagram.set_name("paper_closed_loop")
    return ClosedLoop(diagram=diagram, config=config, plant=plant, controller=controller,
                      auxiliary=auxiliary, adaptive=adaptive, desired=desired,
                      saturation=saturation, loggers=loggers)

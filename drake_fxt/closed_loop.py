"""The closed-loop diagram factory: ``make_closed_loop(config) -> ClosedLoop``.

Data flow of the paper controller's ``reference`` implementation (every port
connected by name)::

    desired_trajectory --desired_state--> controller
    plant --state--> controller
    controller --regressor_sq_norm (phi^T phi)--> adaptive_laws
    auxiliary_system --hbar--> controller
    adaptive_laws --theta_hat, tau_hat--> controller
    controller --commanded_torque (v)--> saturation --applied_torque (u)--> torque_adder
    disturbance (tau_d = a sin t) --> torque_adder --> plant actuation
    controller --sliding_surface (s)--> adaptive_laws
    v, u --> auxiliary_system

``controller.implementation: compiled`` replaces controller, auxiliary system
and adaptive laws by one ``CompiledFixedTimeController``; ``fused`` (the
default) builds the whole loop as one ``CompiledClosedLoop`` with two loggers
(``log_closed_loop_state``, ``log_signals``), whose columns are the named
signals (:class:`LogSlice`).  ``controller.kind`` swaps the part between the
desired trajectory and the saturation for a baseline (:data:`CONTROLLERS`); the
plant, the saturation, the disturbance and the trajectory stay the same.
Otherwise each logged signal goes to a ``VectorLogSink`` named ``log_<signal>``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.controllers import InverseDynamicsController, PidController
from pydrake.systems.framework import (
    Context,
    Diagram,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    Saturation,
    Sine,
    VectorLogSink,
)

from .compiled import pack_plant
from .config import Config
from .math import disturbance as disturbance_rule
from .math.control import ControlParams
from .math.plant_model import PAPER_P
from .plant.arm import add_arm, lumped_parameters, make_arm_plant, set_arm_parameters
from .systems.baselines import GravityCompensation, RbfSmcController, SlidingModeController
from .systems.compiled import FUSED_SIGNALS, CompiledClosedLoop, CompiledFixedTimeController
from .systems.paper_systems import (
    AdaptiveLaws,
    AuxiliarySystem,
    DesiredTrajectorySource,
    FixedTimeController,
)


@dataclass
class ClosedLoop:
    """The built diagram and handles to the parts that callers need.

    ``controller`` is the system that outputs ``commanded_torque`` (v); for the
    fused loop it is the whole loop (also ``fused``), and ``plant``, ``desired``
    and ``saturation`` are None.  ``auxiliary`` and ``adaptive`` are the
    reference implementation's systems (None for the compiled paths, for
    baselines, or when ablated); ``parts`` holds the other named systems.
    """

    diagram: Diagram
    config: Config
    plant: MultibodyPlant | None
    controller: LeafSystem
    desired: DesiredTrajectorySource | None
    saturation: Saturation | None
    auxiliary: AuxiliarySystem | None = None
    adaptive: AdaptiveLaws | None = None
    #: Per signal name, its ``VectorLogSink`` or a :class:`LogSlice` of one.
    loggers: dict[str, Any] = field(default_factory=dict)
    parts: dict[str, Any] = field(default_factory=dict)
    params: ControlParams | None = None
    #: The whole loop as one system (``controller.implementation: fused``); then
    #: ``plant``, ``desired`` and ``saturation`` are None and ``controller`` is it.
    fused: CompiledClosedLoop | None = None

    def set_initial_conditions(self, root_context: Context) -> None:
        """Write q(0), qdot(0) and the plant mismatch into ``root_context``.

        hbar(0), theta_hat(0), tau_hat(0) and any baseline state are the
        systems' defaults (zero).  The fused loop has its mismatch built in.
        """
        sc = self.config.scenario
        if self.fused is not None:
            n = self.config.n
            ctx = self.fused.GetMyMutableContextFromRoot(root_context)
            ctx.SetContinuousState(np.concatenate([np.asarray(sc.q0, float),
                                                   np.asarray(sc.qdot0, float), np.zeros(n + 2)]))
            return
        plant_ctx = self.plant.GetMyMutableContextFromRoot(root_context)
        set_arm_parameters(self.plant, plant_ctx, sc.plant_mismatch.link_mass_scale,
                           sc.plant_mismatch.payload_mass)
        self.plant.SetPositions(plant_ctx, np.asarray(sc.q0, float))
        self.plant.SetVelocities(plant_ctx, np.asarray(sc.qdot0, float))

    def positions(self, root_context: Context) -> np.ndarray:
        """The joint angles q at ``root_context``."""
        if self.fused is not None:
            ctx = self.fused.GetMyContextFromRoot(root_context)
            return ctx.get_continuous_state_vector().CopyToVector()[:self.config.n]
        return self.plant.GetPositions(self.plant.GetMyContextFromRoot(root_context))

    @property
    def checks_in_evaluation(self) -> bool:
        """Whether the controller itself stops a run on a bad state (the compiled paths).

        The compiled calls check every evaluation for leaving (16), and every
        logged sample (an accepted state, every ``output.log_period``) for a
        non-finite or diverged state, so these loops need no per-step monitor.
        """
        c = self.config.controller
        return c.kind == "paper" and c.implementation in ("fused", "compiled")

    @property
    def uses_envelope(self) -> bool:
        """Whether the controller needs z1 inside (16) (the paper's, with the transform)."""
        c = self.config.controller
        return c.kind == "paper" and c.ablation.prescribed_performance


@dataclass
class _Block:
    """What a controller factory hands back: its output ports and its systems."""

    controller: LeafSystem
    v: OutputPort
    signals: dict[str, OutputPort]
    systems: dict[str, Any]
    #: The input that reads the saturated torque u, if the block has one.
    u_input: InputPort | None = None


def _model_plant(mass_scale: float) -> tuple[MultibodyPlant, Context]:
    model = make_arm_plant()
    ctx = model.CreateDefaultContext()
    set_arm_parameters(model, ctx, (mass_scale, mass_scale), 0.0)
    return model, ctx


def _paper(builder: DiagramBuilder, config: Config, plant: MultibodyPlant,
           desired: LeafSystem) -> _Block:
    if config.controller.implementation == "compiled":
        return _paper_compiled(builder, config, plant)
    return _paper_reference(builder, config, plant, desired)


def _paper_compiled(builder: DiagramBuilder, config: Config, plant: MultibodyPlant) -> _Block:
    """The fused compiled controller; its state is split into hbar, theta_hat, tau_hat."""
    P = config.controller.params()
    n = P.n
    ab = config.controller.ablation
    ctrl = builder.AddNamedSystem("controller", CompiledFixedTimeController(
        P, config.scenario.q_desired, auxiliary=ab.auxiliary, adaptation=ab.adaptation))
    builder.Connect(plant.GetOutputPort("state"), ctrl.GetInputPort("plant_state"))
    split = builder.AddNamedSystem("controller_state_split", Demultiplexer([n, 1, 1]))
    builder.Connect(ctrl.GetOutputPort("controller_state"), split.get_input_port())
    signals = {"sliding_surface": ctrl.GetOutputPort("sliding_surface")}
    if ab.auxiliary:
        signals["hbar"] = split.get_output_port(0)
    if ab.adaptation:
        signals["theta_hat"] = split.get_output_port(1)
        signals["tau_hat"] = split.get_output_port(2)
    return _Block(ctrl, ctrl.GetOutputPort("commanded_torque"), signals,
                  {"controller_state_split": split}, ctrl.GetInputPort("applied_torque"))


def _paper_reference(builder: DiagramBuilder, config: Config, plant: MultibodyPlant,
                     desired: LeafSystem) -> _Block:
    """One NumPy system per equation group: controller, auxiliary system, adaptive laws."""
    P = config.controller.params()
    n = P.n
    ab = config.controller.ablation
    ctrl = builder.AddNamedSystem("controller", FixedTimeController(P))
    builder.Connect(plant.GetOutputPort("state"), ctrl.GetInputPort("plant_state"))
    builder.Connect(desired.GetOutputPort("desired_state"), ctrl.GetInputPort("desired_state"))
    systems: dict[str, Any] = {}
    signals = {"sliding_surface": ctrl.GetOutputPort("sliding_surface")}
    if ab.auxiliary:
        aux = builder.AddNamedSystem("auxiliary_system", AuxiliarySystem(P))
        builder.Connect(aux.GetOutputPort("hbar"), ctrl.GetInputPort("hbar"))
        builder.Connect(ctrl.GetOutputPort("commanded_torque"),
                        aux.GetInputPort("commanded_torque"))
        systems["auxiliary_system"] = aux
        signals["hbar"] = aux.GetOutputPort("hbar")
    else:
        zero = builder.AddNamedSystem("hbar_zero", ConstantVectorSource(np.zeros(n)))
        builder.Connect(zero.get_output_port(), ctrl.GetInputPort("hbar"))
    if ab.adaptation:
        ad = builder.AddNamedSystem("adaptive_laws", AdaptiveLaws(P))
        builder.Connect(ctrl.GetOutputPort("sliding_surface"), ad.GetInputPort("sliding_surface"))
        builder.Connect(ctrl.GetOutputPort("regressor_sq_norm"),
                        ad.GetInputPort("regressor_sq_norm"))
        for name in ("theta_hat", "tau_hat"):
            builder.Connect(ad.GetOutputPort(name), ctrl.GetInputPort(name))
            signals[name] = ad.GetOutputPort(name)
        systems["adaptive_laws"] = ad
    else:
        for name in ("theta_hat", "tau_hat"):
            zero = builder.AddNamedSystem(f"{name}_zero", ConstantVectorSource([0.0]))
            builder.Connect(zero.get_output_port(), ctrl.GetInputPort(name))
    u_input = systems["auxiliary_system"].GetInputPort("applied_torque") if ab.auxiliary else None
    return _Block(ctrl, ctrl.GetOutputPort("commanded_torque"), signals, systems, u_input)


def _split_desired(builder: DiagramBuilder, desired: LeafSystem, n: int) -> Demultiplexer:
    demux = builder.AddNamedSystem("desired_split", Demultiplexer([2 * n, n]))
    builder.Connect(desired.GetOutputPort("desired_state"), demux.get_input_port())
    return demux


def _computed_torque(block_name: str):
    def make(builder: DiagramBuilder, config: Config, plant: MultibodyPlant,
             desired: LeafSystem) -> _Block:
        b = getattr(config.controller, block_name)
        n = config.n
        model, ctx = _model_plant(b.model_mass_scale)
        idc = builder.AddNamedSystem("controller", InverseDynamicsController(
            model, np.asarray(b.kp, float), np.zeros(n), np.asarray(b.kd, float), True, ctx))
        demux = _split_desired(builder, desired, n)
        builder.Connect(plant.GetOutputPort("state"), idc.get_input_port_estimated_state())
        builder.Connect(demux.get_output_port(0), idc.get_input_port_desired_state())
        builder.Connect(demux.get_output_port(1), idc.get_input_port_desired_acceleration())
        return _Block(idc, idc.get_output_port_generalized_force(), {},
                      {"model": model, "desired_split": demux})
    return make


def _pd_gravity(builder: DiagramBuilder, config: Config, plant: MultibodyPlant,
                desired: LeafSystem) -> _Block:
    b = config.controller.pd_gravity
    n = config.n
    model, ctx = _model_plant(1.0)
    pid = builder.AddNamedSystem("pd", PidController(np.asarray(b.kp, float), np.zeros(n),
                                                     np.asarray(b.kd, float)))
    grav = builder.AddNamedSystem("gravity_compensation", GravityCompensation(model, ctx))
    add = builder.AddNamedSystem("controller", Adder(2, n))
    demux = _split_desired(builder, desired, n)
    builder.Connect(plant.GetOutputPort("state"), pid.get_input_port_estimated_state())
    builder.Connect(demux.get_output_port(0), pid.get_input_port_desired_state())
    builder.Connect(plant.GetOutputPort("state"), grav.GetInputPort("plant_state"))
    builder.Connect(pid.get_output_port_control(), add.get_input_port(0))
    builder.Connect(grav.GetOutputPort("gravity_torque"), add.get_input_port(1))
    return _Block(add, add.get_output_port(), {},
                  {"model": model, "pd": pid, "gravity_compensation": grav})


def _error_feedback(make_system):
    def make(builder: DiagramBuilder, config: Config, plant: MultibodyPlant,
             desired: LeafSystem) -> _Block:
        ctrl = builder.AddNamedSystem("controller", make_system(config))
        builder.Connect(plant.GetOutputPort("state"), ctrl.GetInputPort("plant_state"))
        builder.Connect(desired.GetOutputPort("desired_state"), ctrl.GetInputPort("desired_state"))
        signals = {"sliding_surface": ctrl.GetOutputPort("sliding_surface")}
        if ctrl.HasOutputPort("weight_norm"):
            signals["weight_norm"] = ctrl.GetOutputPort("weight_norm")
        return _Block(ctrl, ctrl.GetOutputPort("commanded_torque"), signals, {})
    return make


def _smc(config: Config) -> SlidingModeController:
    b = config.controller.smc_boundary_layer
    return SlidingModeController(b.Lambda, b.K, b.KD, b.boundary_layer, PAPER_P)


def _rbf(config: Config) -> RbfSmcController:
    b, c = config.controller.rbf_smc, config.controller
    return RbfSmcController(b.Lambda, b.Kv, b.Gamma, b.kappa, c.rbf_centers, c.eta)


#: The factory of each ``controller.kind``.
CONTROLLERS = {
    "paper": _paper,
    "computed_torque": _computed_torque("computed_torque"),
    "computed_torque_mismatched": _computed_torque("computed_torque_mismatched"),
    "pd_gravity": _pd_gravity,
    "smc_boundary_layer": _error_feedback(_smc),
    "rbf_smc": _error_feedback(_rbf),
}


class _SlicedLog:
    """Rows ``start:stop`` of a ``VectorLog``: the same ``sample_times`` and ``data`` API."""

    def __init__(self, log, rows: slice) -> None:
        self._log, self._rows = log, rows

    def sample_times(self) -> np.ndarray:
        return self._log.sample_times()

    def data(self) -> np.ndarray:
        return self._log.data()[self._rows]


@dataclass(frozen=True)
class LogSlice:
    """One named signal logged as the components ``start:stop`` of ``sink``'s input.

    Stands in for a ``VectorLogSink`` in :attr:`ClosedLoop.loggers`:
    ``FindLog(context)`` returns the sliced log.
    """

    sink: VectorLogSink
    start: int
    stop: int

    def FindLog(self, context: Context) -> _SlicedLog:  # noqa: N802 - Drake's name
        """The sliced log of ``context`` (as ``VectorLogSink.FindLog``)."""
        return _SlicedLog(self.sink.FindLog(context), slice(self.start, self.stop))


def _add_loggers(builder: DiagramBuilder, config: Config, ports: dict[str, OutputPort]
                 ) -> dict[str, VectorLogSink]:
    loggers = {}
    for sig_name, port in ports.items():
        sink = builder.AddNamedSystem(
            f"log_{sig_name}", VectorLogSink(port.size(), config.output.log_period))
        builder.Connect(port, sink.get_input_port())
        loggers[sig_name] = sink
    return loggers


def _make_fused(config: Config, log: bool) -> ClosedLoop:
    """The paper's loop as one :class:`CompiledClosedLoop`, with named splits and loggers.

    The arm's closed-form parameters are read off the shipped MultibodyPlant
    with ``scenario.plant_mismatch`` applied (:func:`lumped_parameters`).
    """
    n = config.n
    sc = config.scenario
    P = config.controller.params()
    ab = config.controller.ablation
    arm = make_arm_plant()
    arm_ctx = arm.CreateDefaultContext()
    set_arm_parameters(arm, arm_ctx, sc.plant_mismatch.link_mass_scale,
                       sc.plant_mismatch.payload_mass)
    p, g = lumped_parameters(arm, arm_ctx)
    builder = DiagramBuilder()
    loop = builder.AddNamedSystem("closed_loop", CompiledClosedLoop(
        P, sc.q_desired, pack_plant(p, g, sc.disturbance_amplitude, config.u_max()),
        auxiliary=ab.auxiliary, adaptation=ab.adaptation))
    loggers: dict[str, Any] = {}
    if log:
        # Two loggers, on the state and on the signals port; the named entries are
        # column slices of them (fewer publish events per sample, docs/performance.md).
        sinks = _add_loggers(builder, config, {
            "closed_loop_state": loop.GetOutputPort("closed_loop_state"),
            "signals": loop.GetOutputPort("signals")})
        st, sg = sinks["closed_loop_state"], sinks["signals"]
        col = {k: FUSED_SIGNALS.index(k) * n for k in FUSED_SIGNALS}
        loggers = {"plant_state": LogSlice(st, 0, 2 * n),
                   "desired_state": LogSlice(sg, col["q_d"], col["q_d"] + 3 * n),
                   "commanded_torque": LogSlice(sg, col["v"], col["v"] + n),
                   "applied_torque": LogSlice(sg, col["u"], col["u"] + n),
                   "sliding_surface": LogSlice(sg, col["s"], col["s"] + n)}
        if ab.auxiliary:
            loggers["hbar"] = LogSlice(st, 2 * n, 3 * n)
        if ab.adaptation:
            loggers["theta_hat"] = LogSlice(st, 3 * n, 3 * n + 1)
            loggers["tau_hat"] = LogSlice(st, 3 * n + 1, 3 * n + 2)
    diagram = builder.Build()
    diagram.set_name("paper_closed_loop")
    return ClosedLoop(diagram=diagram, config=config, plant=None, controller=loop, desired=None,
                      saturation=None, loggers=loggers, params=P, fused=loop)


def make_closed_loop(config: Config, *, log: bool = True) -> ClosedLoop:
    """Build the closed loop of ``config`` with the controller ``controller.kind``.

    Parameters
    ----------
    config : Config
        A validated configuration (:func:`drake_fxt.config.load_config`).
    log : bool
        Add the loggers: a ``VectorLogSink`` (``log_<signal>``) per logged
        signal, or for the fused loop two, sliced by :class:`LogSlice`.

    Returns
    -------
    ClosedLoop
        The diagram (named ``<kind>_closed_loop``) and handles to its parts.
    """
    if config.controller.kind == "paper" and config.controller.implementation == "fused":
        return _make_fused(config, log)
    n = config.n
    u_max = config.u_max()
    sc = config.scenario

    builder = DiagramBuilder()
    plant = add_arm(builder)
    if plant.num_velocities() != n or plant.num_actuators() != n:
        raise ValueError(f"scenario.q0: has {n} joints but the arm model has "
                         f"{plant.num_velocities()} joints and {plant.num_actuators()} actuators")
    qd = sc.q_desired
    desired = builder.AddNamedSystem("desired_trajectory", DesiredTrajectorySource(
        qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency))
    block = CONTROLLERS[config.controller.kind](builder, config, plant, desired)
    saturation = builder.AddNamedSystem("saturation", Saturation(-u_max, u_max))
    disturbance = builder.AddNamedSystem("disturbance", Sine(  # math.disturbance's tau_d
        sc.disturbance_amplitude, disturbance_rule.FREQUENCY, disturbance_rule.PHASE, n))
    adder = builder.AddNamedSystem("torque_adder", Adder(2, n))
    builder.Connect(block.v, saturation.GetInputPort("u0"))
    if block.u_input is not None:
        builder.Connect(saturation.GetOutputPort("y0"), block.u_input)
    builder.Connect(saturation.GetOutputPort("y0"), adder.GetInputPort("u0"))
    builder.Connect(disturbance.GetOutputPort("y0"), adder.GetInputPort("u1"))
    builder.Connect(adder.get_output_port(), plant.get_actuation_input_port())

    loggers: dict[str, VectorLogSink] = {}
    if log:
        loggers = _add_loggers(builder, config, {
            "plant_state": plant.GetOutputPort("state"),
            "desired_state": desired.GetOutputPort("desired_state"),
            "commanded_torque": block.v,
            "applied_torque": saturation.GetOutputPort("y0"), **block.signals})

    diagram = builder.Build()
    diagram.set_name(f"{config.controller.kind}_closed_loop")
    return ClosedLoop(diagram=diagram, config=config, plant=plant, controller=block.controller,
                      desired=desired, saturation=saturation,
                      auxiliary=block.systems.get("auxiliary_system"),
                      adaptive=block.systems.get("adaptive_laws"), loggers=loggers,
                      parts={"disturbance": disturbance, "torque_adder": adder, **block.systems},
                      params=config.controller.params())

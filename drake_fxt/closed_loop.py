"""The closed-loop diagram factory: ``make_closed_loop(config) -> ClosedLoop``.

The arm (1), the controller, the saturation (2), the disturbance and the
desired trajectory in one diagram, whatever the controller and its
implementation, with the named output ports of :data:`SIGNAL_PORTS` that the
controller has and one logger of them.  :func:`add_closed_loop` builds the
same loop around a user's own MultibodyPlant.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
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
    MatrixGain,
    Multiplexer,
    Saturation,
    Sine,
    VectorLogSink,
)

from .compiled import pack_plant
from .config import Config, ConfigError, choose_implementation, validate
from .math import disturbance as disturbance_rule
from .math.control import ControlParams
from .plant.arm import apply_mismatch, lumped_parameters, simulated_arm
from .plant.dynamics import model_plant
from .plant.model import PYTHON_SCHEME, load_model
from .systems.baselines import GravityCompensation, RbfSmcController, SlidingModeController
from .systems.compiled import CompiledClosedLoop, CompiledFixedTimeController
from .systems.paper_systems import (
    AdaptiveLaws,
    AuxiliarySystem,
    DesiredTrajectorySource,
    FixedTimeController,
)
from .trajectories import DESIRED_STATE_OUTPUT, desired_state_source, waypoint_trajectory

#: The diagram's named output ports, in the logger's column order; the first four
#: are always there, the others where the controller has them.
SIGNAL_PORTS = ("plant_state", "desired_state", "commanded_torque", "applied_torque",
                "sliding_surface", "hbar", "theta_hat", "tau_hat", "weight_norm")


@dataclass
class ClosedLoop:
    """The built diagram and what a run needs of it; the same for every implementation.

    Attributes
    ----------
    diagram : Diagram
        Exports the named output ports of :data:`SIGNAL_PORTS` it has.
    config : Config
        The configuration it was built from.
    n : int
        Number of controlled joints.
    implementation : str
        What runs: ``fused``, ``compiled`` or ``reference`` for the paper's
        controller, else the ``controller.kind``; ``implementation_reason``
        says why (recorded in the manifest).
    logger : VectorLogSink or None
        One logger of every named signal, every ``output.log_period``;
        ``layout`` maps each signal name to its columns (rows of the log data).
        None when built with ``log=False`` (for drawing).
    needs_monitor : bool
        Whether the run needs a Simulator monitor for a diverging or
        non-finite state and for leaving (16): the compiled systems check these
        themselves (at every evaluation and every accepted step or logged
        sample), the NumPy systems and the baselines do not.
    model_rebuildable : bool
        False for a plant built in Python (:func:`add_closed_loop`): a run
        folder cannot rebuild it.
    systems : dict
        The named systems of the diagram that callers may want (``plant``,
        ``controller``, ``saturation``, ...); which ones exist depends on the
        implementation, so callers outside this module should not need them.
    """

    diagram: Diagram
    config: Config
    n: int
    implementation: str
    implementation_reason: str
    logger: VectorLogSink | None
    layout: dict[str, slice]
    needs_monitor: bool
    params: ControlParams
    model_rebuildable: bool = True
    systems: dict[str, Any] = field(default_factory=dict)
    _init: Callable[[Context], None] | None = None

    def set_initial_conditions(self, root_context: Context) -> None:
        """Write q(0), qdot(0) and the plant mismatch into ``root_context``.

        hbar(0), theta_hat(0), tau_hat(0) and any baseline state are the
        systems' defaults (zero).
        """
        if self._init is not None:
            self._init(root_context)

    def signal(self, name: str, root_context: Context) -> np.ndarray:
        """The named output port ``name`` (:data:`SIGNAL_PORTS`) at ``root_context``."""
        return self.diagram.GetOutputPort(name).Eval(root_context)

    def positions(self, root_context: Context) -> np.ndarray:
        """The joint angles q at ``root_context``."""
        return self.signal("plant_state", root_context)[:self.n]

    @property
    def uses_envelope(self) -> bool:
        """Whether the controller needs z1 inside (16) (the paper's, with the transform)."""
        c = self.config.controller
        return c.kind == "paper" and c.ablation.prescribed_performance

    @property
    def signal_names(self) -> tuple[str, ...]:
        """The named signals this loop has (the keys of ``layout``)."""
        return tuple(self.layout)


@dataclass
class _Block:
    """What a controller factory hands back: its output ports and its systems."""

    controller: LeafSystem
    v: OutputPort
    signals: dict[str, OutputPort]
    systems: dict[str, Any]
    #: The input that reads the saturated torque u, if the block has one.
    u_input: InputPort | None = None
    #: Whether the block checks bad states itself (the compiled controller).
    checks_itself: bool = False


def _model_plant(config: Config, mass_scale: float) -> tuple[MultibodyPlant, Context]:
    """A baseline's internal model: ``scenario.model`` with its masses scaled, no mismatch."""
    if config.scenario.model.file.startswith(PYTHON_SCHEME):
        raise ConfigError(f"controller.kind: {config.controller.kind} needs a model of the arm "
                          f"built from scenario.model; a plant built in Python has none")
    return model_plant(config, mass_scale)


def _paper(builder: DiagramBuilder, config: Config, impl: str, state: OutputPort,
           desired: OutputPort) -> _Block:
    if impl == "compiled":
        return _paper_compiled(builder, config, state, desired)
    return _paper_reference(builder, config, state, desired)


def _paper_compiled(builder: DiagramBuilder, config: Config, state: OutputPort,
                    desired: OutputPort) -> _Block:
    """The compiled controller; its state is split into hbar, theta_hat, tau_hat."""
    P = config.controller.params()
    n = P.n
    ab = config.controller.ablation
    ctrl = builder.AddNamedSystem("controller", CompiledFixedTimeController(
        P, auxiliary=ab.auxiliary, adaptation=ab.adaptation))
    builder.Connect(state, ctrl.GetInputPort("plant_state"))
    builder.Connect(desired, ctrl.GetInputPort("desired_state"))
    split = builder.AddNamedSystem("controller_state_split", Demultiplexer([n, 1, 1]))
    builder.Connect(ctrl.GetOutputPort("controller_state"), split.get_input_port())
    signals = {"sliding_surface": ctrl.GetOutputPort("sliding_surface")}
    if ab.auxiliary:
        signals["hbar"] = split.get_output_port(0)
    if ab.adaptation:
        signals["theta_hat"] = split.get_output_port(1)
        signals["tau_hat"] = split.get_output_port(2)
    return _Block(ctrl, ctrl.GetOutputPort("commanded_torque"), signals,
                  {"controller_state_split": split}, ctrl.GetInputPort("applied_torque"),
                  checks_itself=True)


def _paper_reference(builder: DiagramBuilder, config: Config, state: OutputPort,
                     desired: OutputPort) -> _Block:
    """One NumPy system per equation group: controller, auxiliary system, adaptive laws."""
    P = config.controller.params()
    n = P.n
    ab = config.controller.ablation
    ctrl = builder.AddNamedSystem("controller", FixedTimeController(P))
    builder.Connect(state, ctrl.GetInputPort("plant_state"))
    builder.Connect(desired, ctrl.GetInputPort("desired_state"))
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


def _split_desired(builder: DiagramBuilder, desired: OutputPort, n: int) -> Demultiplexer:
    demux = builder.AddNamedSystem("desired_split", Demultiplexer([2 * n, n]))
    builder.Connect(desired, demux.get_input_port())
    return demux


def _computed_torque(block_name: str):
    def make(builder: DiagramBuilder, config: Config, impl: str, state: OutputPort,
             desired: OutputPort) -> _Block:
        b = getattr(config.controller, block_name)
        n = config.n
        model, ctx = _model_plant(config, b.model_mass_scale)
        idc = builder.AddNamedSystem("controller", InverseDynamicsController(
            model, np.asarray(b.kp, float), np.zeros(n), np.asarray(b.kd, float), True, ctx))
        demux = _split_desired(builder, desired, n)
        builder.Connect(state, idc.get_input_port_estimated_state())
        builder.Connect(demux.get_output_port(0), idc.get_input_port_desired_state())
        builder.Connect(demux.get_output_port(1), idc.get_input_port_desired_acceleration())
        return _Block(idc, idc.get_output_port_generalized_force(), {},
                      {"model": model, "desired_split": demux})
    return make


def _pd_gravity(builder: DiagramBuilder, config: Config, impl: str, state: OutputPort,
                desired: OutputPort) -> _Block:
    b = config.controller.pd_gravity
    n = config.n
    model, ctx = _model_plant(config, 1.0)
    pid = builder.AddNamedSystem("pd", PidController(np.asarray(b.kp, float), np.zeros(n),
                                                     np.asarray(b.kd, float)))
    grav = builder.AddNamedSystem("gravity_compensation", GravityCompensation(model, ctx))
    add = builder.AddNamedSystem("controller", Adder(2, n))
    demux = _split_desired(builder, desired, n)
    builder.Connect(state, pid.get_input_port_estimated_state())
    builder.Connect(demux.get_output_port(0), pid.get_input_port_desired_state())
    builder.Connect(state, grav.GetInputPort("plant_state"))
    builder.Connect(pid.get_output_port_control(), add.get_input_port(0))
    builder.Connect(grav.GetOutputPort("gravity_torque"), add.get_input_port(1))
    return _Block(add, add.get_output_port(), {},
                  {"model": model, "pd": pid, "gravity_compensation": grav})


def _error_feedback(make_system):
    def make(builder: DiagramBuilder, config: Config, impl: str, state: OutputPort,
             desired: OutputPort) -> _Block:
        ctrl = builder.AddNamedSystem("controller", make_system(config))
        builder.Connect(state, ctrl.GetInputPort("plant_state"))
        builder.Connect(desired, ctrl.GetInputPort("desired_state"))
        signals = {"sliding_surface": ctrl.GetOutputPort("sliding_surface")}
        if ctrl.HasOutputPort("weight_norm"):
            signals["weight_norm"] = ctrl.GetOutputPort("weight_norm")
        return _Block(ctrl, ctrl.GetOutputPort("commanded_torque"), signals, {})
    return make


def _smc(config: Config) -> SlidingModeController:
    b = config.controller.smc_boundary_layer
    return SlidingModeController(b.Lambda, b.K, b.KD, b.boundary_layer,
                                 *_model_plant(config, 1.0))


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


def _log_and_export(builder: DiagramBuilder, config: Config, ports: dict[str, OutputPort],
                    log: bool) -> tuple[VectorLogSink | None, dict[str, slice]]:
    """Export each named signal port and log all of them with one ``VectorLogSink``.

    ``ports`` maps names of :data:`SIGNAL_PORTS` to output ports; the logger's
    input is their :class:`Multiplexer`, in :data:`SIGNAL_PORTS` order.
    """
    names = [k for k in SIGNAL_PORTS if k in ports]
    layout, start = {}, 0
    for name in names:
        size = ports[name].size()
        layout[name] = slice(start, start + size)
        start += size
    for name in names:
        builder.ExportOutput(ports[name], name)
    if not log:
        return None, layout
    mux = builder.AddNamedSystem("signals_mux", Multiplexer([ports[k].size() for k in names]))
    for i, name in enumerate(names):
        builder.Connect(ports[name], mux.get_input_port(i))
    sink = builder.AddNamedSystem("log_signals", VectorLogSink(start, config.output.log_period))
    builder.Connect(mux.get_output_port(), sink.get_input_port())
    return sink, layout


def _desired_source(builder: DiagramBuilder, config: Config) -> OutputPort:
    """The configured q_d source: the sinusoid of Section 4 or the waypoint curve."""
    qd = config.scenario.q_desired
    if qd.uses_waypoints:
        traj = waypoint_trajectory(qd.waypoints.times, qd.waypoints.positions, n=config.n)
        src = desired_state_source(traj, name="desired_trajectory")
        builder.AddSystem(src)
        return src.GetOutputPort(DESIRED_STATE_OUTPUT)
    src = builder.AddNamedSystem("desired_trajectory", DesiredTrajectorySource(
        qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency))
    return src.GetOutputPort("desired_state")


def _selection(n_total: int, rows: tuple[int, ...]) -> np.ndarray:
    S = np.zeros((len(rows), n_total))
    S[np.arange(len(rows)), list(rows)] = 1.0
    return S


def _wire(builder: DiagramBuilder, plant: MultibodyPlant, config: Config, impl: str,
          reason: str, *, position_indices: tuple[int, ...],
          velocity_indices: tuple[int, ...], actuation: np.ndarray, log: bool,
          init: Callable[[Context], None], rebuildable: bool) -> ClosedLoop:
    """Add trajectory, controller, saturation and disturbance around ``plant``; build."""
    n = config.n
    nq, nv = plant.num_positions(), plant.num_velocities()
    state = plant.get_state_output_port()
    rows = tuple(position_indices) + tuple(nq + i for i in velocity_indices)
    if rows != tuple(range(nq + nv)):  # pick the controlled joints' [q; qdot]
        pick = builder.AddNamedSystem("controlled_state", MatrixGain(_selection(nq + nv, rows)))
        builder.Connect(state, pick.get_input_port())
        state = pick.get_output_port()
    desired = _desired_source(builder, config)
    block = CONTROLLERS[config.controller.kind](builder, config, impl, state, desired)
    u_max = config.u_max()
    saturation = builder.AddNamedSystem("saturation", Saturation(-u_max, u_max))
    disturbance = builder.AddNamedSystem("disturbance", Sine(  # math.disturbance's tau_d
        config.scenario.disturbance_amplitude, disturbance_rule.FREQUENCY,
        disturbance_rule.PHASE, n))
    adder = builder.AddNamedSystem("torque_adder", Adder(2, n))
    builder.Connect(block.v, saturation.GetInputPort("u0"))
    if block.u_input is not None:
        builder.Connect(saturation.GetOutputPort("y0"), block.u_input)
    builder.Connect(saturation.GetOutputPort("y0"), adder.GetInputPort("u0"))
    builder.Connect(disturbance.GetOutputPort("y0"), adder.GetInputPort("u1"))
    if actuation.shape == (n, n) and np.array_equal(actuation, np.eye(n)):
        builder.Connect(adder.get_output_port(), plant.get_actuation_input_port())
    else:  # the plant's actuators in another order (or more of them)
        act = builder.AddNamedSystem("actuation_map", MatrixGain(actuation))
        builder.Connect(adder.get_output_port(), act.get_input_port())
        builder.Connect(act.get_output_port(), plant.get_actuation_input_port())
    ports = {"plant_state": state, "desired_state": desired, "commanded_torque": block.v,
             "applied_torque": saturation.GetOutputPort("y0"), **block.signals}
    logger, layout = _log_and_export(builder, config, ports, log)
    diagram = builder.Build()
    diagram.set_name(f"{config.controller.kind}_closed_loop")
    return ClosedLoop(diagram=diagram, config=config, n=n, implementation=impl,
                      implementation_reason=reason, logger=logger, layout=layout,
                      needs_monitor=not block.checks_itself, params=config.controller.params(),
                      model_rebuildable=rebuildable,
                      systems={"plant": plant, "controller": block.controller,
                               "saturation": saturation, "disturbance": disturbance,
                               "torque_adder": adder, **block.systems},
                      _init=init)


def _make_fused(config: Config, reason: str, log: bool) -> ClosedLoop:
    """The paper's loop as one :class:`CompiledClosedLoop`, with named ports and one logger.

    The arm's closed-form parameters are read off the model's MultibodyPlant
    with ``scenario.plant_mismatch`` applied (:func:`lumped_parameters`).
    """
    n = config.n
    sc = config.scenario
    P = config.controller.params()
    ab = config.controller.ablation
    arm, arm_ctx = simulated_arm(sc.model, sc.plant_mismatch.link_mass_scale,
                                 sc.plant_mismatch.payload_mass)
    p, g = lumped_parameters(arm.plant, arm_ctx)
    builder = DiagramBuilder()
    loop = builder.AddNamedSystem("closed_loop", CompiledClosedLoop(
        P, sc.q_desired, pack_plant(p, g, sc.disturbance_amplitude, config.u_max()),
        auxiliary=ab.auxiliary, adaptation=ab.adaptation))
    outputs = loop.named_outputs()
    keep = {"plant_state", "desired_state", "commanded_torque", "applied_torque",
            "sliding_surface"}
    keep |= {"hbar"} if ab.auxiliary else set()
    keep |= {"theta_hat", "tau_hat"} if ab.adaptation else set()
    sources = {"closed_loop_state": loop.GetOutputPort("closed_loop_state"),
               "signals": loop.GetOutputPort("signals")}
    # The named signals are ports of the loop itself (cheaper than Demultiplexers
    # of the two outputs, docs/performance.md).
    ports: dict[str, OutputPort] = {name: loop.GetOutputPort(name) for name in outputs
                                    if name in keep}
    names = [k for k in SIGNAL_PORTS if k in ports]
    for name in names:
        builder.ExportOutput(ports[name], name)
    logger, layout = None, {}
    # One logger of the two outputs (fewer publish events per sample than one per
    # signal, docs/performance.md); the layout says where each named signal is.
    width = {k: s.size() for k, s in sources.items()}
    offset = {"closed_loop_state": 0, "signals": width["closed_loop_state"]}
    by_index = {s.get_index(): k for k, s in sources.items()}
    for name in names:
        port, start, stop = outputs[name]
        base = offset[by_index[port.get_index()]]
        layout[name] = slice(base + start, base + stop)
    if log:
        mux = builder.AddNamedSystem("signals_mux", Multiplexer(list(width.values())))
        for i, src in enumerate(sources.values()):
            builder.Connect(src, mux.get_input_port(i))
        logger = builder.AddNamedSystem("log_signals", VectorLogSink(
            sum(width.values()), config.output.log_period))
        builder.Connect(mux.get_output_port(), logger.get_input_port())
    diagram = builder.Build()
    diagram.set_name("paper_closed_loop")

    def init(root_context: Context) -> None:
        ctx = loop.GetMyMutableContextFromRoot(root_context)
        ctx.SetContinuousState(np.concatenate([np.asarray(sc.q0, float),
                                               np.asarray(sc.qdot0, float), np.zeros(n + 2)]))

    return ClosedLoop(diagram=diagram, config=config, n=n, implementation="fused",
                      implementation_reason=reason, logger=logger, layout=layout,
                      needs_monitor=False, params=P, systems={"closed_loop": loop},
                      _init=init)


def _implementation(config: Config) -> tuple[str, str]:
    if config.controller.kind != "paper":
        return config.controller.kind, f"controller.kind: {config.controller.kind}"
    return choose_implementation(config)


def make_closed_loop(config: Config, *, log: bool = True) -> ClosedLoop:
    """Build the closed loop of ``config`` with the controller ``controller.kind``.

    Parameters
    ----------
    config : Config
        A validated configuration (:func:`drake_fxt.config.load_config`).
    log : bool
        Add the logger (one ``VectorLogSink`` of every named signal).

    Returns
    -------
    ClosedLoop
        The diagram (named ``<kind>_closed_loop``) with its named ports.

    Raises
    ------
    ConfigError
        The controller cannot run on this model.
    """
    validate(config)  # a config changed in Python (compare's variants) is checked again
    impl, reason = _implementation(config)
    if impl == "fused":
        return _make_fused(config, reason, log)
    if config.scenario.model.file.startswith(PYTHON_SCHEME):
        raise ConfigError("scenario.model.file: this config describes a plant built in Python; "
                          "build its loop with drake_fxt.closed_loop.add_closed_loop(builder, "
                          "plant, config)")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    arm = load_model(config.scenario.model, Path.cwd(), plant)
    sc = config.scenario

    def init(root_context: Context) -> None:
        ctx = plant.GetMyMutableContextFromRoot(root_context)
        apply_mismatch(arm, ctx, sc.plant_mismatch.link_mass_scale, sc.plant_mismatch.payload_mass)
        q = plant.GetPositions(ctx)
        v = plant.GetVelocities(ctx)
        q[list(arm.position_indices)] = sc.q0
        v[list(arm.velocity_indices)] = sc.qdot0
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)

    return _wire(builder, plant, config, impl, reason, position_indices=arm.position_indices,
                 velocity_indices=arm.velocity_indices, actuation=arm.actuation_matrix,
                 log=log, init=init, rebuildable=True)


def add_closed_loop(builder: DiagramBuilder, plant: MultibodyPlant, config: Config, *,
                    log: bool = True) -> ClosedLoop:
    """Close the paper's loop (or a baseline's) around your own finalized MultibodyPlant.

    Adds the desired trajectory, the controller of ``config`` (the paper's in the
    ``compiled`` or ``reference`` implementation, as ``controller.implementation``
    says; ``auto`` means ``compiled``), Drake's ``Saturation`` block, the
    disturbance and the logger to ``builder``, connects them to ``plant`` by
    port name, exports the named ports of :data:`SIGNAL_PORTS` and builds the
    diagram.  Call it last; then :func:`drake_fxt.run.simulate` runs the
    returned loop and gives the same ``RunResult``, files, metrics and
    figures as a config run.

    Parameters
    ----------
    builder : DiagramBuilder
        Holds ``plant`` (and its SceneGraph); nothing else may be added later.
    plant : MultibodyPlant
        Finalized, continuous; every position is a controlled joint (n = its
        number of actuators, each joint's actuator in joint order).  Its effort
        limits are your choice: saturation belongs to the ``Saturation`` block.
    config : Config
        From :func:`drake_fxt.config.config_for_plant` (n and the model's name
        come from the plant).
    log : bool
        Add the logger (``simulate`` needs it).

    Returns
    -------
    ClosedLoop
    """
    if not config.scenario.model.file.startswith(PYTHON_SCHEME):
        raise ConfigError("scenario.model.file: add_closed_loop needs the config of a plant "
                          "built in Python; make it with drake_fxt.config.config_for_plant")
    validate(config)
    clamped = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()
               if np.isfinite(plant.get_joint_actuator(i).effort_limit())]
    if clamped:
        raise ConfigError(
            f"plant: actuator(s) {', '.join(clamped)} have a finite effort limit, at which a "
            f"continuous MultibodyPlant clamps the torque silently, under the Saturation "
            f"block; before plant.Finalize(), set_effort_limit(math.inf) on each, and give "
            f"the limits as scenario.u_max")
    impl, reason = _implementation(config)
    if impl == "fused":
        impl, reason = "compiled", ("a plant built in Python: compiled (the fused loop "
                                    "needs the config's arm)")
    n = config.n
    pm = config.scenario.plant_mismatch
    if pm.payload_mass != 0.0 or any(s != 1.0 for s in pm.link_mass_scale):
        raise ConfigError("scenario.plant_mismatch: a plant built in Python is simulated as "
                          "given; change its inertias yourself")
    sc = config.scenario

    def init(root_context: Context) -> None:
        ctx = plant.GetMyMutableContextFromRoot(root_context)
        plant.SetPositions(ctx, np.asarray(sc.q0, float))
        plant.SetVelocities(ctx, np.asarray(sc.qdot0, float))

    return _wire(builder, plant, config, impl, reason, position_indices=tuple(range(n)),
                 velocity_indices=tuple(range(n)), actuation=np.eye(n), log=log, init=init,
                 rebuildable=False)

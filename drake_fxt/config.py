"""YAML-loadable configuration dataclasses, with validation on load.

The paper's Section 4 defaults ship as ``drake_fxt/configs/paper.yaml``.  Load
with :func:`load_config`; every problem is reported as one
:class:`ConfigError` that names the field (as a dotted path) and says what
would be valid.  Integrator settings are Drake's own ``SimulatorConfig``.
"""

import dataclasses as dc
import functools
import logging
import math
import os
import re
import typing
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from .describe import UnreadableTextError, quote, read_text_file
from .log_once import ONCE, once_filter
from .math.control import ControlParams
from .math.envelope import inside_envelope, performance_function
from .math.rbf import rbf_factor_max, rbf_sq_norm, resolve_input_ranges, scaled_input_map
from .math.trajectory import sinusoidal_reference
from .names import (  # noqa: F401  (re-exported)
    IMPLEMENTATION_CHOICES,
    IMPLEMENTATIONS,
    KINDS,
    PAPER_CONFIG,
    config_name,
    find_config,
    paper_config_path,
)
from .plant.arm import ArmInfo, arm_info, register_python_arm
from .plant.model import PAPER_MODEL_FILE, PYTHON_SCHEME, ModelConfig, ModelError, paper_model
from .trajectories import WaypointError, WaypointsConfig, validate_waypoints
from .yamlio import SAFE_DUMPER, load_yaml

# NOTE: no ``from __future__ import annotations`` here: pydrake's YAML loader
# reads the real types from the dataclass fields.


class ConfigError(ValueError):
    """A configuration value is missing, unknown, mistyped or out of range."""


def _floats(*values: float) -> typing.Any:
    """A dataclass field whose default is a new list of ``values`` for each instance.

    Parameters
    ----------
    *values : float
        The default list's items, in order.

    Returns
    -------
    dataclasses.Field
        ``dataclasses.field(default_factory=lambda: list(values))``.
    """
    return dc.field(default_factory=lambda: list(values))


@dc.dataclass
class DesiredTrajectoryConfig:
    """The desired joint trajectory q_d(t): a sinusoid per joint, or waypoints.

    ``q_d(t) = offset + cos_amplitude cos(frequency t) + sin_amplitude sin(frequency t)``,
    one value per joint in each list (rad, rad, rad, rad/s) -- unless
    ``waypoints`` gives times, in which case the sinusoid's keys are unused and
    q_d is the C2 rest-to-rest curve through the waypoints
    (:func:`drake_fxt.trajectories.waypoint_trajectory`): first time 0, zero
    velocity and acceleration at both ends, the last position held after the
    last time.
    """

    offset: list[float] = _floats(0.6, 0.3)
    cos_amplitude: list[float] = _floats(0.5, 0.0)
    sin_amplitude: list[float] = _floats(0.0, 0.8)
    frequency: list[float] = _floats(1.0, 1.0)
    waypoints: WaypointsConfig = dc.field(default_factory=WaypointsConfig)

    @property
    def uses_waypoints(self) -> bool:
        """Whether q_d comes from ``waypoints`` (it has times) rather than the sinusoid."""
        return len(self.waypoints.times) > 0


@dc.dataclass
class PlantMismatchConfig:
    """How the simulated arm differs from the model every controller assumes.

    ``link_mass_scale[i]`` scales the mass (and, with its unit inertia kept,
    the rotational inertia) of the child body of controlled joint i (one value:
    every one of them); ``payload_mass`` (kg) is a point mass at the origin of
    ``scenario.model.tip_frame`` (the paper's arm: the tip of link 2).  The
    defaults are the nominal arm.
    """

    link_mass_scale: list[float] = _floats(1.0, 1.0)
    payload_mass: float = 0.0


@dc.dataclass
class ScenarioConfig:
    """The simulated case (the defaults: the paper's Section 4).

    ``model`` is the arm (:class:`drake_fxt.plant.model.ModelConfig`; no block:
    the paper's 2-link arm with g = 9.8); n, the number of its controlled
    joints, sets the length of every per-joint list.  ``u_max`` is the
    saturation bound of (2), one value for every joint or one per joint (N m),
    or ``model``: the actuators' effort limits (written ``[]`` here).
    ``disturbance_amplitude`` is ``a`` in ``tau_d = a sin(t)`` on every joint (N m).
    """

    model: ModelConfig = dc.field(default_factory=paper_model)
    t_final: float = 20.0
    q0: list[float] = _floats(1.4, 0.8)
    qdot0: list[float] = _floats(0.0, 0.0)
    u_max: list[float] = _floats(50.0)
    disturbance_amplitude: float = 0.3
    q_desired: DesiredTrajectoryConfig = dc.field(default_factory=DesiredTrajectoryConfig)
    plant_mismatch: PlantMismatchConfig = dc.field(default_factory=PlantMismatchConfig)


@dc.dataclass
class AblationConfig:
    """Switches for the paper controller's parts (all on: the paper).

    ``auxiliary``: the anti-saturation system (24) (off: hbar = 0);
    ``prescribed_performance``: the transform (20) (off: S1 = z1, h = 1, Psi = 0);
    ``adaptation``: the laws (42)-(43) (off: theta_hat = tau_hat = 0);
    ``fixed_time_surface``: the exponents of (29)-(30) (off: all 1, a linear surface).
    """

    auxiliary: bool = True
    prescribed_performance: bool = True
    adaptation: bool = True
    fixed_time_surface: bool = True


@dc.dataclass
class ComputedTorqueConfig:
    """Computed torque through Drake's InverseDynamicsController.

    ``tau = M_model(q)(qdd_d + kd (qd_d - qd) + kp (q_d - q)) + C_model qd + G_model``,
    with the model's link masses scaled by ``model_mass_scale``.
    """

    kp: list[float] = _floats(400.0, 400.0)
    kd: list[float] = _floats(40.0, 40.0)
    model_mass_scale: float = 1.0


@dc.dataclass
class PdGravityConfig:
    """PD plus gravity compensation: Drake's PidController and the model's G(q)."""

    kp: list[float] = _floats(1600.0, 1600.0)
    kd: list[float] = _floats(80.0, 80.0)


@dc.dataclass
class SlidingModeConfig:
    """Classical sliding mode with a boundary layer (Slotine and Li).

    ``s = e_dot + Lambda e``;
    ``tau = M q_r_ddot + C q_r_dot + G - KD s - K sat(s / boundary_layer)`` with the
    nominal model.
    """

    Lambda: list[float] = _floats(20.0, 20.0)
    K: list[float] = _floats(10.0, 10.0)
    KD: list[float] = _floats(20.0, 20.0)
    boundary_layer: float = 0.01


@dc.dataclass
class RbfSmcConfig:
    """Adaptive RBF sliding mode with a full weight matrix (textbook style).

    ``s = e_dot + Lambda e``; ``tau = W^T phi(Z) - Kv s``;
    ``W_dot_i = -Gamma (phi_i s_i + kappa ||s|| W_i)`` (e-modification), with the
    paper's RBF grid and widths.
    """

    Lambda: list[float] = _floats(2.0, 2.0)
    Kv: list[float] = _floats(30.0, 30.0)
    Gamma: float = 10.0
    kappa: float = 0.01


#: ``controller.rbf.form`` values: the paper's regressor (14), or the scaled one.
RBF_FORMS = ("paper", "scaled")
#: The input-range keys of ``controller.rbf`` (one value, n values, or ``model``).
RBF_RANGE_KEYS = ("position_lower", "position_upper", "velocity_max")


@dc.dataclass
class RbfConfig:
    """The form of the paper controller's RBF regressor phi(Z), Z = [q; qdot] (14).

    ``form: paper`` (the default) is the paper's network: the grid of
    ``controller.rbf_centers`` in every input, width ``controller.eta[i]``;
    its phi^T phi grows like about 4.5^(2n).  ``form: scaled`` evaluates that
    network at ``Zhat = (Z - m) / r``, each input's range mapped onto [-1, 1],
    and divides each of its 2n factors by the factor's maximum, so that
    phi^T phi lies in (0, 1] for any n (:mod:`drake_fxt.math.rbf`;
    docs/paper-notes.md derives what that does to (41), (42), (47) and
    Theorem 3).  The ranges: angle i in ``[position_lower[i],
    position_upper[i]]``, velocity i in ``[-velocity_max[i], velocity_max[i]]``;
    each key is one value, n values, or ``model`` (the default, written ``[]``
    here): the model's joint position and velocity limits, read when the
    config loads and stored as numbers.  A joint the model gives no finite
    limit keeps the paper's range, [-1, 1] rad or rad/s (logged when the
    config loads).  The ranges are used by the scaled form only.
    """

    form: str = "paper"
    position_lower: list[float] = dc.field(default_factory=list)
    position_upper: list[float] = dc.field(default_factory=list)
    velocity_max: list[float] = dc.field(default_factory=list)


# IMPLEMENTATIONS (``controller.implementation``) and KINDS (``controller.kind``)
# live in drake_fxt.names, which the command line reads without importing this module.


@dc.dataclass
class ControllerConfig:
    """Design constants of the controller, named after their paper symbols.

    Diagonal matrices are given by their diagonals.  ``k1``/``k2`` are the
    lower/upper envelope coefficients of (16); ``sigma0``, ``sigma_inf`` and
    ``varpi`` define sigma(t) (17)/(56); ``eta`` is the RBF width per joint
    and ``rbf_centers`` the 1-D centres whose ``2n``-fold product is the RBF
    grid (14); ``rbf`` chooses the paper's regressor or the scaled one
    (:class:`RbfConfig`); ``U`` is the bound of ``|u - v|`` in (2), (24), (41);
    ``sign_width > 0`` replaces sign(x) by tanh(x / sign_width).
    ``implementation`` (kind ``paper`` only, docs/performance.md): ``fused``
    runs the whole loop, the arm in closed form included, as one compiled
    system (the paper's planar 2-link arm only); ``compiled`` runs the
    controller, auxiliary system and adaptive laws as one compiled system
    wired to the MultibodyPlant; ``reference`` runs one NumPy system per
    equation group; ``auto`` (the default) chooses by
    :func:`choose_implementation`.  All give the same run to within rounding
    (tests/test_compiled.py, tests/test_paper_run.py).
    """

    M0: list[float] = _floats(2.0, 4.0)
    H1: list[float] = _floats(10.0, 10.0)
    H2: list[float] = _floats(10.0, 10.0)
    Lambda1: list[float] = _floats(5.0, 3.0)
    Lambda2: list[float] = _floats(5.0, 4.0)
    K1: list[float] = _floats(8.0, 8.0)
    K2: list[float] = _floats(8.0, 8.0)
    m1: int = 21
    n1: int = 17
    p1: int = 11
    q1: int = 17
    m2: int = 23
    n2: int = 17
    p2: int = 17
    q2: int = 23
    m3: int = 37
    n3: int = 29
    p3: int = 31
    q3: int = 33
    mu: float = 0.1
    kN: float = 5.0
    kd: float = 15.0
    r1: float = 3.0
    r2: float = 3.0
    r3: float = 0.9
    r4: float = 0.9
    k1: list[float] = _floats(1.0, 0.8)
    k2: list[float] = _floats(0.8, 1.0)
    sigma0: list[float] = _floats(1.5, 1.5)
    sigma_inf: list[float] = _floats(0.02, 0.02)
    varpi: list[float] = _floats(1.0, 1.0)
    eta: list[float] = _floats(3.0, 5.0)
    rbf_centers: list[float] = _floats(-1.0, -0.5, 0.0, 0.5, 1.0)
    rbf: RbfConfig = dc.field(default_factory=RbfConfig)
    U: float = 0.0
    sign_width: float = 0.0
    kind: str = "paper"
    implementation: str = "auto"
    ablation: AblationConfig = dc.field(default_factory=AblationConfig)
    computed_torque: ComputedTorqueConfig = dc.field(default_factory=ComputedTorqueConfig)
    computed_torque_mismatched: ComputedTorqueConfig = dc.field(
        default_factory=lambda: ComputedTorqueConfig(model_mass_scale=0.8))
    pd_gravity: PdGravityConfig = dc.field(default_factory=PdGravityConfig)
    smc_boundary_layer: SlidingModeConfig = dc.field(default_factory=SlidingModeConfig)
    rbf_smc: RbfSmcConfig = dc.field(default_factory=RbfSmcConfig)

    def params(self) -> ControlParams:
        """The paper controller's constants as the NumPy :class:`ControlParams`.

        With ``ablation.fixed_time_surface`` off, the surface exponents m2, n2,
        p2, q2 are all 1, so (29)-(30) become the linear surface
        ``S2 + (Lambda1 + Lambda2) S1 - hbar``.
        """
        names = {f.name for f in dc.fields(ControlParams)}
        kw = {}
        for f in dc.fields(self):
            if f.name not in names:
                continue
            val = getattr(self, f.name)
            kw[f.name] = np.asarray(val, float) if isinstance(val, list) else val
        if not self.ablation.fixed_time_surface:
            kw.update(m2=1, n2=1, p2=1, q2=1)
        kw["prescribed_performance"] = self.ablation.prescribed_performance
        kw.update(self._rbf_params())
        return ControlParams(**kw)

    def _rbf_params(self) -> dict[str, typing.Any]:
        """The scaled form's input map and divisors for :class:`ControlParams` (paper: none)."""
        r = self.rbf
        if r.form != "scaled":
            return {}
        missing = [k for k in RBF_RANGE_KEYS if len(getattr(r, k)) != len(self.M0)]
        if missing:
            raise ConfigError(f"controller.rbf.{missing[0]}: the scaled form needs one value per "
                              f"joint; model is resolved when the config loads (load_config, "
                              f"config_from_yaml_text), so a config changed in Python must give "
                              f"numbers")
        offset, half = scaled_input_map(r.position_lower, r.position_upper, r.velocity_max)
        return {"rbf_offset": offset, "rbf_half_range": half,
                "rbf_factor_max": rbf_factor_max(self.rbf_centers, self.eta)}


@dc.dataclass
class OutputConfig:
    """What is logged: ``log_period`` is the sampling period of every logger (s)."""

    log_period: float = 0.001


def _default_simulator() -> SimulatorConfig:
    """Error-controlled RK3 at accuracy 1e-3: the converged default (docs/paper-notes.md)."""
    return SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.01,
                           accuracy=1e-3, use_error_control=True)


@dc.dataclass
class Config:
    """The whole configuration: ``scenario``, ``controller``, ``simulator``, ``output``."""

    scenario: ScenarioConfig = dc.field(default_factory=ScenarioConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    simulator: SimulatorConfig = dc.field(default_factory=_default_simulator)
    output: OutputConfig = dc.field(default_factory=OutputConfig)

    @property
    def arm(self) -> ArmInfo:
        """The model's :class:`~drake_fxt.plant.arm.ArmInfo` (loaded once per process)."""
        return arm_info(self.scenario.model)

    @property
    def n(self) -> int:
        """Number of controlled joints of ``scenario.model``."""
        return self.arm.n

    def u_max(self) -> np.ndarray:
        """The saturation bound (2) as one value per joint (``model``: the effort limits)."""
        if not self.scenario.u_max:
            return np.asarray(self.arm.effort_limits, float)
        return np.broadcast_to(np.asarray(self.scenario.u_max, float), (self.n,)).copy()


# ----------------------------------------------------------------------------
# Loading and dumping

#: Errors ``yaml_load_typed`` raises for data that does not fit the schema.
_DRAKE_ERRORS = (RuntimeError, ValueError, TypeError)
#: The most entries a list or mapping of the config may have when it is read
#: (before the model gives n, which a per-joint list must then match), unless
#: :data:`LIST_CAPS` gives its key another cap.  A row of waypoint positions too.
MAX_ENTRIES = 100
#: The caps of the lists whose length is free (README, Configuration).
LIST_CAPS = {
    "controller.rbf_centers": 100,
    "scenario.q_desired.waypoints.times": 1000,
    "scenario.q_desired.waypoints.positions": 1000,
}
#: The per-joint lists: n values each, n being the model's number of controlled
#: joints; one value (a number or a 1-entry list) means the same on every joint.
PER_JOINT_FIELDS = (
    "scenario.q0", "scenario.qdot0", "scenario.u_max",
    "scenario.q_desired.offset", "scenario.q_desired.cos_amplitude",
    "scenario.q_desired.sin_amplitude", "scenario.q_desired.frequency",
    "scenario.plant_mismatch.link_mass_scale",
    "controller.M0", "controller.H1", "controller.H2", "controller.Lambda1",
    "controller.Lambda2", "controller.K1", "controller.K2", "controller.eta",
    "controller.k1", "controller.k2", "controller.sigma0", "controller.sigma_inf",
    "controller.varpi",
    "controller.computed_torque.kp", "controller.computed_torque.kd",
    "controller.computed_torque_mismatched.kp", "controller.computed_torque_mismatched.kd",
    "controller.pd_gravity.kp", "controller.pd_gravity.kd",
    "controller.smc_boundary_layer.Lambda", "controller.smc_boundary_layer.K",
    "controller.smc_boundary_layer.KD", "controller.rbf_smc.Lambda", "controller.rbf_smc.Kv",
)
#: The paper controller's own per-joint gains: used only when ``controller.kind`` is paper.
_PAPER_ONLY = frozenset({"controller.M0", "controller.H1", "controller.H2",
                         "controller.Lambda1", "controller.Lambda2", "controller.K1",
                         "controller.K2", "controller.eta"})
#: List fields that also take one number, meaning the same value on every joint.
_ONE_OR_PER_JOINT = frozenset(PER_JOINT_FIELDS) | {f"controller.rbf.{k}" for k in RBF_RANGE_KEYS}


def _fields_of(schema: type) -> dict[str, type]:
    """Field name -> type of a dataclass or of a Drake ``__fields__`` struct, in order."""
    if dc.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dc.fields(schema)}
    return {f.name: f.type for f in schema.__fields__}


def _is_struct(tp: object) -> bool:
    return isinstance(tp, type) and (dc.is_dataclass(tp) or hasattr(tp, "__fields__"))


def _is_list(tp: object) -> bool:
    return typing.get_origin(tp) is list


def _type_name(tp: type) -> str:
    if typing.get_origin(tp) is dict:
        return "a mapping"
    if _is_list(tp):
        return f"a list of {_type_name(typing.get_args(tp)[0])[2:]}s"
    return {float: "a number", int: "an integer", str: "a string",
            bool: "true or false"}.get(tp, getattr(tp, "__name__", str(tp)))


def _dump(data: dict) -> str:
    """Plain YAML data as text, for ``yaml_load_typed``."""
    return yaml.dump(data, Dumper=SAFE_DUMPER)


def _drake_rejects(schema: type, defaults: object, key: str, value: object) -> bool:
    """Whether ``yaml_load_typed`` rejects ``{key: value}`` for ``schema``."""
    try:
        yaml_load_typed(schema=schema, data=_dump({key: value}), defaults=defaults)
    except _DRAKE_ERRORS:
        return True
    return False


def _where(path: str, key: object) -> str:
    """The dotted name of ``key`` under ``path`` (a key too long to name is quoted, cut)."""
    name = key if isinstance(key, str) and len(key) <= 100 else quote(key, 100)
    return f"{path}.{name}" if path else str(name)


def _check_size(val: object, tp: object, where: str, cap: int) -> None:
    """Refuse a value longer or more deeply nested than its field allows, before any dump.

    A list or mapping of type ``tp`` has at most ``cap`` entries, each checked
    against the entry type (with the cap :data:`MAX_ENTRIES`); a scalar gets no
    list or mapping.  Only the entries up to the first refused one are read, so
    a YAML alias bomb costs no more than its first path.  A value of another
    container type is left to the caller's type check.
    """
    origin = typing.get_origin(tp)
    if origin in (list, dict):
        if not isinstance(val, origin):
            return
        if len(val) > cap:
            hint = (" (a per-joint list has n values, n the model's number of controlled "
                    "joints, or one)" if where in _ONE_OR_PER_JOINT else "")
            raise ConfigError(f"{where}: {len(val)} entries, more than the {cap} this key "
                              f"allows{hint}")
        entry = typing.get_args(tp)[-1]
        for k, x in (val.items() if origin is dict else enumerate(val)):
            _check_size(x, entry, _where(where, k) if origin is dict else f"{where}[{k}]",
                        MAX_ENTRIES)
    elif isinstance(val, (list, dict)):
        raise ConfigError(f"{where}: expected {_type_name(tp)}, got {quote(val)}")


def _load_mapping(raw: object, schema: type, defaults: object, path: str) -> object:
    """``yaml_load_typed`` of one mapping, its errors named by the dotted field.

    Drake's loader converts the types and rejects unknown keys, but its
    messages do not say where the value is.  This layer loads the nested
    sections one by one; when a load fails, it finds the key (and list
    entry) that Drake rejects by loading it alone.  It adds rules Drake
    lacks: a list field must get a YAML list (Drake would split a string),
    and a value longer or deeper than its field allows is refused before
    anything is dumped (:func:`_check_size`, :data:`LIST_CAPS`).
    """
    fields = _fields_of(schema)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path or 'config'}: expected a mapping with the keys "
                          f"{', '.join(fields)}; got {quote(raw)}")
    leaves, wrapped = {}, set()
    for key, val in raw.items():
        where = _where(path, key)
        if key not in fields:
            raise ConfigError(f"{where}: unknown key; valid keys here are {', '.join(fields)}")
        tp = fields[key]
        if _is_struct(tp):
            continue
        if where in _ONE_OR_PER_JOINT and not isinstance(val, (list, dict)):
            if isinstance(val, (str, bool)) or val is None:
                raise ConfigError(f"{where}: expected a number or a list of numbers (one per "
                                  f"joint), got {quote(val)}")
            val = [val]
            wrapped.add(key)
        if _is_list(tp) and not isinstance(val, list):
            what = "a number or " if where in _ONE_OR_PER_JOINT else ""
            raise ConfigError(f"{where}: expected {what}{_type_name(tp)} (one per joint), "
                              f"got {quote(val)}")
        _check_size(val, tp, where, LIST_CAPS.get(where, MAX_ENTRIES))
        leaves[key] = val
    try:
        result = yaml_load_typed(schema=schema, data=_dump(leaves), defaults=defaults)
    except _DRAKE_ERRORS as e:
        for key, val in leaves.items():
            tp, where = fields[key], _where(path, key)
            if key in wrapped:
                if _drake_rejects(schema, defaults, key, val):
                    raise ConfigError(f"{where}: expected a number or a list of numbers "
                                      f"(one per joint), got {quote(val[0])}") from None
            elif _is_list(tp):
                for i, x in enumerate(val):
                    if _drake_rejects(schema, defaults, key, [x]):
                        raise ConfigError(f"{where}[{i}]: expected "
                                          f"{_type_name(typing.get_args(tp)[0])}, got {quote(x)}"
                                          ) from None
            elif _drake_rejects(schema, defaults, key, val):
                raise ConfigError(f"{where}: expected {_type_name(tp)}, got {quote(val)}") from None
        raise ConfigError(f"{path or 'config'}: {e}") from None  # not traced to one key
    for key, val in raw.items():
        if _is_struct(fields[key]):
            where = _where(path, key)
            setattr(result, key, _load_mapping(val, fields[key], getattr(defaults, key), where))
    return result


def _yaml_data(text: str, source: str) -> object:
    """The data of YAML ``text`` (:func:`drake_fxt.yamlio.load_yaml`); errors as ConfigError."""
    try:
        return load_yaml(text)
    except yaml.YAMLError as e:
        raise ConfigError(_yaml_error_message(e, source)) from None


def _yaml_error_message(e: yaml.YAMLError, source: str) -> str:
    """A YAML syntax error as ``<source>, line L, column C: ...`` (1-based)."""
    if isinstance(e, yaml.reader.ReaderError):
        return (f"{source}, character {e.position + 1}: not valid YAML: {e.reason} "
                f"(#x{ord(e.character) if isinstance(e.character, str) else e.character:04x})")
    mark = getattr(e, "problem_mark", None)
    if mark is None:
        return f"{source}: not valid YAML: {e}"
    msg = f"{source}, line {mark.line + 1}, column {mark.column + 1}: not valid YAML: {e.problem}"
    ctx = getattr(e, "context_mark", None)
    if e.context and ctx is not None:
        msg += f" ({e.context} at line {ctx.line + 1}, column {ctx.column + 1})"
    return msg


def _given_paths(raw: object, path: str = "") -> set[str]:
    """The dotted paths of every key the YAML data gives (mappings descended)."""
    out: set[str] = set()
    if isinstance(raw, dict):
        for key, val in raw.items():
            where = f"{path}.{key}" if path else str(key)
            out.add(where)
            out |= _given_paths(val, where)
    return out


def _prepare_raw(raw: dict) -> None:
    """Rewrite the two values whose YAML form is not their field's type.

    ``scenario.u_max: model`` becomes ``[]`` (the effort limits of the model);
    a ``scenario.model`` block that names another file than the paper's arm and
    gives no ``gravity`` gets Drake's default gravity (the field's default, the
    paper's arm, has the paper's 9.8).  The ``controller.rbf`` ranges: :func:`_prepare_rbf`.
    """
    _prepare_rbf(raw)
    scen = raw.get("scenario")
    if not isinstance(scen, dict):
        return
    if "u_max" in scen:
        if scen["u_max"] == "model":
            scen["u_max"] = []
        elif scen["u_max"] == [] or isinstance(scen["u_max"], str):
            raise ConfigError(f"scenario.u_max: expected a number or a list of numbers (one "
                              f"per joint), or model (the actuators' effort limits); got "
                              f"{quote(scen['u_max'])}")
    model = scen.get("model")
    if isinstance(model, dict) and "gravity" not in model \
            and model.get("file", PAPER_MODEL_FILE) != PAPER_MODEL_FILE:
        model["gravity"] = []


def _prepare_rbf(raw: dict) -> None:
    """``controller.rbf.<range key>: model`` becomes ``[]`` (the model's limits, resolved later)."""
    c = raw.get("controller")
    r = c.get("rbf") if isinstance(c, dict) else None
    if not isinstance(r, dict):
        return
    for key in RBF_RANGE_KEYS:
        if key not in r:
            continue
        if r[key] == "model":
            r[key] = []
        elif r[key] == [] or isinstance(r[key], str):
            raise ConfigError(f"controller.rbf.{key}: expected a number or a list of numbers "
                              f"(one per joint), or model (the model's joint limits); got "
                              f"{quote(r[key])}")


def _get(cfg: object, path: str) -> object:
    for part in path.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _set(cfg: object, path: str, value: object) -> None:
    *head, last = path.split(".")
    for part in head:
        cfg = getattr(cfg, part)
    setattr(cfg, last, value)


def _active(cfg: "Config", path: str) -> bool:
    """Whether a per-joint field is used by this config (so its length matters).

    The sinusoid's keys are unused with waypoints, the paper controller's own
    gains with another ``controller.kind``, and a baseline's block unless it
    is that kind.  The envelope (16)-(17) keys judge every controller.
    """
    c = cfg.controller
    if path.startswith("scenario.q_desired.") and cfg.scenario.q_desired.uses_waypoints:
        return False
    if path in _PAPER_ONLY:
        return c.kind == "paper"
    parts = path.split(".")
    if parts[0] == "controller" and len(parts) == 3:
        return c.kind == parts[1]
    return True


def _fit_joints(cfg: "Config", given: set[str]) -> None:
    """Give every per-joint list n values: one value is broadcast (rule of issue 10).

    On a model other than the paper's arm, a list the config leaves out takes
    the paper's value when the paper gives the same value for every joint
    (H1 = 10, K1 = 8, ...); when the paper's values differ per joint (M0,
    Lambda1, k1, eta, q0, q_desired, ...) a used list is an error naming it,
    since the paper's 2-joint numbers are never reused silently.  A list
    whose controller does not run is left as it is.
    """
    info = cfg.arm
    n, label = info.n, info.label
    joints = f"{n} controlled joint{'s' if n != 1 else ''}"
    for path in PER_JOINT_FIELDS:
        val = list(_get(cfg, path))
        if path == "scenario.u_max":
            if len(val) not in (0, 1, n):
                raise ConfigError(f"{path}: {len(val)} values, but model {label} has {joints}; "
                                  f"give one value, {n} values or model")
            continue
        if path not in given and not info.paper_arm:
            if len(set(val)) == 1:
                _set(cfg, path, val[:1] * n)
            elif _active(cfg, path):
                raise ConfigError(
                    f"{path}: not given, and the paper's default {val} is for its 2-joint arm; "
                    f"model {label} has {joints}: give {n} values (or one for every joint)")
            continue
        if len(val) == n:
            continue
        if len(val) == 1:
            _set(cfg, path, val * n)
        elif _active(cfg, path):
            raise ConfigError(f"{path}: {len(val)} value{'s' if len(val) != 1 else ''}, but "
                              f"model {label} has {joints}; give {n} values or one for every "
                              f"joint")


def _resolve_model(cfg: "Config", base_dir: Path) -> None:
    """Load ``scenario.model`` now (every model error is a config error) and store it resolved.

    Relative paths become absolute, so the config a run writes loads from anywhere.
    """
    try:
        info = arm_info(cfg.scenario.model, base_dir)
    except ModelError as e:
        raise ConfigError(str(e)) from None
    except RuntimeError as e:  # Drake refused the environment (e.g. DRAKE_ALLOW_NETWORK)
        hint = ""
        if os.environ.get("DRAKE_ALLOW_NETWORK") is not None:
            hint = (f" (DRAKE_ALLOW_NETWORK={os.environ['DRAKE_ALLOW_NETWORK']!r} stops "
                    f"Drake's Parser; unset it)")
        raise ConfigError(f"scenario.model: Drake could not load the model: {e}{hint}") from None
    cfg.scenario.model = dc.replace(info.resolved)


def _resolve_rbf(cfg: "Config") -> None:
    """Give the ``controller.rbf`` ranges n numbers: one value broadcast, ``model`` read.

    ``model`` (``[]``) is resolved only for the scaled form, which uses the
    ranges: the model's limits, an infinite one replaced by the paper's range
    (:func:`drake_fxt.math.rbf.resolve_input_ranges`, logged once).
    """
    r, info = cfg.controller.rbf, cfg.arm
    n, label = info.n, info.label
    for key in RBF_RANGE_KEYS:
        val = list(getattr(r, key))
        if len(val) not in (0, 1, n):
            raise ConfigError(f"controller.rbf.{key}: {len(val)} values, but model {label} has "
                              f"{n} controlled joints; give one value, {n} values or model")
        if len(val) == 1:
            setattr(r, key, val * n)
    if r.form != "scaled" or all(len(getattr(r, k)) == n for k in RBF_RANGE_KEYS):
        return
    lo, hi, vm, fallback = resolve_input_ranges(info.position_lower, info.position_upper,
                                                info.velocity_upper)
    model = {"position_lower": lo, "position_upper": hi, "velocity_max": vm}
    taken = np.zeros(2 * n, bool)
    for key in RBF_RANGE_KEYS:
        if not getattr(r, key):
            setattr(r, key, [float(x) for x in model[key]])
            half = slice(n, 2 * n) if key == "velocity_max" else slice(0, n)
            taken[half] |= fallback[half]
    used = [f"{info.joint_names[k % n]} {'velocity' if k >= n else 'position'}"
            for k in np.flatnonzero(taken)]
    if used:
        _log_once(f"controller.rbf: model {label} gives no finite limit for {', '.join(used)}; "
                  f"the scaled form keeps the paper's range [-1, 1] (rad, rad/s) for these "
                  f"inputs; set controller.rbf.position_lower/position_upper/velocity_max to "
                  f"give them a range")


_LOG = logging.getLogger(__name__)
once_filter(_LOG)


def _log_once(msg: str) -> None:
    """``logging`` warning on ``drake_fxt.config`` (stderr by default), once per process.

    The logger's :class:`~drake_fxt.log_once.OncePerKey` filter drops repeats.
    """
    _LOG.warning(msg, extra={ONCE: msg})


def rbf_start_gain(cfg: "Config") -> float:
    """``max_i kN phi_i(Z0)^T phi_i(Z0)`` at the start ``Z0 = [q0; qdot0]`` (41)-(42).

    The gain of the RBF terms of (41) and (42) when the run starts, in the
    config's own form; :func:`warn_rbf_start` compares it with the paper's.
    """
    P = cfg.controller.params()
    z0 = np.concatenate([np.asarray(cfg.scenario.q0, float), np.asarray(cfg.scenario.qdot0, float)])
    sq = rbf_sq_norm(z0, P.rbf_centers, P.eta, P.rbf_offset, P.rbf_half_range, P.rbf_factor_max)
    return float(P.kN * np.max(sq))


@functools.cache
def _paper_start_gain() -> float:
    """:func:`rbf_start_gain` of the Section 4 defaults (a constant, computed once)."""
    return rbf_start_gain(Config())


def warn_rbf_start(cfg: "Config") -> float | None:
    """Log a warning when the paper's form starts more than ten times stiffer than the paper.

    With ``controller.rbf.form: paper`` (and the paper controller adapting),
    if :func:`rbf_start_gain` exceeds ten times the paper's value (the
    Section 4 defaults at their q0), a ``logging`` warning names the scaled
    form and its key, once per process: phi^T phi grows like 4.5^(2n), and a
    7-joint run at the paper's kN takes steps of about 1e-11 s.  Returns the
    ratio when it warned, else None.
    """
    c = cfg.controller
    if c.kind != "paper" or not c.ablation.adaptation or c.rbf.form != "paper":
        return None
    paper, here = _paper_start_gain(), rbf_start_gain(cfg)
    ratio = here / paper
    if not ratio > 10.0:
        return None
    _log_once(f"controller.rbf.form: paper on model {cfg.arm.label} ({cfg.n} joints): "
              f"kN phi^T phi at the start is {here:.3g}, {ratio:.3g} times the paper's "
              f"{paper:.3g} (phi^T phi grows like 4.5^(2n)); the adaptive law (42) will be "
              f"stiff and the run may crawl. Set controller.rbf.form: scaled (phi^T phi in "
              f"(0, 1] for any n; docs/paper-notes.md), or lower controller.kN")
    return ratio


def config_from_yaml_text(text: str, source: str = "config text",
                          base_dir: str | Path | None = None) -> Config:
    """Parse, type-check and validate a config given as YAML text.

    Keys that are absent take the paper's defaults; the text must give at
    least one.  A single number for a per-joint list means the same value on
    every joint.  A key given twice in a mapping is an error naming both lines
    (:func:`drake_fxt.yamlio.load_yaml`).  ``source`` names the text in error
    messages; ``base_dir`` is the folder that relative paths of
    ``scenario.model`` are relative to (the config file's folder; default the
    current folder).
    """
    raw = _yaml_data(text, source)
    if raw is None:
        raise ConfigError(f"{source} is empty; give at least one key, or omit --config for "
                          f"the defaults")
    if isinstance(raw, dict):
        _prepare_raw(raw)
    cfg = _load_mapping(raw, Config, Config(), "")
    given = _given_paths(raw)  # after the load, which refuses values too big to walk
    _resolve_model(cfg, Path.cwd() if base_dir is None else Path(base_dir))
    _fit_joints(cfg, given)
    _resolve_rbf(cfg)
    validate(cfg)
    warn_rbf_start(cfg)
    return cfg


def config_for_plant(plant: typing.Any, text: str = "", *, name: str = "my_arm") -> Config:
    """A config for a user's own finalized MultibodyPlant (``scenario.model.file: python://name``).

    n is the plant's number of actuated joints; ``text`` (YAML, optional) gives
    the keys to change, with the n-joint rule of :func:`config_from_yaml_text`:
    per-joint lists whose paper values differ per joint (q0, q_desired, M0,
    Lambda1, Lambda2, k1, k2, eta, ...) must be given.  A ``scenario.model``
    block in ``text`` is an error (the plant is the model).
    """
    try:
        register_python_arm(name, plant)
    except ValueError as e:
        raise ConfigError(f"scenario.model: {e}") from None
    raw = _yaml_data(text, "config_for_plant text") if text.strip() else {}
    if not isinstance(raw, dict):
        raise ConfigError(f"config_for_plant text: expected a mapping, got {quote(raw)}")
    scen = raw.setdefault("scenario", {})
    if not isinstance(scen, dict):
        raise ConfigError(f"scenario: expected a mapping, got {quote(scen)}")
    if "model" in scen:
        raise ConfigError("scenario.model: not with config_for_plant (the plant is the model)")
    scen["model"] = {"file": f"{PYTHON_SCHEME}{name}"}
    return config_from_yaml_text(yaml.safe_dump(raw), source="config_for_plant text")


def load_config(path: str | Path | None = None) -> Config:
    """Load a config file (default: the shipped paper config) and validate it.

    ``path`` may also name a shipped config (``three_link``); a file wins when
    both exist (:func:`drake_fxt.names.find_config`).
    """
    try:
        p = find_config(path)
    except FileNotFoundError as e:
        raise ConfigError(str(e)) from None
    source = f"config file {str(p)!r}"
    try:
        text = read_text_file(p, source)
    except UnreadableTextError as e:
        raise ConfigError(str(e)) from None
    return config_from_yaml_text(text, source=source, base_dir=p.resolve().parent)


def dump_config(cfg: Config) -> str:
    """The config as YAML text; loading it back gives an equal config.

    Drake's ``yaml_dump_typed`` writes the fields; a ``scenario.u_max`` with
    one value is written as that number, as the shipped file has it, and the
    effort limits as ``model``.
    """
    text = yaml_dump_typed(cfg)
    if len(cfg.scenario.u_max) == 1:  # Drake writes a list of scalars on one line
        text = re.sub(r"^(  u_max: )\[([^,\]]+)\]$", r"\1\2", text, count=1, flags=re.M)
    elif not cfg.scenario.u_max:
        text = re.sub(r"^(  u_max: )\[\]$", r"\1model", text, count=1, flags=re.M)
    for key in RBF_RANGE_KEYS:  # the rbf block's unresolved ranges
        if not getattr(cfg.controller.rbf, key):
            text = re.sub(rf"^(    {key}: )\[\]$", r"\1model", text, count=1, flags=re.M)
    return text


def choose_implementation(cfg: Config) -> tuple[str, str]:
    """The paper controller's implementation for ``cfg``, and why (recorded in the manifest).

    ``auto`` takes ``fused`` when it applies -- the model is the planar 2-link
    arm of Section 4 (its dynamics match the closed form), q_d is the
    sinusoid (the fused loop computes it inside) and the scheme is not cenic
    (which needs a MultibodyPlant) -- and ``compiled`` otherwise.  An explicit
    choice is kept; an explicit ``fused`` where it does not apply is a
    :class:`ConfigError`.
    """
    c = cfg.controller
    why_not = []
    if not cfg.arm.closed_form:
        why_not.append(f"model {cfg.arm.label}: {cfg.arm.closed_form_reason}")
    if cfg.scenario.q_desired.uses_waypoints:
        why_not.append("scenario.q_desired has waypoints (the fused loop computes the "
                       "sinusoid inside)")
    if cfg.simulator.integration_scheme == "cenic":
        why_not.append("cenic needs the diagram's MultibodyPlant")
    if c.implementation == "auto":
        if why_not:
            return "compiled", "auto: compiled, since the fused loop does not apply: " + \
                "; ".join(why_not)
        return "fused", "auto: fused (the paper's 2-link arm in closed form, the sinusoid)"
    if c.implementation == "fused" and why_not:
        raise ConfigError("controller.implementation: fused does not apply here: "
                          + "; ".join(why_not) + "; use auto, compiled or reference")
    return c.implementation, f"{c.implementation} (as configured)"


# ----------------------------------------------------------------------------
# Validation


def _require(cond: bool, field: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{field}: {msg}")


def _vector(cfg_section: object, section: str, name: str, n: int, *, positive: bool = True,
            allow_one: bool = False, model: str = "") -> np.ndarray:
    val = np.asarray(getattr(cfg_section, name), float)
    field = f"{section}.{name}"
    sizes = (1, n) if allow_one else (n,)
    where = f"model {model} has {n} controlled joint{'s' if n != 1 else ''}" if model else \
        f"{n} joints"
    _require(val.ndim == 1 and val.size in sizes, field,
             f"{val.size} value{'s' if val.size != 1 else ''}, but {where}; give "
             f"{'one value or ' if allow_one else ''}{n} values (one per joint)")
    _require(bool(np.all(np.isfinite(val))), field, f"values must be finite, got {quote(val)}")
    if positive:
        _require(bool(np.all(val > 0)), field,
                 f"every value must be > 0, got {quote(val)}")
    return val


def _values(cfg_section: object, section: str, name: str, *, positive: bool = True) -> None:
    """The values of a list whose length does not matter here (its controller does not run)."""
    val = np.asarray(getattr(cfg_section, name), float)
    field = f"{section}.{name}"
    _require(bool(np.all(np.isfinite(val))), field, f"values must be finite, got {quote(val)}")
    if positive:
        _require(bool(np.all(val > 0)), field, f"every value must be > 0, got {quote(val)}")


def _gains(cfg_section: object, section: str, names: tuple[str, ...], n: int, label: str,
           active: bool) -> None:
    """Per-joint gains: n positive values where they are used, positive values anyway."""
    for name in names:
        if active:
            _vector(cfg_section, section, name, n, model=label)
        else:
            _values(cfg_section, section, name)


def desired_at_zero(cfg: "Config") -> np.ndarray:
    """q_d(0) of the configured trajectory (the sinusoid or the first waypoint)."""
    qd = cfg.scenario.q_desired
    if qd.uses_waypoints:
        return np.asarray(qd.waypoints.positions[0], float)
    return sinusoidal_reference(0.0, qd.offset, qd.cos_amplitude, qd.sin_amplitude,
                                qd.frequency)[0]


def check_initial_error(q0: np.ndarray, qd0: np.ndarray, c: "ControllerConfig",
                        field: str = "scenario.q0") -> None:
    """Require z1(0) = q0 - q_d(0) strictly inside the envelope (16) at t = 0."""
    sigma, _, _ = performance_function(0.0, c.sigma0, c.sigma_inf, c.varpi)
    z10 = np.asarray(q0, float) - np.asarray(qd0, float)
    inside = inside_envelope(z10, sigma, c.k1, c.k2)
    if not np.all(inside):
        i = int(np.argmin(inside))
        raise ConfigError(
            f"{field}[{i}]: q0 - q_d(0) = {z10[i]:.4g} lies outside the prescribed "
            f"envelope (16) at t = 0; it must lie strictly in "
            f"({-c.k1[i] * sigma[i]:.4g}, {c.k2[i] * sigma[i]:.4g}), i.e. q0[{i}] in "
            f"({qd0[i] - c.k1[i] * sigma[i]:.4g}, {qd0[i] + c.k2[i] * sigma[i]:.4g})")


def _number(val: float, field: str, *, minimum: float = 0.0, strict: bool = True) -> None:
    """Require a finite number ``> minimum`` (``>= minimum`` if not ``strict``)."""
    ok = math.isfinite(val) and (val > minimum if strict else val >= minimum)
    _require(ok, field, f"must be a finite number {'>' if strict else '>='} {minimum:g}, "
             f"got {quote(val)}")


def _odd(x: int) -> bool:
    return x % 2 == 1


def _validate_rbf(r: RbfConfig, n: int, label: str) -> None:
    """``controller.rbf``: the form; n finite ranges where given or the scaled form needs them."""
    _require(r.form in RBF_FORMS, "controller.rbf.form",
             f"must be one of {', '.join(RBF_FORMS)}; got {quote(r.form)}")
    vals = {}
    for key in RBF_RANGE_KEYS:
        field = f"controller.rbf.{key}"
        if r.form == "scaled" and not getattr(r, key):
            raise ConfigError(f"{field}: the scaled form needs the ranges; model is resolved "
                              f"when the config loads, so a config changed in Python must give "
                              f"{n} numbers")
        if getattr(r, key):
            vals[key] = _vector(r, "controller.rbf", key, n, positive=key == "velocity_max",
                                model=label)
    if "position_lower" in vals and "position_upper" in vals:
        lo, hi = vals["position_lower"], vals["position_upper"]
        _require(bool(np.all(lo < hi)), "controller.rbf.position_upper",
                 f"must exceed position_lower joint by joint, got {quote(hi)} vs "
                 f"{quote(lo)}")


def validate(cfg: Config) -> None:
    """Check ranges, shapes and the paper's conditions; raise :class:`ConfigError`."""
    sc, c, o, sim = cfg.scenario, cfg.controller, cfg.output, cfg.simulator
    info = cfg.arm
    n, label = info.n, info.label
    _number(sc.t_final, "scenario.t_final")
    q0 = _vector(sc, "scenario", "q0", n, positive=False, model=label)
    _vector(sc, "scenario", "qdot0", n, positive=False, model=label)
    if sc.u_max:
        _vector(sc, "scenario", "u_max", n, allow_one=True, model=label)
    else:
        unlimited = [j for j, e in zip(info.joint_names, info.effort_limits, strict=True)
                     if not math.isfinite(e)]
        _require(not unlimited, "scenario.u_max",
                 f"model: model {label} gives no effort limit for joint(s) "
                 f"{', '.join(unlimited)}; give u_max as numbers instead")
    _require(math.isfinite(sc.disturbance_amplitude), "scenario.disturbance_amplitude",
             f"must be a finite number, got {quote(sc.disturbance_amplitude)}")
    if sc.q_desired.uses_waypoints:
        wp = sc.q_desired.waypoints
        try:
            validate_waypoints(wp.times, wp.positions, n=n)
        except WaypointError as e:
            raise ConfigError(f"{e} (model {label})") from None
    else:
        for name in ("offset", "cos_amplitude", "sin_amplitude", "frequency"):
            _vector(sc.q_desired, "scenario.q_desired", name, n, positive=False, model=label)
    _gains(c, "controller", ("M0", "H1", "H2", "Lambda1", "Lambda2", "K1", "K2", "eta"), n,
           label, c.kind == "paper")
    _gains(c, "controller", ("k1", "k2", "sigma0", "sigma_inf", "varpi"), n, label, True)
    _require(bool(np.all(np.asarray(c.sigma0) > np.asarray(c.sigma_inf))), "controller.sigma0",
             f"must exceed sigma_inf elementwise (17), got {quote(c.sigma0)} vs "
             f"{quote(c.sigma_inf)}")
    centres = np.asarray(c.rbf_centers, float)
    _require(centres.ndim == 1 and centres.size >= 1 and bool(np.all(np.isfinite(centres))),
             "controller.rbf_centers", "expected a non-empty list of finite numbers")
    _validate_rbf(c.rbf, n, label)
    for k in (1, 2, 3):
        m, nn, p, q = (getattr(c, f"{x}{k}") for x in "mnpq")
        for x in "mnpq":
            val = getattr(c, f"{x}{k}")
            _require(val > 0 and _odd(val), f"controller.{x}{k}",
                     f"must be a positive odd integer (Lemma 1), got {quote(val)}")
        _require(m > nn, f"controller.m{k}", f"must exceed n{k} (Lemma 1: m > n), "
                 f"got m{k}={m}, n{k}={nn}")
        _require(p < q, f"controller.p{k}", f"must be less than q{k} (Lemma 1: p < q), "
                 f"got p{k}={p}, q{k}={q}")
    for name in ("mu", "kN", "kd", "r1", "r2", "r3", "r4"):
        _number(getattr(c, name), f"controller.{name}")
    for name in ("U", "sign_width"):
        _number(getattr(c, name), f"controller.{name}", strict=False)
    _require(c.kind in KINDS, "controller.kind",
             f"must be one of {', '.join(KINDS)}; got {quote(c.kind)}")
    _require(c.implementation in IMPLEMENTATION_CHOICES, "controller.implementation",
             f"must be one of {', '.join(IMPLEMENTATION_CHOICES)}; got {quote(c.implementation)}")
    pm = sc.plant_mismatch
    _vector(pm, "scenario.plant_mismatch", "link_mass_scale", n, model=label)
    _number(pm.payload_mass, "scenario.plant_mismatch.payload_mass", strict=False)
    # A baseline's block is checked when it is the controller that runs (compare
    # validates each variant), so an unused block never forces a length.
    for block in ("computed_torque", "computed_torque_mismatched"):
        b = getattr(c, block)
        _gains(b, f"controller.{block}", ("kp", "kd"), n, label, c.kind == block)
        _number(b.model_mass_scale, f"controller.{block}.model_mass_scale")
    _gains(c.pd_gravity, "controller.pd_gravity", ("kp", "kd"), n, label,
           c.kind == "pd_gravity")
    _gains(c.smc_boundary_layer, "controller.smc_boundary_layer", ("Lambda", "K", "KD"), n,
           label, c.kind == "smc_boundary_layer")
    _number(c.smc_boundary_layer.boundary_layer, "controller.smc_boundary_layer.boundary_layer")
    _gains(c.rbf_smc, "controller.rbf_smc", ("Lambda", "Kv"), n, label, c.kind == "rbf_smc")
    for name in ("Gamma", "kappa"):
        _number(getattr(c.rbf_smc, name), f"controller.rbf_smc.{name}")
    _number(o.log_period, "output.log_period")
    schemes = GetIntegrationSchemes()
    _require(sim.integration_scheme in schemes, "simulator.integration_scheme",
             f"must be one of {', '.join(schemes)}; got {quote(sim.integration_scheme)}")
    if c.kind == "paper":
        choose_implementation(cfg)  # an explicit fused where it does not apply is refused
    _number(sim.max_step_size, "simulator.max_step_size")
    _number(sim.accuracy, "simulator.accuracy")
    _number(sim.target_realtime_rate, "simulator.target_realtime_rate", strict=False)
    _require(sim.start_time == 0.0, "simulator.start_time",
             f"must be 0 (the paper's initial conditions are given at t = 0), "
             f"got {quote(sim.start_time)}")
    check_initial_error(q0, desired_at_zero(cfg), c)

"""YAML-loadable configuration dataclasses, with validation on load.

The paper's Section 4 defaults ship as ``drake_fxt/configs/paper.yaml``.  Load
with :func:`load_config`; every problem is reported as one
:class:`ConfigError` that names the field (as a dotted path) and says what
would be valid.  Integrator settings are Drake's own ``SimulatorConfig``.
"""

import copy
import dataclasses as dc
import math
import os
import typing
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from .checks import ConfigError, MultiConfigError, Problems, number, require, vector
from .controllers import REGISTRY, Envelope, Setting, check_envelope, per_joint
from .describe import UnreadableTextError, quote, read_text_file
from .math.envelope import inside_envelope, performance_function
from .math.trajectory import sinusoidal_reference
from .names import (  # noqa: F401  (re-exported)
    IMPLEMENTATION_CHOICES,
    IMPLEMENTATIONS,
    PAPER_CONFIG,
    config_name,
    find_config,
    paper_config_path,
)
from .plant.arm import ArmInfo, arm_info
from .plant.model import PAPER_MODEL_FILE, ModelConfig, ModelError, paper_model
from .trajectories import WaypointError, WaypointsConfig, validate_waypoints
from .typed_yaml import PER_JOINT, dotted, file_order, given_paths, load_mapping, yaml_data
from .yamlio import SAFE_DUMPER, SAFE_LOADER, load_yaml

# NOTE: no ``from __future__ import annotations`` here: pydrake's YAML loader
# reads the real types from the dataclass fields.


__all__ = ["Config", "ConfigError", "ControllerConfig", "ScenarioConfig", "dump_config",
           "load_config"]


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

    offset: list[float] = per_joint(0.6, 0.3)
    cos_amplitude: list[float] = per_joint(0.5, 0.0)
    sin_amplitude: list[float] = per_joint(0.0, 0.8)
    frequency: list[float] = per_joint(1.0, 1.0)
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

    link_mass_scale: list[float] = per_joint(1.0, 1.0)
    payload_mass: float = 0.0


#: ``scenario.sensing.velocity``: the controller's qdot is measured, or estimated from q.
VELOCITY_SOURCES = ("measured", "estimated")


@dc.dataclass
class SensingConfig:
    """What the controller measures of the arm (``scenario.sensing``; needs a sample period).

    Gaussian noise of standard deviation ``position_noise`` (rad) and
    ``velocity_noise`` (rad/s) per joint (one value: every joint), drawn from
    ``seed`` and the sample's index; ``encoder_counts`` per revolution
    quantize the measured q (0: none); ``velocity`` is ``measured`` (the true
    qdot plus its noise) or ``estimated``: the backward difference of the
    measured q through a first-order low-pass at ``velocity_cutoff`` (Hz).
    The controller alone sees the measurements (docs/paper-notes.md, "The
    sampled controller").
    """

    position_noise: list[float] = per_joint(0.0, 0.0)
    velocity_noise: list[float] = per_joint(0.0, 0.0)
    seed: int = 0
    encoder_counts: int = 0
    velocity: str = "measured"
    velocity_cutoff: float = 0.0

    @property
    def on(self) -> bool:
        """Whether the controller reads anything but the true state."""
        return bool(np.any(np.asarray(self.position_noise, float) != 0)
                    or np.any(np.asarray(self.velocity_noise, float) != 0)
                    or self.encoder_counts != 0 or self.velocity != "measured")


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
    q0: list[float] = per_joint(1.4, 0.8)
    qdot0: list[float] = per_joint(0.0, 0.0)
    u_max: list[float] = per_joint(50.0, model=True)
    disturbance_amplitude: float = 0.3
    q_desired: DesiredTrajectoryConfig = dc.field(default_factory=DesiredTrajectoryConfig)
    plant_mismatch: PlantMismatchConfig = dc.field(default_factory=PlantMismatchConfig)
    envelope: Envelope = dc.field(default_factory=Envelope)
    sensing: SensingConfig = dc.field(default_factory=SensingConfig)
    actuation_delay: int = 0
    plant_time_step: float = 0.0


def _builtin_blocks() -> dict[str, typing.Any]:
    """The defaults of every built-in kind's block (what the shipped paper config gives)."""
    return {kind: REGISTRY.get(kind).params() for kind in REGISTRY.builtin_kinds()}


@dc.dataclass
class ControllerConfig:
    """``controller``: the ``kind`` that runs, its ``implementation`` and the kinds' blocks.

    ``blocks`` maps a kind to its params (``controller.<kind>`` of the YAML,
    :class:`drake_fxt.controllers.Controller.params`): every kind the config
    gives, and the kind that runs.  ``implementation`` is ``auto`` or one of
    the kind's implementations (the paper's: ``fused``, ``compiled``,
    ``reference``; :func:`choose_implementation`); a kind with one
    implementation ignores it.  ``sample_period`` (s): the controller runs
    sampled at that period with its torque held (docs/paper-notes.md, "The
    sampled controller"); None: continuous in time.
    """

    kind: str = "paper"
    implementation: str = "auto"
    sample_period: typing.Optional[float] = None  # noqa: UP045 (pydrake's loader reads it)
    blocks: dict[str, typing.Any] = dc.field(default_factory=lambda: _builtin_blocks())

    @property
    def params(self) -> typing.Any:
        """The params of the kind that runs."""
        return self.blocks[self.kind]


@dc.dataclass
class OutputConfig:
    """What is logged and drawn.

    ``log_period`` is the sampling period of every logger (s);
    ``figure_formats`` the files each figure is written as (``png``, ``pdf``,
    ``svg``: vector formats for a paper; ``[]`` writes no figures, for runs whose
    numbers are all that is wanted), ``dpi`` the PNGs' resolution.
    """

    log_period: float = 0.001
    figure_formats: list[str] = dc.field(default_factory=lambda: ["png"])
    dpi: float = 120.0


#: The figure formats ``output.figure_formats`` may list.
FIGURE_FORMATS = ("png", "pdf", "svg")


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

#: The caps of the lists whose length is free (README, Configuration).
LIST_CAPS = {
    "scenario.q_desired.waypoints.times": 1000,
    "scenario.q_desired.waypoints.positions": 1000,
}
#: The envelope's keys, which configs before ``scenario.envelope`` gave under ``controller``.
ENVELOPE_KEYS = tuple(f.name for f in dc.fields(Envelope))


#: The keys of ``controller`` besides the kinds' blocks.
CONTROLLER_KEYS = ("kind", "implementation", "sample_period")


def _load_controller(raw: object) -> ControllerConfig:
    """``controller``: ``kind``, ``implementation`` and each ``controller.<kind>`` block.

    A block is loaded with its kind's params type (the registry), so an
    unknown key, a wrong type or a wrong list names the dotted field.
    """
    kinds = REGISTRY.kinds()
    if not isinstance(raw, dict):
        raise ConfigError(f"controller: expected a mapping with the keys kind, implementation "
                          f"or a kind's block ({', '.join(kinds)}); got {quote(raw)}")
    top = {k: v for k, v in raw.items() if k in CONTROLLER_KEYS}
    found = Problems()  # every block's problems at once
    for key in raw:
        if key not in top and key not in kinds:
            with found.check():
                raise ConfigError(f"{dotted('controller', key)}: unknown key; valid keys here "
                                  f"are {', '.join(CONTROLLER_KEYS)} and the registered kinds' "
                                  f"blocks "
                                  f"({', '.join(kinds)})")
    c = ControllerConfig(blocks={})
    with found.check():
        c = load_mapping(top, ControllerConfig, ControllerConfig(blocks={}), "controller")
    c.blocks = _builtin_blocks()
    for key, val in raw.items():
        if key not in top and key in kinds:
            with found.check():
                c.blocks[key] = _load_block(key, val)
    found.raise_any()
    return c


def _load_block(kind: str, raw: object) -> typing.Any:
    """The params of ``kind`` from its YAML block (``{}``: the defaults)."""
    schema = REGISTRY.get(kind).params
    where = f"controller.{kind}"
    hints = typing.get_type_hints(schema)
    given = raw if isinstance(raw, dict) else {}
    bad = [k for k in given if hints.get(k) is Envelope]
    if bad:
        raise ConfigError(f"{where}.{bad[0]}: not a key of this block; the envelope is "
                          f"scenario.envelope (it judges every controller)")
    valid = [f.name for f in dc.fields(schema) if hints[f.name] is not Envelope]
    found = Problems()
    for k in given:
        if k not in hints:
            with found.check():
                raise ConfigError(f"{dotted(where, k)}: unknown key; valid keys here are "
                                  f"{', '.join(valid)}")
    known = {k: v for k, v in given.items() if k in hints} if isinstance(raw, dict) else raw
    block = schema()
    with found.check():
        block = load_mapping({} if known is None else known, schema, schema(), where)
    found.raise_any()
    return block


def _flat_owners(key: object) -> list[str]:
    """The new places of a key that older configs gave directly under ``controller``.

    ``scenario.envelope`` for the envelope's keys, else ``controller.<kind>``
    of every registered kind that claims the key (:attr:`Controller.flat_keys`),
    in registry order: the paper's ``eta`` and ``rbf_centers`` were rbf_smc's too.
    """
    if key in ENVELOPE_KEYS:
        return ["scenario.envelope"]
    return [f"controller.{kind}" for kind in REGISTRY.kinds()
            if key in REGISTRY.get(kind).flat_keys]


def normalize_key(path: str) -> str:
    """A dotted config key in its current form (``controller.kN`` -> ``controller.paper.kN``).

    Keys of the current form are returned unchanged.
    """
    parts = path.split(".")
    if len(parts) >= 2 and parts[0] == "controller":
        owners = _flat_owners(parts[1])
        if owners:
            return ".".join([owners[0], *parts[1:]])
    return path


def set_key(raw: dict, key: str, value: object, where: str) -> None:
    """Set ``raw[a][b][c] = value`` for ``key = "a.b.c"`` in its current form, making mappings.

    A key of an older config form (``controller.kN``) is set at its current
    place (:func:`normalize_key`).  A prefix that holds something other than a
    mapping is a :class:`ConfigError` naming ``where``.
    """
    parts = normalize_key(key).split(".")
    node = raw
    for i, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"{where}: {'.'.join(parts[:i + 1])} is {quote(child)}, not a "
                              f"mapping, so {key} cannot be set")
        node = child
    node[parts[-1]] = copy.deepcopy(value)


def parse_override(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` of ``--set``: a dotted key and a YAML value (``2``, ``[1, 2]``, ``scaled``)."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part.isidentifier() for part in key.split(".")):
        raise ConfigError(f"--set: expected KEY=VALUE with a dotted KEY such as "
                          f"scenario.t_final=2, got {quote(text)}")
    try:
        return key, load_yaml(value) if value.strip() else None
    except yaml.YAMLError as e:
        raise ConfigError(f"--set {key}: the value {quote(value)} is not YAML: "
                          f"{getattr(e, 'problem', e)}") from None


def normalize_mapping(raw: dict) -> None:
    """Move the keys older configs gave flat under ``controller`` to their current places.

    Giving a key in both forms is a :class:`ConfigError` naming both; a key that
    several kinds claim goes to each of them, and only the first one's block
    may not give it too (another's own value is kept).
    """
    c = raw.get("controller")
    if not isinstance(c, dict):
        return
    for key in list(c):
        owners = _flat_owners(key)
        if not owners:
            continue
        value = c.pop(key)
        for i, owner in enumerate(owners):
            section, name = owner.split(".")
            parent = raw.setdefault(section, {})
            if not isinstance(parent, dict):
                return  # the loader names the section that is not a mapping
            target = parent.setdefault(name, {})
            if not isinstance(target, dict):
                raise ConfigError(f"{owner}: expected a mapping, got {quote(target)}")
            if key in target and i == 0:
                raise ConfigError(f"controller.{key} and {owner}.{key} are both given: they "
                                  f"are one key (controller.{key} is its old name); give only "
                                  f"{owner}.{key}")
            target.setdefault(key, copy.deepcopy(value))


def _model_words(raw: object, schema: type, path: str) -> None:
    """A per-joint value written ``model`` becomes ``[]`` where the field allows it.

    ``[]`` or another string there is refused, naming the field.
    """
    if not isinstance(raw, dict) or not dc.is_dataclass(schema):
        return
    hints = typing.get_type_hints(schema)
    for f in dc.fields(schema):
        if f.name not in raw:
            continue
        where = dotted(path, f.name)
        tp = hints[f.name]
        if f.metadata.get(PER_JOINT) == "model":
            val = raw[f.name]
            if val == "model":
                raw[f.name] = []
            elif val == [] or isinstance(val, str):
                raise ConfigError(f"{where}: expected a number or a list of numbers (one per "
                                  f"joint), or model (the model's values); got {quote(val)}")
        elif tp is ControllerConfig and isinstance(raw[f.name], dict):
            for kind, block in raw[f.name].items():
                if kind in REGISTRY.kinds():
                    _model_words(block, REGISTRY.get(kind).params, f"{where}.{kind}")
        elif isinstance(tp, type) and dc.is_dataclass(tp):
            _model_words(raw[f.name], tp, where)


def _prepare_raw(raw: dict) -> None:
    """Bring the YAML data to the schema's form before it is loaded.

    The old flat ``controller`` keys move (:func:`normalize_mapping`); ``model``
    becomes ``[]`` where a per-joint field allows it (:func:`_model_words`); a
    ``scenario.model`` block that names another file than the paper's arm and
    gives no ``gravity`` gets Drake's default gravity (the field's default, the
    paper's arm, has the paper's 9.8).
    """
    normalize_mapping(raw)
    _model_words(raw, Config, "")
    scen = raw.get("scenario")
    if not isinstance(scen, dict):
        return
    model = scen.get("model")
    if isinstance(model, dict) and "gravity" not in model \
            and model.get("file", PAPER_MODEL_FILE) != PAPER_MODEL_FILE:
        model["gravity"] = []


def _per_joint_paths(cfg: "Config") -> list[tuple[str, object, str, str]]:
    """``(dotted path, owner object, field name, per-joint kind)`` of every per-joint list."""
    out = []

    def walk(obj: object, path: str) -> None:
        for f in dc.fields(obj):
            val = getattr(obj, f.name)
            where = f"{path}.{f.name}"
            if f.metadata.get(PER_JOINT):
                out.append((where, obj, f.name, f.metadata[PER_JOINT]))
            elif dc.is_dataclass(val) and not isinstance(val, type) and where != \
                    "scenario.model" and not (isinstance(val, Envelope) and path != "scenario"):
                walk(val, where)  # a block's Envelope is scenario.envelope's copy

    walk(cfg.scenario, "scenario")
    for kind, block in cfg.controller.blocks.items():
        walk(block, f"controller.{kind}")
    return out


def _active(cfg: "Config", path: str) -> bool:
    """Whether a per-joint field is used by this config (so its length matters).

    The sinusoid's keys are unused with waypoints, and a kind's block unless it
    is the kind that runs.  The envelope (16)-(17) judges every controller.
    """
    if path.startswith("scenario.q_desired.") and cfg.scenario.q_desired.uses_waypoints:
        return False
    parts = path.split(".")
    if parts[0] == "controller":
        return cfg.controller.kind == parts[1]
    return True


def _fit_joints(cfg: "Config", given: typing.Collection[str]) -> None:
    """Give every per-joint list n values: one value is broadcast (rule of issue 10).

    On a model other than the paper's arm, a list the config leaves out takes
    its default when the default gives the same value for every joint
    (H1 = 10, K1 = 8, ...); when the default differs per joint (M0, Lambda1,
    k1, eta, q0, q_desired, ...) a used list is an error naming it, since the
    paper's 2-joint numbers are never reused silently.  A list whose
    controller does not run is left as it is; ``[]`` (``model``) is kept.
    """
    problems = Problems()
    for path, obj, name, kind in _per_joint_paths(cfg):
        with problems.check():
            _fit_one(cfg, given, path, obj, name, kind)
    problems.raise_any()


def _fit_one(cfg: "Config", given: typing.Collection[str], path: str, obj: object, name: str,
             kind: str) -> None:
    """:func:`_fit_joints` of one list; ConfigError naming it."""
    info = cfg.arm
    n, label = info.n, info.label
    joints = f"{n} controlled joint{'s' if n != 1 else ''}"
    val = list(getattr(obj, name))
    if path == "scenario.u_max":  # one value stays one value (the bound of every joint)
        if len(val) not in (0, 1, n):
            raise ConfigError(f"{path}: {len(val)} values, but model {label} has {joints}; "
                              f"give one value, {n} values or model")
        return
    if kind == "model" and not val:
        return
    if path not in given and not info.paper_arm:
        if len(set(val)) == 1:
            setattr(obj, name, val[:1] * n)
        elif _active(cfg, path):
            raise ConfigError(
                f"{path}: not given, and the default {val} is for the paper's 2-joint arm; "
                f"model {label} has {joints}: give {n} values (or one for every joint)")
        return
    if len(val) == n:
        return
    if len(val) == 1:
        setattr(obj, name, val * n)
    elif _active(cfg, path):
        raise ConfigError(f"{path}: {len(val)} value{'s' if len(val) != 1 else ''}, but "
                          f"model {label} has {joints}; give {n} values or one for every "
                          f"joint{' or model' if kind == 'model' else ''}")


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


def setting(cfg: "Config") -> Setting:
    """What a controller's ``prepare`` reads of ``cfg``'s scenario."""
    info = cfg.arm
    sc = cfg.scenario
    return Setting(n=info.n, label=info.label, joint_names=tuple(info.joint_names),
                   position_lower=np.asarray(info.position_lower, float),
                   position_upper=np.asarray(info.position_upper, float),
                   velocity_upper=np.asarray(info.velocity_upper, float),
                   q0=np.asarray(sc.q0, float), qdot0=np.asarray(sc.qdot0, float),
                   envelope=sc.envelope)


def with_kind(cfg: "Config", kind: str, params: typing.Any = None) -> "Config":
    """``cfg`` running ``kind``: with ``params``, or the config's block of it, or its defaults.

    The block is fitted to the model's n and prepared (:func:`validate`); the
    other blocks are kept.
    """
    c = cfg.controller
    blocks = dict(c.blocks)
    if params is not None:
        blocks[kind] = params
    elif kind not in blocks:
        blocks[kind] = REGISTRY.get(kind).params()
        fresh = dc.replace(cfg, controller=dc.replace(c, kind=kind, blocks=blocks))
        _fit_joints_of(fresh, kind)
        blocks = fresh.controller.blocks
    out = dc.replace(cfg, controller=dc.replace(c, kind=kind, blocks=blocks))
    validate(out)
    return out


def _fit_joints_of(cfg: "Config", kind: str) -> None:
    """:func:`_fit_joints` of one block the config did not give."""
    given = {p for p, *_ in _per_joint_paths(cfg) if not p.startswith(f"controller.{kind}.")}
    _fit_joints(cfg, given)


def config_from_yaml_text(text: str, source: str = "config text",
                          base_dir: str | Path | None = None,
                          overrides: typing.Sequence[tuple[str, object]] = ()) -> Config:
    """Load a config from YAML text (keys absent from the text keep their defaults).

    Relative model paths are resolved against ``base_dir`` (default: the
    working directory).  The keys of older configs (``controller.kN``,
    ``controller.k1``, ...) load as their current ones (:func:`normalize_key`).
    ``overrides`` are ``(dotted key, value)`` pairs set over the text's keys
    (``--set``, :func:`parse_override`).
    """
    raw = yaml_data(text, source)
    if raw is None:
        raise ConfigError(f"{source} is empty; give at least one key, or omit --config for "
                          f"the defaults")
    if isinstance(raw, dict):
        normalize_mapping(raw)
        for key, value in overrides:
            set_key(raw, key, value, f"--set {key}")
        _prepare_raw(raw)
    try:
        cfg = load_mapping(raw, Config, Config(), "", caps=LIST_CAPS,
                           special={ControllerConfig: _load_controller})
    except MultiConfigError as e:  # in the order of the file (the load found them by section)
        raise MultiConfigError(file_order(e.problems, given_paths(raw))) from None
    given = given_paths(raw)  # after the load, which refuses values too big to walk
    c = cfg.controller
    REGISTRY.get(c.kind)  # an unknown kind is named before the model loads
    if c.kind not in c.blocks:
        c.blocks[c.kind] = REGISTRY.get(c.kind).params()
    _resolve_model(cfg, Path.cwd() if base_dir is None else Path(base_dir))
    found = Problems()
    with found.check():
        _fit_joints(cfg, given)
    if found:  # the lists do not fit the arm: check only what does not depend on them
        _validate_scenario_numbers(cfg, found)
        _validate_simulator_and_output(cfg, found)
    else:
        validate(cfg, found)
    found.found = file_order(found.found, given)
    found.raise_any()
    return cfg


def load_config(path: str | Path | None = None,
                overrides: typing.Sequence[tuple[str, object]] = ()) -> Config:
    """Load a config file (default: the shipped paper config) and validate it.

    ``path`` may also name a shipped config (``three_link``); a file wins when
    both exist (:func:`drake_fxt.names.find_config`).  ``overrides``: as in
    :func:`config_from_yaml_text`.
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
    return config_from_yaml_text(text, source=source, base_dir=p.resolve().parent,
                                 overrides=overrides)


def _data(obj: object) -> object:
    """A config dataclass as plain YAML data (Drake's ``yaml_dump_typed`` read back)."""
    return yaml.load(yaml_dump_typed(obj), Loader=SAFE_LOADER)


def _model_word_back(data: object, obj: object) -> None:
    """``[]`` of a per-joint field that allows ``model`` is written ``model``."""
    if not (isinstance(data, dict) and dc.is_dataclass(obj)):
        return
    for f in dc.fields(obj):
        if f.name not in data:
            continue
        if f.metadata.get(PER_JOINT) == "model" and data[f.name] == []:
            data[f.name] = "model"
        elif dc.is_dataclass(getattr(obj, f.name)):
            _model_word_back(data[f.name], getattr(obj, f.name))


def config_data(cfg: Config) -> dict:
    """The config as plain YAML data, in the current form (``controller.<kind>`` blocks)."""
    scenario = _data(cfg.scenario)
    _model_word_back(scenario, cfg.scenario)
    if len(cfg.scenario.u_max) == 1:
        scenario["u_max"] = float(cfg.scenario.u_max[0])
    controller: dict[str, object] = {k: getattr(cfg.controller, k) for k in CONTROLLER_KEYS}
    kinds = REGISTRY.kinds()
    for kind, block in sorted(cfg.controller.blocks.items(), key=lambda kb: kinds.index(kb[0])):
        data = _data(block)
        hints = typing.get_type_hints(type(block))
        for f in dc.fields(block):
            if hints[f.name] is Envelope:
                data.pop(f.name, None)
        _model_word_back(data, block)
        controller[kind] = data
    return {"scenario": scenario, "controller": controller, "simulator": _data(cfg.simulator),
            "output": _data(cfg.output)}


class _Dumper(SAFE_DUMPER):
    """Block mappings, lists on one line (as Drake's ``yaml_dump_typed`` writes them)."""


_Dumper.add_representer(
    list, lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data,
                                                         flow_style=True))


def dump_config(cfg: Config) -> str:
    """The config as YAML text in the current form; loading it back gives an equal config."""
    return yaml.dump(config_data(cfg), Dumper=_Dumper, sort_keys=False,
                     default_flow_style=False, width=100)


def choose_implementation(cfg: Config) -> tuple[str, str]:
    """The implementation of ``cfg``'s controller, and why (recorded in the manifest).

    A kind with one implementation runs it.  For a kind with a fused loop
    (:attr:`Controller.fused`), ``auto`` takes ``fused`` when it applies --
    the model is the planar 2-link arm of Section 4 (its dynamics match the
    closed form), q_d is the sinusoid (the fused loop computes it inside) and
    the scheme is not cenic (which needs a MultibodyPlant) -- and the kind's
    first implementation otherwise.  An explicit choice is kept; an explicit
    ``fused`` where it does not apply is a :class:`ConfigError`.
    """
    c = cfg.controller
    ctrl = REGISTRY.get(c.kind)
    if not ctrl.implementations:
        return c.kind, f"controller.kind: {c.kind}"
    valid = ("auto", *(("fused",) if ctrl.fused else ()), *ctrl.implementations)
    require(c.implementation in valid, "controller.implementation",
            f"must be one of {', '.join(valid)} for controller.kind {c.kind}; got "
            f"{quote(c.implementation)}")
    why_not = []
    if ctrl.fused is None:
        why_not.append(f"controller.kind {c.kind} has no fused loop")
    if not cfg.arm.closed_form:
        why_not.append(f"model {cfg.arm.label}: {cfg.arm.closed_form_reason}")
    if cfg.scenario.q_desired.uses_waypoints:
        why_not.append("scenario.q_desired has waypoints (the fused loop computes the "
                       "sinusoid inside)")
    if cfg.simulator.integration_scheme == "cenic":
        why_not.append("cenic needs the diagram's MultibodyPlant")
    if cfg.controller.sample_period is not None:
        why_not.append("controller.sample_period is set: the fused loop is continuous in time; "
                       "use implementation: compiled")
    if cfg.scenario.plant_time_step:
        why_not.append("scenario.plant_time_step needs the diagram's MultibodyPlant")
    first = ctrl.implementations[0]
    if c.implementation == "auto":
        if why_not:
            return first, f"auto: {first}, since the fused loop does not apply: " + \
                "; ".join(why_not)
        return "fused", "auto: fused (the paper's 2-link arm in closed form, the sinusoid)"
    if c.implementation == "fused" and why_not:
        raise ConfigError("controller.implementation: fused does not apply here: "
                          + "; ".join(why_not) + f"; use auto or one of "
                          f"{', '.join(ctrl.implementations)}")
    return c.implementation, f"{c.implementation} (as configured)"


# ----------------------------------------------------------------------------
# Validation


def desired_at_zero(cfg: "Config") -> np.ndarray:
    """q_d(0) of the configured trajectory (the sinusoid or the first waypoint)."""
    qd = cfg.scenario.q_desired
    if qd.uses_waypoints:
        return np.asarray(qd.waypoints.positions[0], float)
    return sinusoidal_reference(0.0, qd.offset, qd.cos_amplitude, qd.sin_amplitude,
                                qd.frequency)[0]


def check_initial_error(q0: np.ndarray, qd0: np.ndarray, env: Envelope,
                        field: str = "scenario.q0") -> None:
    """Require z1(0) = q0 - q_d(0) strictly inside the envelope (16) at t = 0."""
    sigma, _, _ = performance_function(0.0, env.sigma0, env.sigma_inf, env.varpi)
    z10 = np.asarray(q0, float) - np.asarray(qd0, float)
    inside = inside_envelope(z10, sigma, env.k1, env.k2)
    if not np.all(inside):
        i = int(np.argmin(inside))
        k1, k2 = env.k1, env.k2
        raise ConfigError(
            f"{field}[{i}]: q0 - q_d(0) = {z10[i]:.4g} lies outside the prescribed "
            f"envelope (16) at t = 0; it must lie strictly in "
            f"({-k1[i] * sigma[i]:.4g}, {k2[i] * sigma[i]:.4g}), i.e. q0[{i}] in "
            f"({qd0[i] - k1[i] * sigma[i]:.4g}, {qd0[i] + k2[i] * sigma[i]:.4g})")


def validate(cfg: Config, problems: Problems | None = None) -> None:
    """Check ranges and shapes, and prepare the block of the kind that runs.

    The kind's ``prepare`` (:class:`~drake_fxt.controllers.Controller`)
    checks its block against the scenario and resolves what it reads off the
    model; the prepared block replaces the config's.  Every independent
    check runs, and their problems are raised together, in the order of the
    config's sections (:class:`~drake_fxt.checks.MultiConfigError`; one problem
    as a plain :class:`ConfigError`).  ``problems``: add to these instead,
    and raise them together.
    """
    found = Problems() if problems is None else problems
    _validate_scenario_numbers(cfg, found)
    _validate_scenario(cfg, found)
    _validate_controller(cfg, found)
    _validate_sampling(cfg, found)
    _validate_simulator_and_output(cfg, found)
    if not found:  # needs a valid q0, q_d and envelope
        with found.check():
            check_initial_error(np.asarray(cfg.scenario.q0, float), desired_at_zero(cfg),
                                cfg.scenario.envelope)
    if problems is None:
        found.raise_any()


def _validate_scenario_numbers(cfg: Config, found: Problems) -> None:
    """The scenario's single numbers, which do not depend on the arm."""
    sc = cfg.scenario
    with found.check():
        number(sc.t_final, "scenario.t_final")
    with found.check():
        require(math.isfinite(sc.disturbance_amplitude), "scenario.disturbance_amplitude",
                f"must be a finite number, got {quote(sc.disturbance_amplitude)}")
    with found.check():
        number(sc.plant_mismatch.payload_mass, "scenario.plant_mismatch.payload_mass",
               strict=False)


def _validate_scenario(cfg: Config, found: Problems) -> None:
    """The scenario's per-joint lists and trajectory."""
    sc = cfg.scenario
    info = cfg.arm
    n, label = info.n, info.label
    for name in ("q0", "qdot0"):
        with found.check():
            vector(sc, "scenario", name, n, positive=False, model=label)
    with found.check():
        if sc.u_max:
            vector(sc, "scenario", "u_max", n, allow_one=True, model=label)
        else:
            unlimited = [j for j, e in zip(info.joint_names, info.effort_limits, strict=True)
                         if not math.isfinite(e)]
            require(not unlimited, "scenario.u_max",
                    f"model: model {label} gives no effort limit for joint(s) "
                    f"{', '.join(unlimited)}; give u_max as numbers instead")
    if sc.q_desired.uses_waypoints:
        wp = sc.q_desired.waypoints
        with found.check():
            try:
                validate_waypoints(wp.times, wp.positions, n=n)
            except WaypointError as e:
                raise ConfigError(f"{e} (model {label})") from None
    else:
        for name in ("offset", "cos_amplitude", "sin_amplitude", "frequency"):
            with found.check():
                vector(sc.q_desired, "scenario.q_desired", name, n, positive=False, model=label)
    with found.check():
        check_envelope(sc.envelope, n, label, "scenario.envelope")
    with found.check():
        vector(sc.plant_mismatch, "scenario.plant_mismatch", "link_mass_scale", n, model=label)


def _validate_controller(cfg: Config, found: Problems) -> None:
    c = cfg.controller
    ctrl = REGISTRY.get(c.kind)
    with found.check():
        require(c.implementation in IMPLEMENTATION_CHOICES, "controller.implementation",
                f"must be one of {', '.join(IMPLEMENTATION_CHOICES)}; got "
                f"{quote(c.implementation)}")
    if c.kind not in c.blocks:
        with found.check():
            raise ConfigError(f"controller.{c.kind}: no block of the kind that runs; make the "
                              f"config with drake_fxt.config.with_kind")
        return
    block = c.blocks[c.kind]
    if not isinstance(block, ctrl.params):
        with found.check():
            raise ConfigError(f"controller.{c.kind}: expected {ctrl.params.__name__}, got "
                              f"{type(block).__name__}")
        return
    if found:  # the block is checked against a valid scenario only
        return
    with found.check():
        if ctrl.prepare is not None:
            c.blocks[c.kind] = ctrl.prepare(block, setting(cfg), f"controller.{c.kind}")
        choose_implementation(cfg)  # an explicit fused where it does not apply is refused


def _validate_sampling(cfg: Config, found: Problems) -> None:
    """``controller.sample_period`` and what needs it: sensing, actuation delay; the plant step."""
    sc, T = cfg.scenario, cfg.controller.sample_period
    sampled = "needs controller.sample_period (the controller must be sampled)"
    with found.check():
        if T is not None:
            number(T, "controller.sample_period")
    with found.check():
        d = sc.actuation_delay
        require(isinstance(d, int) and not isinstance(d, bool) and d >= 0,
                "scenario.actuation_delay", f"must be a whole number of samples >= 0, got "
                f"{quote(d)}")
        require(d == 0 or T is not None, "scenario.actuation_delay", f"{d}: {sampled}")
    with found.check():
        number(sc.plant_time_step, "scenario.plant_time_step", strict=False)
    s, where = sc.sensing, "scenario.sensing"
    for name in ("position_noise", "velocity_noise"):
        with found.check():
            vector(s, where, name, cfg.n, positive=False, model=cfg.arm.label)
            require(bool(np.all(np.asarray(getattr(s, name), float) >= 0)), f"{where}.{name}",
                    f"standard deviations must be >= 0, got {quote(getattr(s, name))}")
    for name in ("seed", "encoder_counts"):
        with found.check():
            val = getattr(s, name)
            require(isinstance(val, int) and not isinstance(val, bool) and val >= 0,
                    f"{where}.{name}", f"must be a whole number >= 0, got {quote(val)}")
    with found.check():
        require(s.velocity in VELOCITY_SOURCES, f"{where}.velocity",
                f"must be one of {', '.join(VELOCITY_SOURCES)}; got {quote(s.velocity)}")
        if s.velocity == "estimated":
            require(math.isfinite(s.velocity_cutoff) and s.velocity_cutoff > 0,
                    f"{where}.velocity_cutoff", f"must be a finite number > 0 (Hz) with "
                    f"velocity: estimated, got {quote(s.velocity_cutoff)}")
            require(not np.any(np.asarray(s.velocity_noise, float) != 0),
                    f"{where}.velocity_noise", "applies to a measured velocity; with "
                    "velocity: estimated the noise is that of the positions: give 0")
        else:
            require(s.velocity_cutoff == 0, f"{where}.velocity_cutoff",
                    f"applies only with velocity: estimated (got {quote(s.velocity_cutoff)} "
                    f"with velocity: measured); give 0")
    with found.check():
        require(not s.on or T is not None, where, sampled)


def _validate_simulator_and_output(cfg: Config, found: Problems) -> None:
    sim = cfg.simulator
    schemes = GetIntegrationSchemes()
    with found.check():
        require(sim.integration_scheme in schemes, "simulator.integration_scheme",
                f"must be one of {', '.join(schemes)}; got {quote(sim.integration_scheme)}")
    for name, strict in (("max_step_size", True), ("accuracy", True),
                         ("target_realtime_rate", False)):
        with found.check():
            number(getattr(sim, name), f"simulator.{name}", strict=strict)
    with found.check():
        require(sim.start_time == 0.0, "simulator.start_time",
                f"must be 0 (the paper's initial conditions are given at t = 0), "
                f"got {quote(sim.start_time)}")
    with found.check():
        number(cfg.output.log_period, "output.log_period")
    with found.check():
        number(cfg.output.dpi, "output.dpi")
    with found.check():
        f = cfg.output.figure_formats
        require(len(set(f)) == len(f) and set(f) <= set(FIGURE_FORMATS),
                "output.figure_formats", f"expected any of {', '.join(FIGURE_FORMATS)}, "
                f"each once, or [] for no figures; got {quote(f)}")

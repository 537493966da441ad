"""The sweep spec: parsing, validation, random draws, and the cases with their ids.

A spec is a YAML file with the keys ``base``, ``overrides``, ``grid``,
``random`` and ``save`` (README, "Sweeps and Monte Carlo studies").  Every case is validated before
anything runs (:func:`build_cases`), and ``case_id`` is the SHA-256 of
:func:`canonical_json` of the case's complete config.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import hashlib
import itertools
import json
import math
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from ..config import (
    ConfigError,
    config_from_yaml_text,
    dump_config,
    normalize_key,
    normalize_mapping,
    set_key,
)
from ..describe import UnreadableTextError, quote, read_text_file
from ..names import paper_config_path
from ..plant.model import MODELS_DIR, PACKAGE, _distribution_share
from ..yamlio import SAFE_DUMPER, SAFE_LOADER, load_yaml

if TYPE_CHECKING:
    from ..config import Config

#: The keys of a spec, in the documented order.
SPEC_KEYS = ("base", "overrides", "grid", "random", "save")
#: The keys of ``random``.
RANDOM_KEYS = ("count", "seed", "params")
#: The distributions of ``random.params``.
DISTRIBUTIONS = ("uniform", "normal", "choice")
#: The values of ``save``.
SAVE = ("metrics", "trajectories")
#: How many times one draw of a ``normal`` parameter is repeated at most when the
#: drawn value makes the case invalid.
MAX_REDRAWS = 100
#: The most cases a spec may have (draws times grid points); checked before anything is
#: drawn, since every case is validated, and held in memory, before anything runs.
MAX_CASES = 100_000
#: The most entries of any list in a spec (a grid list, a ``choice``, a vector of bounds,
#: a list in an override or a grid value); checked before a case is made.
MAX_LIST = 10_000
#: The dotted key of a model file; its value is replaced by the file's content
#: hash in :func:`canonical_json`, and relative paths are made absolute
#: (:func:`absolute_model_paths`).
MODEL_FILE_KEY = "scenario.model.file"
#: The dotted key of the model block's package map (folders relative to the config).
PACKAGE_MAP_KEY = "scenario.model.package_map"

_DOTTED = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_FIELD = re.compile(r"([A-Za-z_][A-Za-z0-9_.]*)(\[\d+\])?:")


class SpecError(ValueError):
    """A sweep spec, or one of its cases, is invalid; the message names the key or case."""


# ----------------------------------------------------------------------------
# Dotted keys and the raw mapping


def set_dotted(mapping: dict[str, Any], key: str, value: Any, where: str) -> None:
    """:func:`drake_fxt.config.set_key`, its error a :class:`SpecError` naming ``where``."""
    try:
        set_key(mapping, key, value, where)
    except ConfigError as e:
        raise SpecError(str(e)) from None


def _resolve_path(value: Any, folder: Path) -> Any:
    """A relative, non-``package://`` path string made absolute against ``folder``."""
    if not isinstance(value, str) or not value or value.startswith("package://"):
        return value
    p = Path(value).expanduser()
    return value if p.is_absolute() else str((folder / p).resolve())


def absolute_model_paths(mapping: dict[str, Any], folder: Path) -> None:
    """Make ``scenario.model.file`` and the ``package_map`` folders absolute, in place.

    A config's model paths are relative to the config file's folder; a case's
    config is validated from text that has no folder, so the base config's
    paths are made absolute against its folder and the spec's against the
    spec's folder.  A ``package_map`` value that is no existing folder there
    (the name of an installed distribution) is left as it is.
    """
    model = mapping.get("scenario", {}).get("model") if isinstance(
        mapping.get("scenario"), dict) else None
    if not isinstance(model, dict):
        return
    if "file" in model:
        model["file"] = _resolve_path(model["file"], folder)
    pmap = model.get("package_map")
    if isinstance(pmap, dict):
        for name, val in pmap.items():
            if isinstance(val, str) and (folder / Path(val).expanduser()).is_dir():
                pmap[name] = _resolve_path(val, folder)


# ----------------------------------------------------------------------------
# Canonical form and ids


def _model_file_path(model: dict[str, Any]) -> Path:
    """The file ``scenario.model.file`` names, found as the model loader finds it.

    A path; a ``package://`` URI of ``drake_fxt`` (the shipped models) or of a
    ``package_map`` entry, which is a folder or the name of an installed Python
    distribution (its ``share/<package>`` folder, as the loader's rule says).
    """
    file = model["file"]
    if not file.startswith("package://"):
        return Path(file).expanduser()
    package, _, rest = file[len("package://"):].partition("/")
    value = {PACKAGE: str(MODELS_DIR), **(model.get("package_map") or {})}.get(package)
    root = None
    if value is not None and Path(value).expanduser().is_dir():
        root = Path(value).expanduser()
    elif value is not None:
        try:
            folders = _distribution_share(value, package)[0]
        except Exception:  # noqa: BLE001 - not a distribution either: the error below
            folders = []
        if len(folders) == 1:
            root = folders[0]
    if root is not None:
        path = (root / rest).resolve()
        if not path.is_relative_to(root.resolve()):
            raise SpecError(f"{MODEL_FILE_KEY}: {quote(file)} leads out of package "
                            f"'{package}' (its folder {root.resolve()}); a package:// path "
                            "must stay inside its package")
        return path
    raise SpecError(f"{MODEL_FILE_KEY}: cannot find the folder of package {quote(package)} "
                    f"to hash {file}; give the file as a path or map the package to a "
                    f"folder or an installed distribution in {PACKAGE_MAP_KEY}")


def _model_sha256(model: dict[str, Any]) -> str:
    """SHA-256 of the bytes of the file ``scenario.model.file`` names."""
    path = _model_file_path(model)
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as e:
        raise SpecError(f"{MODEL_FILE_KEY}: cannot read the model file {str(path)!r}: "
                        f"{e.strerror}") from None


def canonical_json(mapping: dict[str, Any]) -> str:
    """The canonical text of a config mapping, from which ``case_id`` is hashed.

    Sorted keys, no whitespace, every number (int or float, not bool) as a
    float, and the value of ``scenario.model.file``, if present, replaced by
    ``{"sha256": <hash of the file's bytes>}``, so the id depends on the model's
    content and not on where the file is.
    """
    def walk(obj: Any, path: str) -> Any:
        if isinstance(obj, dict):
            out = {}
            for k, v in obj.items():
                p = f"{path}.{k}" if path else str(k)
                if p == MODEL_FILE_KEY and isinstance(v, str):
                    out[str(k)] = {"sha256": _model_sha256(obj)}
                else:
                    out[str(k)] = walk(v, p)
            return out
        if isinstance(obj, (list, tuple)):
            return [walk(v, path) for v in obj]
        if isinstance(obj, (bool, np.bool_)):
            return bool(obj)
        if isinstance(obj, (int, float, np.integer, np.floating)):
            return float(obj)
        return obj
    return json.dumps(walk(mapping, ""), sort_keys=True, separators=(",", ":"),
                      allow_nan=False, ensure_ascii=False)


def sha256_hex(text: str) -> str:
    """The hex SHA-256 of a text's UTF-8 bytes."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def case_id(config_text: str) -> str:
    """The id of a case: SHA-256 of :func:`canonical_json` of its complete config (YAML text)."""
    return sha256_hex(canonical_json(yaml.load(config_text, Loader=SAFE_LOADER)))


# ----------------------------------------------------------------------------
# The spec


@dc.dataclass(frozen=True)
class Distribution:
    """One entry of ``random.params``: ``kind`` (uniform, normal, choice) and its ``args``."""

    key: str
    kind: str
    args: tuple

    @property
    def is_vector(self) -> bool:
        """Whether a draw is a list (one value per joint)."""
        return self.kind != "choice" and isinstance(self.args[0], list)

    def sample(self, rng: np.random.Generator) -> Any:
        """One value drawn from ``rng`` (a float, a list of floats, or a choice's value)."""
        if self.kind == "choice":
            return copy.deepcopy(self.args[int(rng.integers(len(self.args)))])
        a, b = (np.asarray(x, float) for x in self.args)
        x = rng.uniform(a, b) if self.kind == "uniform" else rng.normal(a, b)
        return [float(v) for v in x] if self.is_vector else float(x)

    def values(self) -> list[Any]:
        """The values a ``choice`` can take (empty for the others)."""
        return list(self.args) if self.kind == "choice" else []


@dc.dataclass(frozen=True)
class RandomSpec:
    """``random``: ``count`` draws from ``default_rng(seed)`` of ``params`` (in order)."""

    count: int
    seed: int
    params: dict[str, Distribution]


@dc.dataclass
class SweepSpec:
    """A parsed and checked spec file; :func:`build_cases` turns it into cases.

    ``base_mapping`` is the base config's mapping with ``overrides`` applied
    (model paths absolute); ``text`` is the spec file's text.
    """

    path: Path
    text: str
    base: str
    base_path: Path
    base_mapping: dict[str, Any]
    overrides: dict[str, Any]
    grid: dict[str, list[Any]]
    random: RandomSpec | None
    save: str

    @property
    def name(self) -> str:
        """The spec's name: its file's stem."""
        return self.path.stem

    @property
    def num_cases(self) -> int:
        """How many cases the spec has: draws times grid points."""
        return case_count(self.grid, self.random)

    @property
    def swept_keys(self) -> list[str]:
        """The dotted keys that vary between cases: the grid's, then the random params'."""
        return [*self.grid, *(self.random.params if self.random else {})]

    def categorical_keys(self) -> list[str]:
        """Swept keys whose values are not numbers (strings, booleans): plotted as colours."""
        out = []
        for key in self.swept_keys:
            vals = (self.grid[key] if key in self.grid else self.random.params[key].values())
            if any(isinstance(v, (str, bool)) for v in vals):
                out.append(key)
        return out

    def identity(self) -> str:
        """What makes two specs the same sweep: everything but ``random.count`` and ``save``.

        The SHA-256 of :func:`canonical_json` of the base mapping (with the
        overrides), the grid and the random seed and params, in their order.
        A spec with a raised ``count`` has the same identity: it extends the sweep.
        """
        rnd = None if self.random is None else {
            "seed": self.random.seed,
            "params": [[k, {d.kind: list(d.args)}] for k, d in self.random.params.items()]}
        return sha256_hex(canonical_json({"base": self.base_mapping,
                                          "grid": [[k, v] for k, v in self.grid.items()],
                                          "random": rnd}))


def case_count(grid: dict[str, list[Any]], random: RandomSpec | None) -> int:
    """The number of cases of a grid and a random block: draws times grid points."""
    return (random.count if random else 1) * math.prod(len(v) for v in grid.values())


def check_case_count(grid: dict[str, list[Any]], random: RandomSpec | None) -> None:
    """Raise a :class:`SpecError` naming :func:`case_count` if it exceeds :data:`MAX_CASES`."""
    n = case_count(grid, random)
    if n > MAX_CASES:
        sizes = " x ".join([*(f"{len(v)} {k}" for k, v in grid.items()),
                            *([f"random.count {random.count}"] if random else [])])
        raise SpecError(f"the spec has {n} cases ({sizes}); a sweep may have at most "
                        f"{MAX_CASES}: lower random.count or shorten the grid lists")


def check_list_lengths(obj: Any, where: str = "") -> None:
    """Refuse any list in the parsed spec ``obj`` longer than :data:`MAX_LIST`.

    Each distinct list or mapping is visited once (YAML aliases share them),
    so the walk is as long as the spec's text, whatever the aliases expand to.
    """
    seen: set[int] = set()
    todo = [(obj, where)]
    while todo:
        node, path = todo.pop()
        if not isinstance(node, (list, dict)) or id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, list):
            if len(node) > MAX_LIST:
                raise SpecError(f"{path or 'the spec'}: a list of {len(node)} entries; a sweep "
                                f"spec's lists hold at most {MAX_LIST}")
            todo += [(v, f"{path}[{i}]") for i, v in enumerate(node)]
        else:
            todo += [(v, f"{path}.{k}" if path else str(k)) for k, v in node.items()]


def shipped_config_names() -> list[str]:
    """The names of the shipped configs (``drake_fxt/configs/<name>.yaml``)."""
    return sorted(p.stem for p in paper_config_path().parent.glob("*.yaml"))


def resolve_base(base: str, spec_dir: Path) -> Path:
    """The config file that ``base`` names: a shipped config, else a file relative to the spec.

    A plain name (letters, digits, ``_``, ``-``) that is a shipped config
    means ``drake_fxt/configs/<name>.yaml``; anything else is a path relative
    to the spec's folder (``~`` expanded).
    """
    if re.fullmatch(r"[A-Za-z0-9_-]+", base):
        shipped = paper_config_path().parent / f"{base}.yaml"
        if shipped.is_file():
            return shipped
    path = Path(spec_dir) / Path(base).expanduser()
    if not path.exists():  # a folder or a FIFO is named as such when it is read
        raise SpecError(f"base: {quote(base)} is neither a shipped config "
                        f"({', '.join(shipped_config_names())}) nor a config file "
                        f"(there is no file {str(path)!r})")
    return path


def _dotted_keys(obj: Any, where: str) -> dict[str, Any]:
    if obj is None:
        return {}
    if not isinstance(obj, dict):
        raise SpecError(f"{where}: expected a mapping of dotted config keys, got {quote(obj)}")
    for key in obj:
        if not isinstance(key, str) or not _DOTTED.fullmatch(key):
            raise SpecError(f"{where}: {quote(key)} is not a dotted config key such as "
                            f"scenario.u_max (per-joint entries are set as whole lists)")
    return dict(obj)


def _numbers(x: Any, where: str) -> float | list[float]:
    """A finite number or a non-empty list of finite numbers."""
    def num(v: Any, w: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise SpecError(f"{w}: expected a finite number, got {quote(v)}")
        return float(v)
    if isinstance(x, list):
        if not x:
            raise SpecError(f"{where}: expected a number or a non-empty list of numbers, got []")
        return [num(v, f"{where}[{i}]") for i, v in enumerate(x)]
    return num(x, where)


def _distribution(key: str, entry: Any) -> Distribution:
    where = f"random.params.{key}"
    if not isinstance(entry, dict) or len(entry) != 1 or next(iter(entry)) not in DISTRIBUTIONS:
        raise SpecError(f"{where}: expected one of {{uniform: [low, high]}}, "
                        f"{{normal: [mean, sd]}}, {{choice: [value, ...]}}; got {quote(entry)}")
    kind, args = next(iter(entry.items()))
    where = f"{where}.{kind}"
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise SpecError(f"{where}: expected a non-empty list of values, got {quote(args)}")
        return Distribution(key, kind, tuple(args))
    names = ("low", "high") if kind == "uniform" else ("mean", "sd")
    if not isinstance(args, list) or len(args) != 2:
        raise SpecError(f"{where}: expected [{', '.join(names)}], got {quote(args)}")
    a, b = (_numbers(x, f"{where}[{i}]") for i, x in enumerate(args))
    if isinstance(a, list) != isinstance(b, list) or (
            isinstance(a, list) and len(a) != len(b)):
        raise SpecError(f"{where}: {names[0]} and {names[1]} must both be numbers or lists of "
                        f"the same length (one per joint), got {quote(args)}")
    lo, hi = np.atleast_1d(a), np.atleast_1d(b)
    if kind == "uniform" and np.any(lo > hi):
        raise SpecError(f"{where}: low must not exceed high, got {quote(args)}")
    if kind == "normal" and np.any(hi < 0):
        raise SpecError(f"{where}: sd must be >= 0, got {quote(args)}")
    return Distribution(key, kind, (a, b))


def _integer(x: Any, where: str, minimum: int) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or x < minimum:
        raise SpecError(f"{where}: expected an integer >= {minimum}, got {quote(x)}")
    return x


def _check_disjoint(sections: dict[str, Iterable[str]]) -> None:
    """No key may be set twice, or be a prefix of another, across the spec's sections.

    Keys are compared in their current form (:func:`normalize_key`), so
    ``controller.kN`` and ``controller.paper.kN`` are one key.
    """
    seen: dict[str, tuple[str, str]] = {}  # current form -> (section, the key as written)
    for section, keys in sections.items():
        for key in keys:
            new = normalize_key(key)
            for other, (where, written) in seen.items():
                if new == other or new.startswith(other + ".") or other.startswith(new + "."):
                    raise SpecError(f"{section}.{key}: also set by {where}.{written}; set each "
                                    f"config key in one place only")
            seen[new] = (section, key)


def _check_keys(raw: Any, keys: tuple[str, ...], *, not_mapping: str, where: str,
                known: str) -> None:
    """Check that ``raw`` is a mapping whose keys are all among ``keys``.

    Parameters
    ----------
    raw : Any
        A section of the spec as YAML parsed it.
    keys : tuple of str
        The keys the section may have.
    not_mapping : str
        The message if ``raw`` is not a mapping, up to ``repr(raw)``, which
        follows it.
    where : str
        The dotted path that prefixes an unknown key in its message (``""``
        for the spec's top level, ``"random."``).
    known : str
        What introduces the list of ``keys`` in that message, e.g.
        ``"valid keys are"``.

    Raises
    ------
    SpecError
        If ``raw`` is not a mapping, or for its first key not in ``keys``.
    """
    if not isinstance(raw, dict):
        raise SpecError(f"{not_mapping}{quote(raw)}")
    for key in raw:
        if key not in keys:
            raise SpecError(f"{where}{key}: unknown key; {known} {', '.join(keys)}")


def parse_spec(text: str, path: Path) -> SweepSpec:
    """Parse and check a spec given as text; ``path`` names it and anchors relative files.

    Raises
    ------
    SpecError
        An unknown or missing key, a bad value, or a base config that cannot be read.
    """
    path = Path(path)
    try:
        raw = load_yaml(text)
    except yaml.YAMLError as e:
        raise SpecError(f"sweep spec {str(path)!r} is not valid YAML: {e}") from None
    check_list_lengths(raw)
    _check_keys(raw, SPEC_KEYS,
                not_mapping=f"sweep spec {str(path)!r}: expected a mapping with the keys "
                            f"{', '.join(SPEC_KEYS)}; got ",
                where="", known="a sweep spec has the keys")
    base = raw.get("base")
    if not isinstance(base, str) or not base:
        raise SpecError(f"base: expected a shipped config name "
                        f"({', '.join(shipped_config_names())}) or a config file relative to "
                        f"the spec, got {quote(base)}")
    overrides = _dotted_keys(raw.get("overrides"), "overrides")
    grid = _dotted_keys(raw.get("grid"), "grid")
    for key, vals in grid.items():
        if not isinstance(vals, list) or not vals:
            raise SpecError(f"grid.{key}: expected a non-empty list of values, got {quote(vals)}")
    rnd = raw.get("random")
    random_spec = None
    if rnd is not None:
        _check_keys(rnd, RANDOM_KEYS,
                    not_mapping=f"random: expected a mapping with {', '.join(RANDOM_KEYS)}, got ",
                    where="random.", known="valid keys are")
        for key in RANDOM_KEYS:
            if key not in rnd:
                raise SpecError(f"random.{key}: missing; random needs {', '.join(RANDOM_KEYS)}")
        params = _dotted_keys(rnd["params"], "random.params")
        if not params:
            raise SpecError("random.params: expected at least one parameter to draw")
        random_spec = RandomSpec(count=_integer(rnd["count"], "random.count", 1),
                                 seed=_integer(rnd["seed"], "random.seed", 0),
                                 params={k: _distribution(k, v) for k, v in params.items()})
    check_case_count(grid, random_spec)
    save = raw.get("save", "metrics")
    if save not in SAVE:
        raise SpecError(f"save: must be one of {', '.join(SAVE)}, got {quote(save)}")
    _check_disjoint({"overrides": overrides, "grid": grid,
                     "random.params": random_spec.params if random_spec else {}})
    base_path = resolve_base(base, path.parent)
    try:
        base_mapping = load_yaml(read_text_file(base_path, f"the config {str(base_path)!r}")
                                 ) or {}
    except UnreadableTextError as e:
        raise SpecError(f"base: {e}") from None
    except yaml.YAMLError as e:
        raise SpecError(f"base: cannot read the config {str(base_path)!r}: {e}") from None
    if not isinstance(base_mapping, dict):
        raise SpecError(f"base: the config {str(base_path)!r} is not a mapping")
    try:
        normalize_mapping(base_mapping)
    except ConfigError as e:
        raise SpecError(f"base: the config {str(base_path)!r}: {e}") from None
    absolute_model_paths(base_mapping, base_path.parent)
    spec_dir = path.parent.resolve()
    for key, val in overrides.items():
        set_dotted(base_mapping, key, _spec_value(key, val, spec_dir), f"overrides.{key}")
    grid = {k: [_spec_value(k, v, spec_dir) for v in vals] for k, vals in grid.items()}
    if random_spec is not None and MODEL_FILE_KEY in random_spec.params:
        d = random_spec.params[MODEL_FILE_KEY]
        random_spec.params[MODEL_FILE_KEY] = dc.replace(
            d, args=tuple(_spec_value(MODEL_FILE_KEY, v, spec_dir) for v in d.args))
    return SweepSpec(path=path, text=text, base=base, base_path=base_path,
                     base_mapping=base_mapping, overrides=overrides, grid=grid,
                     random=random_spec, save=save)


def _spec_value(key: str, value: Any, spec_dir: Path) -> Any:
    """A value of the spec, with a model file path made absolute against the spec's folder."""
    return _resolve_path(value, spec_dir) if key == MODEL_FILE_KEY else value


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a spec file (:func:`parse_spec`)."""
    path = Path(path)
    try:
        text = read_text_file(path, f"the sweep spec {str(path)!r}")
    except UnreadableTextError as e:
        raise SpecError(str(e)) from None
    return parse_spec(text, path)


# ----------------------------------------------------------------------------
# Cases


@dc.dataclass
class Case:
    """One case: its index in the spec's order, its swept values and its complete config.

    ``values`` maps each swept key to the case's value; ``config_text`` is the
    complete config as YAML (what the task carries and ``config.yaml`` holds).
    """

    index: int
    values: dict[str, Any]
    config: Config
    config_text: str
    case_id: str


def field_of(message: str) -> str | None:
    """The dotted config field a :class:`~drake_fxt.config.ConfigError` message starts with."""
    m = _FIELD.match(message)
    return m.group(1) if m else None


def _describe(values: dict[str, Any]) -> str:
    def fmt(v: Any) -> str:
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return f"{v:.6g}" if isinstance(v, float) else str(v)
    return ", ".join(f"{k}={fmt(v)}" for k, v in values.items())


def _grid_points(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(grid[k] for k in keys))]


def _make_config(spec: SweepSpec, values: dict[str, Any]) -> tuple[Config, str]:
    """The validated config of a case (raises ConfigError naming the field) and its YAML text."""
    mapping = copy.deepcopy(spec.base_mapping)
    for key, val in values.items():
        set_dotted(mapping, key, val, key)
    text = yaml.dump(mapping, Dumper=SAFE_DUMPER, sort_keys=False)
    cfg = config_from_yaml_text(text, source="the case")
    return cfg, dump_config(cfg)


def draws(spec: SweepSpec) -> list[dict[str, Any]]:
    """The random draws of ``spec`` (one empty draw if it has no ``random``).

    See :func:`build_cases`, which validates them; this gives only the values.
    """
    return [d for d, _ in _draw_cases(spec)]


def _draw_cases(spec: SweepSpec) -> Iterable[tuple[dict[str, Any], list[tuple[Config, str]]]]:
    """Each draw's values and the validated configs of its grid points.

    A ``normal`` parameter whose value makes a case of the draw invalid in its
    own field is drawn again (consuming the generator, so the sequence is
    still a function of the seed alone); any other invalid case raises.
    """
    points = _grid_points(spec.grid)
    if spec.random is None:
        yield {}, [_checked(spec, i, p) for i, p in enumerate(points)]
        return
    rng = np.random.default_rng(spec.random.seed)
    params = spec.random.params
    for k in range(spec.random.count):
        draw = {key: dist.sample(rng) for key, dist in params.items()}
        for redraw in range(MAX_REDRAWS + 1):
            configs, error = [], None
            for g, point in enumerate(points):
                try:
                    configs.append(_make_config(spec, {**point, **draw}))
                except ConfigError as e:
                    error = (k * len(points) + g, {**point, **draw}, e)
                    break
            if error is None:
                break
            index, values, e = error
            field = field_of(str(e))
            owner = next((key for key, d in params.items() if d.kind == "normal"
                          and field is not None and (field == (new := normalize_key(key))
                                                     or field.startswith(new + "."))), None)
            if owner is None:
                raise SpecError(f"case {index} ({_describe(values)}): {e}") from None
            if redraw == MAX_REDRAWS:
                raise SpecError(
                    f"random.params.{owner}: normal {list(params[owner].args)} gave no valid "
                    f"value in {MAX_REDRAWS + 1} tries for draw {k} (case {index}); the last "
                    f"one: {e}. Move the mean inside the valid range or narrow the sd"
                ) from None
            draw[owner] = params[owner].sample(rng)
        yield draw, configs


def _checked(spec: SweepSpec, index: int, values: dict[str, Any]) -> tuple[Config, str]:
    try:
        return _make_config(spec, values)
    except ConfigError as e:
        raise SpecError(f"case {index}" + (f" ({_describe(values)})" if values else "")
                        + f": {e}") from None


def build_cases(spec: SweepSpec, on_case: Callable[[Case], None] | None = None) -> list[Case]:
    """Every case of ``spec``, validated, in order: draw by draw, each with every grid point.

    ``on_case`` is called with each case as it is built (for a progress bar).

    Raises
    ------
    SpecError
        A case is invalid (the message names its index, its swept values and the
        config field), a ``normal`` parameter found no valid value, or two cases
        are identical.
    """
    cases: list[Case] = []
    seen: dict[str, int] = {}
    points = _grid_points(spec.grid)
    for draw, configs in _draw_cases(spec):
        for point, (cfg, text) in zip(points, configs, strict=True):
            index = len(cases)
            values = {**point, **draw}
            cid = case_id(text)
            if cid in seen:
                raise SpecError(f"cases {seen[cid]} and {index} are identical (the same complete "
                                f"config, case_id {cid[:12]}...): case {index} is "
                                f"{_describe(values)}; remove the duplicate value")
            seen[cid] = index
            case = Case(index=index, values=values, config=cfg, config_text=text,
                        case_id=cid)
            cases.append(case)
            if on_case is not None:
                on_case(case)
    return cases

"""Reading YAML text as plain data: safe types only, and each key of a mapping given once.

PyYAML's safe loader keeps the last of two equal keys in a mapping without a
word; :func:`load_yaml` refuses the second one with a :class:`DuplicateKeyError`
that names the key and both lines.  Parsing uses libyaml when PyYAML has it
(about three times faster); a text it refuses is parsed again by the pure-Python
parser, whose messages say more (``but found '}'``).  Keys brought in by a
YAML merge (``<<: *base``) may be overridden, as YAML intends.
"""

from __future__ import annotations

from typing import Any

import yaml

from .describe import quote

#: The safe YAML loader, with libyaml's parser when PyYAML has it (same constructor, faster).
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: The safe YAML dumper, libyaml's when PyYAML has it.
SAFE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
#: The tag of a YAML merge key, ``<<``.
_MERGE_TAG = "tag:yaml.org,2002:merge"


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A key given twice in one YAML mapping; ``problem_mark`` is the second one."""

    def __str__(self) -> str:
        mark = self.problem_mark
        return f"line {mark.line + 1}, column {mark.column + 1}: {self.problem}"


class _UniqueKeys:
    """Loader mixin: a key given twice in one mapping is a :class:`DuplicateKeyError`."""

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict:
        if isinstance(node, yaml.MappingNode):
            first: dict[Any, yaml.Node] = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG or not isinstance(key_node, yaml.ScalarNode):
                    continue  # merged keys may be overridden; a complex key fails later
                key = self.construct_object(key_node)  # cached: not constructed twice
                seen = first.setdefault(key, key_node)
                if seen is not key_node:
                    raise DuplicateKeyError(
                        None, None, f"duplicate key {quote(key)} (lines "
                        f"{seen.start_mark.line + 1} and {key_node.start_mark.line + 1}); "
                        f"give each key once", key_node.start_mark)
        return super().construct_mapping(node, deep=deep)  # type: ignore[misc]


class UniqueKeyLoader(_UniqueKeys, SAFE_LOADER):
    """PyYAML's safe loader (libyaml's parser when available), duplicate keys refused."""


class _PythonUniqueKeyLoader(_UniqueKeys, yaml.SafeLoader):
    """The pure-Python safe loader, duplicate keys refused: for its fuller messages."""


def load_yaml(text: str) -> Any:
    """The plain data of YAML ``text`` (safe types only; each key of a mapping given once).

    Parameters
    ----------
    text : str
        The YAML document.

    Returns
    -------
    Any
        Its data (None for an empty document).

    Raises
    ------
    yaml.YAMLError
        A syntax error (from the pure-Python parser, whose messages say
        more), or a :class:`DuplicateKeyError` naming the key and both lines.
    """
    try:
        return yaml.load(text, Loader=UniqueKeyLoader)
    except DuplicateKeyError:
        raise
    except yaml.YAMLError:
        yaml.load(text, Loader=_PythonUniqueKeyLoader)
        raise  # pragma: no cover - the two parsers disagree

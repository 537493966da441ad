"""Graphviz nodes and edges of the paper-style block diagram, for every controller's ``blocks``.

The node names ``trajectory``, ``plant`` and ``saturation`` are the closed
loop's; a controller draws its own nodes between them and names its last
one ``controller`` (its edge to ``saturation`` carries v).
"""

from __future__ import annotations

#: The forward path, drawn straight from left to right.
FORWARD = frozenset({("trajectory", "transform"), ("transform", "surface"),
                     ("surface", "controller"), ("controller", "saturation"),
                     ("saturation", "sum"), ("sum", "plant"), ("trajectory", "surface"),
                     ("trajectory", "pd"), ("pd", "controller")})


def node(name: str, label: str, **attrs: str) -> str:
    """One Graphviz node line."""
    extra = "".join(f", {k}={v}" for k, v in attrs.items())
    return f'  {name} [label="{label}"{extra}];'


def edge(a: str, b: str, label: str = "") -> str:
    """One Graphviz edge line (weighted where it is on the forward path)."""
    attrs = [f'label="{label}"'] if label else []
    if (a, b) in FORWARD:
        attrs.append("weight=10")
    return f"  {a} -> {b} [{', '.join(attrs)}];" if attrs else f"  {a} -> {b};"

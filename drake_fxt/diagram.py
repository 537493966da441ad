"""Export the closed-loop diagram with ``GetGraphvizString`` and Graphviz's ``dot``."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from pydrake.systems.framework import Diagram

from .io import write_bytes, write_text


class GraphvizMissingError(RuntimeError):
    """Graphviz's ``dot`` is not on PATH."""


def diagram_dot(diagram: Diagram, max_depth: int = 1) -> str:
    """The Graphviz source of ``diagram``."""
    return diagram.GetGraphvizString(max_depth=max_depth)


def dot_to_svg(dot_source: str) -> bytes:
    """Render Graphviz source to SVG with ``dot -Tsvg``."""
    exe = shutil.which("dot")
    if exe is None:
        raise GraphvizMissingError(
            "Graphviz's 'dot' is not on PATH; install it (Debian: apt-get install -y graphviz)")
    out = subprocess.run([exe, "-Tsvg"], input=dot_source.encode(), capture_output=True,
                         check=True, timeout=120)
    return out.stdout


def write_diagram(diagram: Diagram, svg_path: Path, dot_path: Path | None = None) -> list[Path]:
    """Write the SVG picture (and optionally the ``.dot`` source) atomically."""
    src = diagram_dot(diagram)
    written = []
    if dot_path is not None:
        written.append(write_text(dot_path, src))
    written.append(write_bytes(svg_path, dot_to_svg(src)))
    return written

"""The closed loop as pictures: the Drake diagram that ran, and the paper's block diagram.

:func:`write_diagram` exports the diagram that ran (``GetGraphvizString``),
which for the default ``fused`` implementation is a single box.
:func:`block_diagram_dot` draws the structure of the closed loop from a fixed
description, whatever the implementation: plant, saturation, controller,
auxiliary system, adaptive laws, disturbance and trajectory for the paper's
controller (without the parts an ablation switches off), and each baseline's
own structure.  Both are rendered by Graphviz's ``dot``.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from pydrake.systems.framework import Diagram

from .config import Config, choose_implementation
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


def controller_label(config: Config) -> str:
    """Which controller ``config`` runs, in words ('' for the paper's complete controller)."""
    c = config.controller
    if c.kind == "paper":
        off = [text for flag, text in (
            (c.ablation.auxiliary, "no auxiliary system (24)"),
            (c.ablation.prescribed_performance, "no prescribed performance (20)"),
            (c.ablation.adaptation, "no adaptation (42)-(43)"),
            (c.ablation.fixed_time_surface, "linear surface")) if not flag]
        return "paper, " + ", ".join(off) if off else ""
    if c.kind in ("computed_torque", "computed_torque_mismatched"):
        scale = getattr(c, c.kind).model_mass_scale
        return "computed torque" + ("" if scale == 1 else f", model masses x{scale:g}")
    return {"pd_gravity": "PD + gravity",
            "smc_boundary_layer": "sliding mode with a boundary layer",
            "rbf_smc": "adaptive RBF sliding mode (full weights)"}[c.kind]


def _node(name: str, label: str, **attrs: str) -> str:
    extra = "".join(f", {k}={v}" for k, v in attrs.items())
    return f'  {name} [label="{label}"{extra}];'


#: The forward path, drawn straight from left to right.
_FORWARD = {("trajectory", "transform"), ("transform", "surface"), ("surface", "controller"),
            ("controller", "saturation"), ("saturation", "sum"), ("sum", "plant"),
            ("trajectory", "surface"), ("trajectory", "pd"), ("pd", "controller")}


def _edge(a: str, b: str, label: str = "") -> str:
    attrs = [f'label="{label}"'] if label else []
    if (a, b) in _FORWARD:
        attrs.append("weight=10")
    return f"  {a} -> {b} [{', '.join(attrs)}];" if attrs else f"  {a} -> {b};"


def _paper_blocks(config: Config) -> list[str]:
    """Nodes and edges between the trajectory and the saturation, for the paper's controller."""
    ab = config.controller.ablation
    lines = [
        _node("transform", "prescribed performance\\nσ(t) (17), S₁ = T⁻¹(z₁/σ) (20)"
              if ab.prescribed_performance else
              "tracking error z₁ = q − q_d\\nS₁ = z₁ (transform (20) switched off)"),
        _node("surface", "sliding surface s (29)" if ab.fixed_time_surface
              else "linear sliding surface s (29),\\nexponents 1"),
        _node("controller", "fixed-time controller\\nv (41)"
              + ("" if ab.adaptation else "\\nwith θ̂ = τ̂_d = 0")
              + ("" if ab.auxiliary else "\\nand ħ = 0")),
        _edge("trajectory", "transform", "q_d, q̇_d"),
        _edge("plant", "transform", "q, q̇"),
        _edge("transform", "surface", "S₁, S₂"),
        _edge("surface", "controller", "s"),
        _edge("trajectory", "controller", "q̈_d"),
        _edge("controller", "saturation", "v"),
    ]
    if ab.auxiliary:
        lines += [_node("auxiliary", "auxiliary system\\nħ (24)"),
                  _edge("controller", "auxiliary", "v"), _edge("saturation", "auxiliary", "u"),
                  _edge("auxiliary", "surface", "ħ"), _edge("auxiliary", "controller", "ħ")]
    if ab.adaptation:
        lines += [_node("rbf", "RBF network\\nφ(Z) (14)"),
                  _node("adaptive", "adaptive laws\\nθ̂ (42), τ̂_d (43)"),
                  _edge("plant", "rbf", "Z = [q; q̇]"), _edge("rbf", "controller", "φᵀφ"),
                  _edge("rbf", "adaptive", "φᵀφ"), _edge("surface", "adaptive", "s"),
                  _edge("adaptive", "controller", "θ̂, τ̂_d")]
    return lines


def _baseline_blocks(config: Config) -> list[str]:
    """Nodes and edges between the trajectory and the saturation, for a baseline."""
    c = config.controller
    kind = c.kind
    if kind in ("computed_torque", "computed_torque_mismatched"):
        b = getattr(c, kind)
        return [_node("controller", "computed torque\\n(InverseDynamicsController)\\n"
                      f"kp, kd; model link masses x{b.model_mass_scale:g}"),
                _edge("trajectory", "controller", "q_d, q̇_d, q̈_d"),
                _edge("plant", "controller", "q, q̇"), _edge("controller", "saturation", "v")]
    if kind == "pd_gravity":
        return [_node("pd", "PD\\n(PidController, ki = 0)"),
                _node("gravity", "gravity compensation\\ng(q) of the nominal model"),
                _node("controller", "+", shape="circle"),
                _edge("trajectory", "pd", "q_d, q̇_d"), _edge("plant", "pd", "q, q̇"),
                _edge("plant", "gravity", "q"), _edge("pd", "controller"),
                _edge("gravity", "controller"), _edge("controller", "saturation", "v")]
    lam = ", ".join(f"{x:g}" for x in getattr(c, kind).Lambda)
    lines = [_node("surface", f"sliding variable\\ns = ė + Λe, Λ = [{lam}]"),
             _edge("trajectory", "surface", "q_d, q̇_d"), _edge("plant", "surface", "q, q̇"),
             _edge("surface", "controller", "s"), _edge("trajectory", "controller", "q̈_d"),
             _edge("controller", "saturation", "v")]
    if kind == "smc_boundary_layer":
        return lines + [_node("controller", "sliding mode with a boundary layer\\n"
                              "(Slotine-Li, nominal model)"),
                        _edge("plant", "controller", "q, q̇")]
    return lines + [_node("controller", "adaptive RBF sliding mode\\nv = Ŵᵀφ(Z) + K_v s"),
                    _node("rbf", "RBF network φ(Z),\\nfull weights Ŵ, adaptive law"),
                    _edge("plant", "rbf", "Z = [q; q̇]"), _edge("surface", "rbf", "s"),
                    _edge("rbf", "controller", "Ŵᵀφ")]


def block_diagram_dot(config: Config) -> str:
    """The Graphviz source of the closed loop's block diagram for ``config``.

    The same parts around every controller: the desired trajectory (Section
    4), the saturation (2), the disturbance tau_d = a sin t added to u, and
    the 2-link arm (1).  Between trajectory and saturation: the paper's
    controller (41) with its transform (20), surface (29), auxiliary system
    (24), RBF network (14) and adaptive laws (42)-(43), less what
    ``controller.ablation`` switches off, or the baseline's own blocks.  The
    node names are stable (``auxiliary``, ``adaptive``, ``surface``, ...).
    """
    c = config.controller
    label = controller_label(config) or "paper"
    chosen = choose_implementation(config)[0] if c.kind == "paper" else None
    if chosen is not None:
        impl = {"fused": "fused: the whole loop is one compiled system",
                "compiled": "compiled: one compiled controller system",
                "reference": "reference: one Drake system per block"}[chosen]
        label += f"; implementation {impl}"
    u_max = ", ".join(f"{x:g}" for x in config.u_max())
    arm_name = f"{config.n}-link arm (1): {config.arm.label}"
    arm = (f"{arm_name}\\nclosed form read off the MultibodyPlant" if chosen == "fused"
           else f"{arm_name}\\nMultibodyPlant")
    lines = [
        "digraph closed_loop {",
        "  rankdir=LR;",
        f'  label="closed loop: {label}"; labelloc=t; fontname=Helvetica; fontsize=12;',
        "  node [shape=box, style=rounded, fontname=Helvetica, fontsize=10];",
        "  edge [fontname=Helvetica, fontsize=9];",
        _node("trajectory", "desired trajectory\\nq_d(t) (Section 4)"),
        _node("saturation", f"saturation (2)\\nu = sat(v), u_max = [{u_max}] N m"),
        _node("disturbance", f"disturbance\\nτ_d = {config.scenario.disturbance_amplitude:g}"
              " sin t"),
        _node("sum", "+", shape="circle"),
        _node("plant", arm),
        _edge("saturation", "sum", "u"),
        _edge("disturbance", "sum", "τ_d"),
        _edge("sum", "plant", "u + τ_d"),
    ]
    lines += _paper_blocks(config) if c.kind == "paper" else _baseline_blocks(config)
    return "\n".join([*lines, "}"]) + "\n"


def write_block_diagram(config: Config, svg_path: Path) -> Path:
    """Write the SVG of :func:`block_diagram_dot` atomically."""
    return write_bytes(svg_path, dot_to_svg(block_diagram_dot(config)))

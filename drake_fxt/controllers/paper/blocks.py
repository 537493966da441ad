"""The paper controller's part of the block diagram: (14), (20), (24), (29), (41)-(43)."""

from __future__ import annotations

from ..dot import edge, node
from .params import PaperParams


def label(p: PaperParams) -> str:
    """Which variant runs, in words ('' for the complete controller, as the paper has it)."""
    ab = p.ablation
    off = [text for flag, text in (
        (ab.auxiliary, "no auxiliary system (24)"),
        (ab.prescribed_performance, "no prescribed performance (20)"),
        (ab.adaptation, "no adaptation (42)-(43)"),
        (ab.fixed_time_surface, "linear surface")) if not flag]
    return "paper, " + ", ".join(off) if off else ""


def blocks(p: PaperParams) -> tuple[str, list[str]]:
    """The label and the nodes and edges between the trajectory and the saturation."""
    ab = p.ablation
    lines = [
        node("transform", "prescribed performance\\nσ(t) (17), S₁ = T⁻¹(z₁/σ) (20)"
             if ab.prescribed_performance else
             "tracking error z₁ = q − q_d\\nS₁ = z₁ (transform (20) switched off)"),
        node("surface", "sliding surface s (29)" if ab.fixed_time_surface
             else "linear sliding surface s (29),\\nexponents 1"),
        node("controller", "fixed-time controller\\nv (41)"
             + ("" if ab.adaptation else "\\nwith θ̂ = τ̂_d = 0")
             + ("" if ab.auxiliary else "\\nand ħ = 0")),
        edge("trajectory", "transform", "q_d, q̇_d"),
        edge("plant", "transform", "q, q̇"),
        edge("transform", "surface", "S₁, S₂"),
        edge("surface", "controller", "s"),
        edge("trajectory", "controller", "q̈_d"),
        edge("controller", "saturation", "v"),
    ]
    if ab.auxiliary:
        lines += [node("auxiliary", "auxiliary system\\nħ (24)"),
                  edge("controller", "auxiliary", "v"), edge("saturation", "auxiliary", "u"),
                  edge("auxiliary", "surface", "ħ"), edge("auxiliary", "controller", "ħ")]
    if ab.adaptation:
        lines += [node("rbf", "RBF network\\nφ(Z) (14)"),
                  node("adaptive", "adaptive laws\\nθ̂ (42), τ̂_d (43)"),
                  edge("plant", "rbf", "Z = [q; q̇]"), edge("rbf", "controller", "φᵀφ"),
                  edge("rbf", "adaptive", "φᵀφ"), edge("surface", "adaptive", "s"),
                  edge("adaptive", "controller", "θ̂, τ̂_d")]
    return label(p), lines

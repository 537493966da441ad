"""The paper's closed loop with the 2-link arm in closed form, as one compiled system.

A closed loop, not a controller: ``implementation: auto`` picks it where it
applies (the arm of Section 4, the sinusoid of q_d).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...compiled import pack_plant
from ...systems.compiled import CompiledClosedLoop
from .law import control_params
from .params import PaperParams


def fused_loop(p: PaperParams, *, trajectory: Any, lumped: np.ndarray, gravity: float,
               disturbance_amplitude: float, u_max: np.ndarray
               ) -> tuple[CompiledClosedLoop, tuple[str, ...]]:
    """The loop (1), (2), (24), (29)-(43) as one system, and the named signals it has.

    ``lumped`` and ``gravity`` are the arm's p1..p5 and g of Section 4;
    its state is ``[q; qdot; hbar; theta_hat; tau_hat]``.
    """
    ab = p.ablation
    loop = CompiledClosedLoop(control_params(p), trajectory,
                              pack_plant(lumped, gravity, disturbance_amplitude, u_max),
                              auxiliary=ab.auxiliary, adaptation=ab.adaptation)
    names = ("plant_state", "desired_state", "commanded_torque", "applied_torque",
             "sliding_surface", *(("hbar",) if ab.auxiliary else ()),
             *(("theta_hat", "tau_hat") if ab.adaptation else ()))
    return loop, names

"""The same closed loop as one plain-NumPy right-hand side, without Drake.

It composes the math functions exactly as the diagram wires the systems, with
the paper's closed-form plant (Section 4) in place of the MultibodyPlant.  It
serves as an independent check of the diagram's wiring and as the SciPy
baseline of the benchmarks.  No equation is written here.

State layout: ``x = [q (n), qdot (n), hbar (n), theta_hat, tau_hat]``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .config import Config
from .math.adaptation import tau_hat_dot, theta_hat_dot
from .math.auxiliary import hbar_dot
from .math.control import controller_signals
from .math.disturbance import disturbance
from .math.plant_model import forward_dynamics
from .math.trajectory import sinusoidal_reference


def initial_state(cfg: Config) -> np.ndarray:
    """``x(0)``: q0, qdot0 from the scenario; hbar, theta_hat, tau_hat zero."""
    n = cfg.n
    return np.concatenate([cfg.scenario.q0, cfg.scenario.qdot0, np.zeros(n), [0.0, 0.0]])


def closed_loop_rhs(cfg: Config) -> Callable[[float, np.ndarray], np.ndarray]:
    """``f(t, x)`` of the closed loop (1), (2), (24), (41)-(43) for the 2-link arm."""
    P = cfg.controller.params()
    n = P.n
    u_max = cfg.u_max()
    a = cfg.scenario.disturbance_amplitude
    qd = cfg.scenario.q_desired
    ref_args = (qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency)

    def f(t: float, x: np.ndarray) -> np.ndarray:
        q, qdot, hbar = x[:n], x[n:2 * n], x[2 * n:3 * n]
        theta, tau = x[3 * n], x[3 * n + 1]
        ref = sinusoidal_reference(t, *ref_args)
        sg = controller_signals(t, q, qdot, *ref, hbar, theta, tau, P)
        u = np.clip(sg.v, -u_max, u_max)
        qddot = forward_dynamics(q, qdot, u + disturbance(t, a))
        return np.concatenate([
            qdot, qddot,
            hbar_dot(hbar, u, sg.v, P.H1, P.H2, P.M0, P.m1, P.n1, P.p1, P.q1, P.U, P.sign_width),
            [theta_hat_dot(theta, sg.s, sg.rbf_sq, P.kN, P.r1, P.r2, P.m3, P.n3, P.p3, P.q3),
             tau_hat_dot(tau, sg.s, P.kd, P.r3, P.r4, P.m3, P.n3, P.p3, P.q3)],
        ])

    return f

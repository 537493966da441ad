"""The same closed loop as one plain-NumPy right-hand side, without Drake.

It composes the math functions exactly as the diagram wires the systems
(:func:`closed_loop_xdot`, with any plant's forward dynamics); with the
paper's closed-form plant (Section 4) in place of the MultibodyPlant
(:func:`closed_loop_rhs`) it serves as an independent check of the diagram's
wiring and as the SciPy baseline of the benchmarks.  The verifier uses
:func:`closed_loop_xdot` with the model's MultibodyPlant
(:mod:`drake_fxt.verification.plant`).  No equation is written here.

State layout: ``x = [q (n), qdot (n), hbar (n), theta_hat, tau_hat]``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .config import Config
from .controllers import law_params
from .math.adaptation import tau_hat_dot, theta_hat_dot
from .math.auxiliary import hbar_dot
from .math.control import ControlParams, controller_signals
from .math.disturbance import disturbance
from .math.plant_model import forward_dynamics
from .math.trajectory import sinusoidal_reference


def initial_state(cfg: Config) -> np.ndarray:
    """``x(0)``: q0, qdot0 from the scenario; hbar, theta_hat, tau_hat zero."""
    n = cfg.n
    return np.concatenate([cfg.scenario.q0, cfg.scenario.qdot0, np.zeros(n), [0.0, 0.0]])


def closed_loop_xdot(t: float, x: np.ndarray, desired: tuple[np.ndarray, np.ndarray, np.ndarray],
                     P: ControlParams, u_max: np.ndarray, amplitude: float,
                     forward_dynamics: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
                     ) -> np.ndarray:
    """``x_dot`` of the closed loop (1), (2), (24), (41)-(43) at one instant.

    Parameters
    ----------
    t : float
        Time (s).
    x : numpy.ndarray
        ``[q, qdot, hbar, theta_hat, tau_hat]`` (3n + 2 values).
    desired : tuple of numpy.ndarray
        ``(q_d, q_d_dot, q_d_ddot)`` at ``t``.
    P : ControlParams
        The controller's constants.
    u_max : numpy.ndarray
        The saturation bound of (2), one value per joint (N m).
    amplitude : float
        ``a`` of the disturbance ``tau_d = a sin(t)`` (N m).
    forward_dynamics : callable
        ``(q, qdot, tau) -> qddot`` of the plant (1), ``tau`` = u + tau_d.

    Returns
    -------
    numpy.ndarray
        ``[qdot, qddot, hbar_dot, theta_hat_dot, tau_hat_dot]``.
    """
    n = P.n
    q, qdot, hbar = x[:n], x[n:2 * n], x[2 * n:3 * n]
    theta, tau = x[3 * n], x[3 * n + 1]
    sg = controller_signals(t, q, qdot, *desired, hbar, theta, tau, P)
    u = np.clip(sg.v, -u_max, u_max)
    qddot = forward_dynamics(q, qdot, u + disturbance(t, amplitude))
    return np.concatenate([
        qdot, qddot,
        hbar_dot(hbar, u, sg.v, P.H1, P.H2, P.M0, P.m1, P.n1, P.p1, P.q1, P.U, P.sign_width),
        [theta_hat_dot(theta, sg.s, sg.rbf_sq, P.kN, P.r1, P.r2, P.m3, P.n3, P.p3, P.q3),
         tau_hat_dot(tau, sg.s, P.kd, P.r3, P.r4, P.m3, P.n3, P.p3, P.q3)],
    ])


def closed_loop_rhs(cfg: Config) -> Callable[[float, np.ndarray], np.ndarray]:
    """``f(t, x)`` of the closed loop (1), (2), (24), (41)-(43) for the 2-link arm.

    The plant is the paper's closed form (:mod:`drake_fxt.math.plant_model`) and
    q_d the config's sinusoid, as in :func:`closed_loop_xdot`.
    """
    P = law_params(cfg.controller.kind, cfg.controller.params)
    u_max = cfg.u_max()
    a = cfg.scenario.disturbance_amplitude
    qd = cfg.scenario.q_desired
    if qd.uses_waypoints:
        raise ValueError("closed_loop_rhs: scenario.q_desired has waypoints; it computes "
                         "the sinusoid of Section 4 only")
    ref_args = (qd.offset, qd.cos_amplitude, qd.sin_amplitude, qd.frequency)

    def f(t: float, x: np.ndarray) -> np.ndarray:
        return closed_loop_xdot(t, x, sinusoidal_reference(t, *ref_args), P, u_max, a,
                                forward_dynamics)

    return f

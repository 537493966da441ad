"""The adaptive neural fixed-time control law, eq. (41), and the signal chain.

:func:`control_law` is eq. (41) alone.  :func:`controller_signals` composes
the chain (56) -> (20)-(23) -> (29)-(30) -> (14) -> (41) once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .envelope import performance_function, psi_terms, s2_error, transform_gain, transformed_error
from .rbf import rbf_sq_norm
from .surface import phi_derivative, sig, sign, sliding_surface

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ControlParams:
    """Design constants of Section 3 as NumPy arrays (diagonals for matrices).

    Symbols follow the paper: ``M0`` (3), ``H1, H2, m1, n1, p1, q1`` (24),
    ``Lambda1, Lambda2, m2, n2, p2, q2, mu`` (29)-(30), ``K1, K2, m3, n3, p3,
    q3, kN`` (41), ``kd, r1..r4`` (42)-(43), ``k1, k2`` (16),
    ``sigma0, sigma_inf, varpi`` (17), ``eta, rbf_centers`` (14), ``U`` (2).
    ``sign_width`` > 0 replaces sign(x) by tanh(x / sign_width).
    ``rbf_offset``, ``rbf_half_range`` (2n each) and ``rbf_factor_max`` (n) are
    the scaled form of the regressor (:func:`~drake_fxt.math.rbf.rbf_sq_norm`,
    ``controller.paper.rbf.form: scaled``); their defaults 0, 1, 1 are the paper's (14).
    ``prescribed_performance = False`` (an ablation) drops the transform (20):
    S1 = z1, h = 1 and Psi = Psi_dot = 0.
    """

    M0: Array
    H1: Array
    H2: Array
    Lambda1: Array
    Lambda2: Array
    K1: Array
    K2: Array
    k1: Array
    k2: Array
    sigma0: Array
    sigma_inf: Array
    varpi: Array
    eta: Array
    rbf_centers: Array
    m1: int
    n1: int
    p1: int
    q1: int
    m2: int
    n2: int
    p2: int
    q2: int
    m3: int
    n3: int
    p3: int
    q3: int
    mu: float
    kN: float
    kd: float
    r1: float
    r2: float
    r3: float
    r4: float
    U: float = 0.0
    sign_width: float = 0.0
    prescribed_performance: bool = True
    rbf_offset: Array | float = 0.0
    rbf_half_range: Array | float = 1.0
    rbf_factor_max: Array | float = 1.0

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.M0.size)

    @property
    def rbf_scaled(self) -> bool:
        """Whether the regressor is the scaled form (any input map or divisor not the paper's)."""
        return not (np.all(np.asarray(self.rbf_offset) == 0.0)
                    and np.all(np.asarray(self.rbf_half_range) == 1.0)
                    and np.all(np.asarray(self.rbf_factor_max) == 1.0))


def regressor_sq_norm(q: ArrayLike, qdot: ArrayLike, P: ControlParams) -> Array:
    """``phi_i(Z)^T phi_i(Z)`` of (41)-(42) per joint at ``Z = [q; qdot]``, in P's form.

    The paper's (14) by default, the scaled form when ``P`` carries its input
    map (:func:`drake_fxt.math.rbf.rbf_sq_norm`, docs/paper-notes.md).
    """
    return rbf_sq_norm(np.concatenate([np.asarray(q, float), np.asarray(qdot, float)]),
                       P.rbf_centers, P.eta, P.rbf_offset, P.rbf_half_range, P.rbf_factor_max)


def control_law(
    s: ArrayLike,
    S1: ArrayLike,
    S2: ArrayLike,
    h: ArrayLike,
    z1: ArrayLike,
    z2: ArrayLike,
    psi: ArrayLike,
    psi_dot: ArrayLike,
    qd_ddot: ArrayLike,
    hbar: ArrayLike,
    theta_hat: float,
    tau_hat: float,
    rbf_sq: ArrayLike,
    P: ControlParams,
) -> Array:
    """Commanded torque v of eq. (41).

    ``v = -K1 Sig^(m3/n3)(s) - K2 Sig^(p3/q3)(s) + M0 qd_ddot + M0 Psi_dot z1
    + M0 Psi z2 - (m2/n2) M0 H Lambda1 D^((m2-n2)/n2)(S1) S2
    - M0 Lambda2 phi_dot(S1) - M0 H1 Sig^(m1/n1)(hbar) - M0 H2 Sig^(p1/q1)(hbar)
    - U sign(hbar) - (kN/2) theta_hat s phi^T phi - tau_hat sign(s)``

    with ``phi_dot(S1) = phi'(S1) H S2`` from (23) and ``phi^T phi`` taken per
    joint (``rbf_sq``, one value per joint; the scaled form's ``phi_bar^T phi_bar``
    when ``controller.paper.rbf.form`` is scaled, :func:`regressor_sq_norm`).
    """
    s = np.asarray(s, float)
    S1 = np.asarray(S1, float)
    hS2 = np.asarray(h, float) * np.asarray(S2, float)
    M0 = P.M0
    return (
        -P.K1 * sig(s, P.m3 / P.n3)
        - P.K2 * sig(s, P.p3 / P.q3)
        + M0 * (np.asarray(qd_ddot, float) + np.asarray(psi_dot, float) * np.asarray(z1, float)
                + np.asarray(psi, float) * np.asarray(z2, float))
        - (P.m2 / P.n2) * M0 * P.Lambda1 * np.abs(S1) ** ((P.m2 - P.n2) / P.n2) * hS2
        - M0 * P.Lambda2 * phi_derivative(S1, P.p2, P.q2, P.mu) * hS2
        - M0 * P.H1 * sig(hbar, P.m1 / P.n1)
        - M0 * P.H2 * sig(hbar, P.p1 / P.q1)
        - P.U * sign(hbar, P.sign_width)
        - 0.5 * P.kN * theta_hat * s * np.asarray(rbf_sq, float)
        - tau_hat * sign(s, P.sign_width)
    )


@dataclass(frozen=True)
class ControllerSignals:
    """Every intermediate signal of one evaluation of the control chain."""

    sigma: Array
    z1: Array
    z2: Array
    S1: Array
    S2: Array
    h: Array
    s: Array
    rbf_sq: Array
    v: Array


def controller_signals(
    t: float,
    q: ArrayLike,
    qdot: ArrayLike,
    qd: ArrayLike,
    qd_dot: ArrayLike,
    qd_ddot: ArrayLike,
    hbar: ArrayLike,
    theta_hat: float,
    tau_hat: float,
    P: ControlParams,
) -> ControllerSignals:
    """Evaluate the chain (17) -> (20)-(23) -> (29) -> (14) -> (41) at one instant.

    Outside the envelope (16) ``S1`` and everything after it are NaN.
    """
    q = np.asarray(q, float)
    qdot = np.asarray(qdot, float)
    sigma, sigma_dot, sigma_ddot = performance_function(t, P.sigma0, P.sigma_inf, P.varpi)
    z1 = q - np.asarray(qd, float)
    z2 = qdot - np.asarray(qd_dot, float)
    if P.prescribed_performance:
        S1 = transformed_error(z1, sigma, P.k1, P.k2)
        h = transform_gain(z1, sigma, P.k1, P.k2)
        psi, psi_dot = psi_terms(sigma, sigma_dot, sigma_ddot)
    else:
        S1, h, psi, psi_dot = z1, np.ones_like(z1), np.zeros_like(z1), np.zeros_like(z1)
    S2 = s2_error(z1, z2, psi)
    s = sliding_surface(S1, S2, hbar, P.Lambda1, P.Lambda2, P.m2, P.n2, P.p2, P.q2, P.mu)
    rbf_sq = regressor_sq_norm(q, qdot, P)
    v = control_law(s, S1, S2, h, z1, z2, psi, psi_dot, qd_ddot, hbar, theta_hat, tau_hat,
                    rbf_sq, P)
    return ControllerSignals(sigma=sigma, z1=z1, z2=z2, S1=S1, S2=S2, h=h, s=s,
                             rbf_sq=rbf_sq, v=v)

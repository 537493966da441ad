"""Control laws of the baseline controllers, as plain NumPy functions.

Computed torque and PD plus gravity run as Drake's own InverseDynamicsController
and PidController; :func:`computed_torque` and :func:`pd_gravity` are their laws
written out, the references their systems are tested against.  The sliding mode
laws are used by the LeafSystems directly.  Sign convention: ``e = q - q_d``,
``s = e_dot + Lambda e``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plant_model import PAPER_P, coriolis_matrix, gravity_vector, mass_matrix

Array = NDArray[np.float64]


def scaled_parameters(mass_scale: float, p: ArrayLike = PAPER_P) -> Array:
    """The p-vector of Section 4 with every link mass (and inertia) scaled."""
    return float(mass_scale) * np.asarray(p, float)


def computed_torque(q, qdot, qd, qd_dot, qd_ddot, kp, kd, p: ArrayLike = PAPER_P) -> Array:
    """``M(q) (qdd_d - kd e_dot - kp e) + C(q, qdot) qdot + G(q)`` with the model ``p``."""
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    e, e_dot = q - np.asarray(qd, float), qdot - np.asarray(qd_dot, float)
    a = np.asarray(qd_ddot, float) - np.asarray(kd, float) * e_dot - np.asarray(kp, float) * e
    return mass_matrix(q, p) @ a + coriolis_matrix(q, qdot, p) @ qdot + gravity_vector(q, p)


def pd_gravity(q, qdot, qd, qd_dot, kp, kd, p: ArrayLike = PAPER_P) -> Array:
    """``-kp e - kd e_dot + G(q)`` with the model ``p``."""
    e = np.asarray(q, float) - np.asarray(qd, float)
    e_dot = np.asarray(qdot, float) - np.asarray(qd_dot, float)
    return -np.asarray(kp, float) * e - np.asarray(kd, float) * e_dot + gravity_vector(q, p)


def error_surface(q, qdot, qd, qd_dot, Lambda) -> Array:
    """``s = e_dot + Lambda e``, the classical sliding variable."""
    e = np.asarray(q, float) - np.asarray(qd, float)
    return np.asarray(qdot, float) - np.asarray(qd_dot, float) + np.asarray(Lambda, float) * e


def sat(x: ArrayLike) -> Array:
    """The saturation ``clip(x, -1, 1)`` of the boundary layer."""
    return np.clip(np.asarray(x, float), -1.0, 1.0)


def sliding_mode_boundary_layer(q, qdot, qd, qd_dot, qd_ddot, Lambda, K, KD, boundary_layer,
                                p: ArrayLike = PAPER_P) -> Array:
    """Slotine and Li's sliding controller with a boundary layer.

    ``q_r_dot = qd_dot - Lambda e``, ``q_r_ddot = qd_ddot - Lambda e_dot``,
    ``tau = M q_r_ddot + C q_r_dot + G - KD s - K sat(s / boundary_layer)``.
    """
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    L = np.asarray(Lambda, float)
    e, e_dot = q - np.asarray(qd, float), qdot - np.asarray(qd_dot, float)
    s = e_dot + L * e
    qr_dot = np.asarray(qd_dot, float) - L * e
    qr_ddot = np.asarray(qd_ddot, float) - L * e_dot
    return (mass_matrix(q, p) @ qr_ddot + coriolis_matrix(q, qdot, p) @ qr_dot
            + gravity_vector(q, p) - np.asarray(KD, float) * s
            - np.asarray(K, float) * sat(s / boundary_layer))


def rbf_smc_torque(s: ArrayLike, basis: list[Array], W: Array, Kv: ArrayLike) -> Array:
    """``tau_i = W_i^T phi_i(Z) - Kv_i s_i`` with joint i's basis ``basis[i]``."""
    s = np.asarray(s, float)
    return np.array([W[:, i] @ basis[i] for i in range(len(basis))]) - np.asarray(Kv, float) * s


def rbf_smc_weights_dot(s: ArrayLike, basis: list[Array], W: Array, Gamma: float,
                        kappa: float) -> Array:
    """``W_dot_i = -Gamma (phi_i s_i + kappa ||s|| W_i)`` (gradient law with e-modification)."""
    s = np.asarray(s, float)
    ns = float(np.linalg.norm(s))
    return np.column_stack([-Gamma * (basis[i] * s[i] + kappa * ns * W[:, i])
                            for i in range(len(basis))])

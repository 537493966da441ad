"""Control laws of the baseline controllers, as plain NumPy functions.

Computed torque, PD plus gravity and the sliding mode laws, for any number of
joints n.  The model-based laws take the arm's model as a :data:`Dynamics`
callable ``(q, qdot, w) -> (M(q), C(q, qdot) w, G(q))`` of eq. (1).  Sign
convention: ``e = q - q_d``, ``s = e_dot + Lambda e``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plant_model import PAPER_G, PAPER_P, coriolis_matrix, gravity_vector, mass_matrix

Array = NDArray[np.float64]

#: ``(q, qdot, w) -> (M(q), C(q, qdot) w, G(q))``, the terms of eq. (1).
Dynamics = Callable[[Array, Array, Array], tuple[Array, Array, Array]]

#: At most this many RBF features per joint for ``rbf_smc``: 5 centres for n = 3.
RBF_SMC_MAX_FEATURES = 5 ** 6


def closed_form_dynamics(p: ArrayLike = PAPER_P, g: float = PAPER_G) -> Dynamics:
    """The paper's 2-link arm (Section 4) with lumped parameters ``p`` as :data:`Dynamics`."""
    p = np.asarray(p, float)

    def dynamics(q: Array, qdot: Array, w: Array) -> tuple[Array, Array, Array]:
        return (mass_matrix(q, p), coriolis_matrix(q, qdot, p) @ np.asarray(w, float),
                gravity_vector(q, p, g))
    return dynamics


#: The nominal paper arm, the default model of the laws below.
PAPER_DYNAMICS = closed_form_dynamics()


def scaled_parameters(mass_scale: float, p: ArrayLike = PAPER_P) -> Array:
    """The p-vector of Section 4 with every link mass (and inertia) scaled."""
    return float(mass_scale) * np.asarray(p, float)


def computed_torque(q, qdot, qd, qd_dot, qd_ddot, kp, kd,
                    dynamics: Dynamics = PAPER_DYNAMICS) -> Array:
    """``M(q) (qdd_d - kd e_dot - kp e) + C(q, qdot) qdot + G(q)`` with the model ``dynamics``."""
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    e, e_dot = q - np.asarray(qd, float), qdot - np.asarray(qd_dot, float)
    a = np.asarray(qd_ddot, float) - np.asarray(kd, float) * e_dot - np.asarray(kp, float) * e
    M, Cqdot, G = dynamics(q, qdot, qdot)
    return M @ a + Cqdot + G


def pd_gravity(q, qdot, qd, qd_dot, kp, kd, dynamics: Dynamics = PAPER_DYNAMICS) -> Array:
    """``-kp e - kd e_dot + G(q)`` with the model ``dynamics``."""
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    e, e_dot = q - np.asarray(qd, float), qdot - np.asarray(qd_dot, float)
    G = dynamics(q, qdot, np.zeros_like(qdot))[2]
    return -np.asarray(kp, float) * e - np.asarray(kd, float) * e_dot + G


def error_surface(q, qdot, qd, qd_dot, Lambda) -> Array:
    """``s = e_dot + Lambda e``, the classical sliding variable."""
    e = np.asarray(q, float) - np.asarray(qd, float)
    return np.asarray(qdot, float) - np.asarray(qd_dot, float) + np.asarray(Lambda, float) * e


def sat(x: ArrayLike) -> Array:
    """The saturation ``clip(x, -1, 1)`` of the boundary layer."""
    return np.clip(np.asarray(x, float), -1.0, 1.0)


def sliding_mode_boundary_layer(q, qdot, qd, qd_dot, qd_ddot, Lambda, K, KD, boundary_layer,
                                dynamics: Dynamics = PAPER_DYNAMICS) -> Array:
    """Slotine and Li's sliding controller with a boundary layer, for n joints.

    With ``e = q - q_d`` and the reference velocity ``q_r_dot = qd_dot - Lambda e``
    (so that ``s = qdot - q_r_dot = e_dot + Lambda e``),

    ``tau = M(q) q_r_ddot + C(q, qdot) q_r_dot + G(q) - KD s - K sat(s / boundary_layer)``,

    ``q_r_ddot = qd_ddot - Lambda e_dot`` (Slotine and Li, *Applied Nonlinear
    Control*, 1991, Sections 7.4 and 9.3), with M, C q_r_dot and G of eq. (1)
    from the nominal model ``dynamics``.

    Parameters
    ----------
    q, qdot, qd, qd_dot, qd_ddot : array_like, shape (n,)
        The state and the desired trajectory.
    Lambda, K, KD : array_like, shape (n,)
        The surface slope, switching gain and damping gain, per joint.
    boundary_layer : float
        The boundary-layer width Phi > 0.
    dynamics : Dynamics
        The model's ``(q, qdot, w) -> (M, C(q, qdot) w, G)``; default: the
        paper's nominal 2-link arm.

    Returns
    -------
    ndarray, shape (n,)
        The commanded torque.
    """
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    L = np.asarray(Lambda, float)
    e, e_dot = q - np.asarray(qd, float), qdot - np.asarray(qd_dot, float)
    s = e_dot + L * e
    qr_dot = np.asarray(qd_dot, float) - L * e
    qr_ddot = np.asarray(qd_ddot, float) - L * e_dot
    M, C_qr_dot, G = dynamics(q, qdot, qr_dot)
    return (M @ qr_ddot + C_qr_dot + G - np.asarray(KD, float) * s
            - np.asarray(K, float) * sat(s / boundary_layer))


def rbf_smc_feature_count(n: int, num_centres: int) -> int:
    """The features per joint of ``rbf_smc``'s grid, ``num_centres ** (2 n)``, checked.

    The grid is the ``2n``-fold product of the 1-D centres over Z = [q; qdot],
    and every weight of every joint is a continuous state, so ``rbf_smc`` has
    ``n num_centres ** (2 n)`` states and each evaluation costs as many
    Gaussians.

    Raises
    ------
    ValueError
        More than :data:`RBF_SMC_MAX_FEATURES` features per joint (with the
        paper's 5 centres: n >= 4).
    """
    p = int(num_centres) ** (2 * int(n))
    if p > RBF_SMC_MAX_FEATURES:
        raise ValueError(
            f"controller.kind rbf_smc: its RBF grid over Z = [q; qdot] has "
            f"{num_centres}^(2*{n}) = {p} features per joint for n = {n} joints, i.e. "
            f"{n * p} adaptive weights, each a continuous state evaluated at every step; "
            f"at most {RBF_SMC_MAX_FEATURES} features per joint are supported (n <= 3 with "
            f"5 controller.rbf_smc.rbf_centers). Give fewer controller.rbf_smc.rbf_centers or "
            f"choose another controller.kind")
    return p


def rbf_smc_torque(s: ArrayLike, basis: list[Array], W: Array, Kv: ArrayLike) -> Array:
    """``tau_i = W_i^T phi_i(Z) - Kv_i s_i`` with joint i's basis ``basis[i]``."""
    s = np.asarray(s, float)
    # einsum, not W[:, i] @ basis[i]: a BLAS dot of 5^6 terms was ~7x slower with two
    # threads on a loaded 2-core machine (measured)
    return np.einsum("pi,ip->i", W, np.asarray(basis)) - np.asarray(Kv, float) * s


def rbf_smc_weights_dot(s: ArrayLike, basis: list[Array], W: Array, Gamma: float,
                        kappa: float) -> Array:
    """``W_dot_i = -Gamma (phi_i s_i + kappa ||s|| W_i)`` (gradient law with e-modification)."""
    s = np.asarray(s, float)
    ns = float(np.linalg.norm(s))
    return np.column_stack([-Gamma * (basis[i] * s[i] + kappa * ns * W[:, i])
                            for i in range(len(basis))])

"""The Lyapunov functions V1 (26), V2 (32), V3 (44) and their time derivatives.

Each is evaluated row by row (the last axis holds the joints), so one call
covers a whole trajectory or a set of sampled states.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .control import ControlParams

Array = NDArray[np.float64]


def v1_decrease(hbar: ArrayLike, hbar_dot: ArrayLike) -> tuple[Array, Array]:
    """``V1 = hbar^T hbar / 2`` (26) and ``V1_dot = hbar^T hbar_dot`` (27).

    Parameters
    ----------
    hbar, hbar_dot : array_like, shape (..., n)
        The auxiliary state of (24) and its derivative.

    Returns
    -------
    V, Vdot : ndarray, shape (...)
    """
    hbar, hbar_dot = np.asarray(hbar, float), np.asarray(hbar_dot, float)
    return 0.5 * np.sum(hbar * hbar, axis=-1), np.sum(hbar * hbar_dot, axis=-1)


def v2_decrease(S1: ArrayLike, S2: ArrayLike, h: ArrayLike, P: ControlParams
                ) -> tuple[Array, Array, Array]:
    """``V2`` (32), ``V2_dot = sum S1_i h_i S2_i`` (35) with (23), and the rhs of (37).

    The rhs is ``-alpha0 n^((n2-m2)/(2n2)) 2^a V2^a - beta0 2^b V2^b`` with
    ``a = (m2+n2)/(2n2)``, ``b = (p2+q2)/(2q2)`` and the instantaneous
    ``alpha0 = min_i h_i Lambda1_i``, ``beta0 = min_i h_i Lambda2_i`` of (36).

    Parameters
    ----------
    S1, S2, h : array_like, shape (..., n)
        The transformed error (20), the error S2 of (22) and the gain h of (21).
    P : ControlParams
        Supplies ``Lambda1``, ``Lambda2``, ``m2``, ``n2``, ``p2``, ``q2``.

    Returns
    -------
    V, Vdot, rhs : ndarray, shape (...)
    """
    S1, S2, h = (np.asarray(x, float) for x in (S1, S2, h))
    V = 0.5 * np.sum(S1 * S1, axis=-1)
    Vdot = np.sum(S1 * h * S2, axis=-1)
    a = (P.m2 + P.n2) / (2 * P.n2)
    b = (P.p2 + P.q2) / (2 * P.q2)
    alpha0 = np.min(h * P.Lambda1, axis=-1)
    beta0 = np.min(h * P.Lambda2, axis=-1)
    Vp = np.maximum(V, 0.0)
    rhs = -alpha0 * P.n ** (1 - a) * 2 ** a * Vp ** a - beta0 * 2 ** b * Vp ** b
    return V, Vdot, rhs


def v3_decrease(s: ArrayLike, s_dot: ArrayLike, theta_hat: ArrayLike,
                theta_hat_dot: ArrayLike, tau_hat: ArrayLike, tau_hat_dot: ArrayLike,
                theta_star: float, tau_star: float, M0: ArrayLike, kd: float
                ) -> tuple[Array, Array]:
    """``V3`` (44) and ``V3_dot`` (45) for given ideal constants theta*, tau_d*.

    ``V3 = s^T M0 s / 2 + theta_tilde^2 / 2 + tau_tilde^2 / (2 kd)`` and
    ``V3_dot = s^T M0 s_dot - theta_tilde theta_hat_dot - tau_tilde tau_hat_dot / kd``,
    with ``theta_tilde = theta* - theta_hat`` and ``tau_tilde = tau_d* - tau_hat``
    (so ``theta_tilde_dot = -theta_hat_dot``).

    Parameters
    ----------
    s, s_dot : array_like, shape (..., n)
        The sliding surface (29) and its derivative.
    theta_hat, theta_hat_dot, tau_hat, tau_hat_dot : array_like, shape (...)
        The adaptive estimates of (42)-(43) and their derivatives.
    theta_star, tau_star : float
        The ideal constants theta* (Remark 1) and tau_d* (a bound of ||tau_d||).
    M0 : array_like, shape (n,)
        The diagonal of the designed inertia M0 of (3).
    kd : float
        The adaptive gain of (43).

    Returns
    -------
    V, Vdot : ndarray, shape (...)
    """
    s, s_dot, M0 = np.asarray(s, float), np.asarray(s_dot, float), np.asarray(M0, float)
    th_t = theta_star - np.asarray(theta_hat, float)
    ta_t = tau_star - np.asarray(tau_hat, float)
    V = 0.5 * np.sum(s * M0 * s, axis=-1) + 0.5 * th_t ** 2 + ta_t ** 2 / (2 * kd)
    Vdot = (np.sum(s * M0 * s_dot, axis=-1) - th_t * np.asarray(theta_hat_dot, float)
            - ta_t * np.asarray(tau_hat_dot, float) / kd)
    return V, Vdot

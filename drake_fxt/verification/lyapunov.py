"""The Lyapunov functions V1 (26) and V2 (32), their derivatives and the right-hand side of (37).

Shared by the checks along a trajectory and on sampled states, so each formula
is written once.
"""

from __future__ import annotations

import numpy as np

from ..math.control import ControlParams


def v1_decrease(hbar: np.ndarray, hbar_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``V1 = hbar^T hbar / 2`` (26) and ``V1_dot = hbar^T hbar_dot`` (27), row by row."""
    return 0.5 * np.sum(hbar * hbar, axis=-1), np.sum(hbar * hbar_dot, axis=-1)


def v2_decrease(S1: np.ndarray, S2: np.ndarray, h: np.ndarray, P: ControlParams
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``V2`` (32), ``V2_dot = sum S1_i h_i S2_i`` (35) with (23), and the rhs of (37).

    The rhs is ``-alpha0 n^((n2-m2)/(2n2)) 2^a V2^a - beta0 2^b V2^b`` with
    ``a = (m2+n2)/(2n2)``, ``b = (p2+q2)/(2q2)`` and the instantaneous
    ``alpha0 = min_i h_i Lambda1_i``, ``beta0 = min_i h_i Lambda2_i`` of (36).
    """
    V = 0.5 * np.sum(S1 * S1, axis=-1)
    Vdot = np.sum(S1 * h * S2, axis=-1)
    a = (P.m2 + P.n2) / (2 * P.n2)
    b = (P.p2 + P.q2) / (2 * P.q2)
    alpha0 = np.min(h * P.Lambda1, axis=-1)
    beta0 = np.min(h * P.Lambda2, axis=-1)
    Vp = np.maximum(V, 0.0)
    rhs = -alpha0 * P.n ** (1 - a) * 2 ** a * Vp ** a - beta0 * 2 ** b * Vp ** b
    return V, Vdot, rhs

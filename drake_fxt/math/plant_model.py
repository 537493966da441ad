"""Closed-form dynamics of the paper's 2-link arm (Section 4, after Ge et al.).

Used to check the Drake plant built from the shipped model file, and as the
plant of plain-NumPy reference integrations.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

PAPER_P = (2.9, 0.76, 0.87, 3.04, 0.87)
PAPER_G = 9.8


def mass_matrix(q: ArrayLike, p: ArrayLike = PAPER_P) -> Array:
    """M(q) of Section 4."""
    c2 = np.cos(q[1])
    m12 = p[1] + p[2] * c2
    return np.array([[p[0] + p[1] + 2 * p[2] * c2, m12], [m12, p[1]]])


def coriolis_matrix(q: ArrayLike, qdot: ArrayLike, p: ArrayLike = PAPER_P) -> Array:
    """C(q, qdot) of Section 4."""
    s2 = np.sin(q[1])
    return p[2] * s2 * np.array([[-qdot[1], -(qdot[0] + qdot[1])], [qdot[0], 0.0]])


def gravity_vector(q: ArrayLike, p: ArrayLike = PAPER_P, g: float = PAPER_G) -> Array:
    """G(q) of Section 4, q1 measured from the horizontal."""
    c12 = np.cos(q[0] + q[1])
    return np.array([p[3] * g * np.cos(q[0]) + p[4] * g * c12, p[4] * g * c12])


def forward_dynamics(q: ArrayLike, qdot: ArrayLike, tau: ArrayLike,
                     p: ArrayLike = PAPER_P, g: float = PAPER_G) -> Array:
    """Qddot solving eq. (1): ``M qddot + C qdot + G = tau``."""
    rhs = np.asarray(tau, float) - coriolis_matrix(q, qdot, p) @ np.asarray(qdot, float) \
        - gravity_vector(q, p, g)
    return np.linalg.solve(mass_matrix(q, p), rhs)

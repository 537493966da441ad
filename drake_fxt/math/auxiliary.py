"""The fixed-time auxiliary anti-saturation system, eq. (24)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .surface import sig, sign

Array = NDArray[np.float64]


def hbar_dot(
    hbar: ArrayLike,
    u: ArrayLike,
    v: ArrayLike,
    H1: ArrayLike,
    H2: ArrayLike,
    M0: ArrayLike,
    m1: int,
    n1: int,
    p1: int,
    q1: int,
    U: float = 0.0,
    sign_width: float = 0.0,
) -> Array:
    """Time derivative of the auxiliary state, eq. (24).

    ``hbar_dot = -H1 Sig^(m1/n1)(hbar) - H2 Sig^(p1/q1)(hbar)
    - U M0^-1 sign(hbar) + M0^-1 (u - v)``, with diagonal ``H1``, ``H2`` and
    ``M0`` given by their diagonals.  ``u - v`` is the saturation defect
    ``Delta u`` of (2).
    """
    hbar = np.asarray(hbar, float)
    M0 = np.asarray(M0, float)
    return (
        -np.asarray(H1, float) * sig(hbar, m1 / n1)
        - np.asarray(H2, float) * sig(hbar, p1 / q1)
        - U * sign(hbar, sign_width) / M0
        + (np.asarray(u, float) - np.asarray(v, float)) / M0
    )

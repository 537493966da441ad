"""The adaptive laws for theta_hat and tau_hat, eqs. (42)-(43)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .surface import sig


def theta_hat_dot(
    theta_hat: float,
    s: ArrayLike,
    rbf_sq: ArrayLike,
    kN: float,
    r1: float,
    r2: float,
    m3: int,
    n3: int,
    p3: int,
    q3: int,
) -> float:
    """Adaptive law (42) for the estimate of theta* = ||W*||_F^2 / kN.

    ``theta_hat_dot = (kN/2) sum_i s_i^2 phi_i^T phi_i - r1 theta_hat^(m3/n3)
    - r2 theta_hat^(p3/q3)``.  With one width for every joint,
    ``sum_i s_i^2 phi_i^T phi_i = s^T s phi^T phi`` as printed; with a width per
    joint (Section 4) each joint uses its own ``phi_i^T phi_i``
    (docs/paper-notes.md).  Odd-integer powers are real powers, ``Sig``.
    """
    s = np.asarray(s, float)
    drive = 0.5 * kN * float(np.sum(s * s * np.asarray(rbf_sq, float)))
    return drive - r1 * float(sig(theta_hat, m3 / n3)) - r2 * float(sig(theta_hat, p3 / q3))


def tau_hat_dot(
    tau_hat: float,
    s: ArrayLike,
    kd: float,
    r3: float,
    r4: float,
    m3: int,
    n3: int,
    p3: int,
    q3: int,
) -> float:
    """Adaptive law (43) for the estimate of the disturbance bound tau_d*.

    ``tau_hat_dot = kd ||s|| - r3 tau_hat^(m3/n3) - r4 tau_hat^(p3/q3)``.
    """
    s = np.asarray(s, float)
    return (
        kd * float(np.sqrt(s @ s))
        - r3 * float(sig(tau_hat, m3 / n3))
        - r4 * float(sig(tau_hat, p3 / q3))
    )

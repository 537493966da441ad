"""Desired joint trajectory of Section 4 in a user-editable form.

``q_d(t) = offset + cos_amplitude cos(frequency t) + sin_amplitude sin(frequency t)``
per joint; the paper's case is ``offset = [0.6, 0.3]``,
``cos_amplitude = [0.5, 0]``, ``sin_amplitude = [0, 0.8]``, ``frequency = [1, 1]``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def sinusoidal_reference(
    t: float,
    offset: ArrayLike,
    cos_amplitude: ArrayLike,
    sin_amplitude: ArrayLike,
    frequency: ArrayLike,
) -> tuple[Array, Array, Array]:
    """``(q_d, q_d_dot, q_d_ddot)`` of the sinusoidal reference at time ``t``."""
    w = np.asarray(frequency, float)
    a = np.asarray(cos_amplitude, float)
    b = np.asarray(sin_amplitude, float)
    c, s = np.cos(w * t), np.sin(w * t)
    qd = np.asarray(offset, float) + a * c + b * s
    qd_dot = w * (-a * s + b * c)
    qd_ddot = -w * w * (a * c + b * s)
    return qd, qd_dot, qd_ddot

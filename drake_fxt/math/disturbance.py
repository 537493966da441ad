"""The external disturbance of Section 4: ``tau_d(t) = a sin(t)`` on every joint.

This function is the rule's one definition; :data:`FREQUENCY` and :data:`PHASE`
parametrise it for the systems that draw it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Angular frequency (rad/s) and phase (rad) of the disturbance of Section 4.
FREQUENCY = 1.0
PHASE = 0.0


def disturbance(t: ArrayLike, amplitude: float) -> NDArray[np.float64]:
    """``tau_d(t) = a sin(t)`` (N m) of Section 4, the same value on every joint.

    Parameters
    ----------
    t
        Time or times (s).
    amplitude
        ``a``, ``scenario.disturbance_amplitude`` (N m).

    Returns
    -------
    numpy.ndarray
        ``tau_d`` with the shape of ``t``; it adds to the applied torque u of
        every joint in (1).
    """
    return amplitude * np.sin(FREQUENCY * np.asarray(t, float) + PHASE)

"""The feasibility column of a sweep: whether u_max can hold the arm up along q_d(t).

Tracking q_d(t) needs at least the torque that holds the arm against gravity
there: at a point of the path where the simulated plant's gravity torque
``|G_i(q_d(t))|`` of eq. (1) exceeds the saturation bound ``u_max_i`` of (2),
no controller can follow the path, whatever its gains.  The margin
``u_max_i - max_t |G_i(q_d(t))|`` is therefore a necessary condition, known
before anything runs; a failure region of a sweep can be read against it.
It is a lower bound on what is needed, not a sufficient condition: the
inertial and Coriolis torques along the path, the disturbance and the
transient from q0 come on top.
"""

from __future__ import annotations

import dataclasses as dc
import functools
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..config import Config


@dc.dataclass(frozen=True)
class GravityMargin:
    """``u_max - max_t |G(q_d(t))|`` per joint (N m) and where the largest torque is.

    Attributes
    ----------
    per_joint : np.ndarray
        The margin of each joint; negative: u_max cannot even hold the arm there.
    minimum : float
        The smallest margin over the joints.
    peak_gravity : np.ndarray
        ``max_t |G_i(q_d(t))|`` of each joint (N m).
    peak_time : np.ndarray
        A time (s) at which each joint's peak is reached.
    """

    per_joint: np.ndarray
    minimum: float
    peak_gravity: np.ndarray
    peak_time: np.ndarray


@functools.cache
def _plant():
    """The simulated arm's plant, parsed once (each :func:`gravity_margin` makes a context)."""
    from ..plant.arm import make_arm_plant

    return make_arm_plant()


def sample_times(t_final: float, period: float) -> np.ndarray:
    """``0, period, 2 period, ...`` up to ``t_final``: the loggers' sample times."""
    k = int(np.floor(t_final / period * (1 + 1e-12)))
    return np.arange(k + 1) * period


def gravity_margin(config: Config) -> GravityMargin:
    """The margin between ``u_max`` and the simulated plant's gravity torque along q_d(t).

    The plant is the simulated one, ``scenario.plant_mismatch`` included (the
    link mass scales and the tip payload), not the model a controller
    assumes.  q_d(t) is sampled every ``output.log_period`` over
    ``[0, scenario.t_final]``; at each sample the gravity term G(q) of eq. (1)
    is Drake's ``CalcGravityGeneralizedForces`` (with its sign changed: the
    torque that holds the arm).

    Parameters
    ----------
    config : Config
        A validated configuration.

    Returns
    -------
    GravityMargin
        Per joint and the minimum over joints.  The paper's arm needs about
        38 N m at joint 1 along the paper's q_d, so ``u_max: 35`` has a margin
        of about -3 N m.
    """
    from ..math.trajectory import sinusoidal_reference
    from ..plant.arm import set_arm_parameters

    sc = config.scenario
    plant = _plant()
    ctx = plant.CreateDefaultContext()
    set_arm_parameters(plant, ctx, sc.plant_mismatch.link_mass_scale,
                       sc.plant_mismatch.payload_mass)
    t = sample_times(sc.t_final, config.output.log_period)
    qd = sinusoidal_reference(t[:, None], sc.q_desired.offset, sc.q_desired.cos_amplitude,
                              sc.q_desired.sin_amplitude, sc.q_desired.frequency)[0]
    gravity = np.empty_like(qd)
    for k, q in enumerate(qd):
        plant.SetPositions(ctx, q)
        gravity[k] = -plant.CalcGravityGeneralizedForces(ctx)
    peak_index = np.argmax(np.abs(gravity), axis=0)
    peak = np.abs(gravity[peak_index, np.arange(gravity.shape[1])])
    margin = config.u_max() - peak
    return GravityMargin(per_joint=margin, minimum=float(margin.min()), peak_gravity=peak,
                         peak_time=t[peak_index])

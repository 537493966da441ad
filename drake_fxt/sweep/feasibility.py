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
import json
from typing import TYPE_CHECKING

import numpy as np

from ..config import DesiredTrajectoryConfig
from ..math.trajectory import sinusoidal_reference
from ..plant.arm import simulated_arm
from ..plant.dynamics import ArmDynamics
from ..plant.model import ModelConfig
from ..trajectories import WaypointsConfig, waypoint_trajectory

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
    is that of the arm's :class:`~drake_fxt.plant.dynamics.ArmDynamics` (the
    torque that holds the arm).  The largest torques of a plant and a path
    are computed once per process (:func:`_gravity_key`), so cases that differ
    only in u_max, q0, the disturbance or the controller share them.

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
    peak, peak_time = _peak_gravity(_gravity_key(config))
    margin = config.u_max() - np.asarray(peak)
    return GravityMargin(per_joint=margin, minimum=float(margin.min()),
                         peak_gravity=np.array(peak), peak_time=np.array(peak_time))


def _gravity_key(config: Config) -> str:
    """What the gravity torque along q_d depends on, as JSON: the plant and the path.

    The simulated plant (``scenario.model`` and ``scenario.plant_mismatch``), the
    desired trajectory, ``t_final`` and ``log_period``.
    """
    sc = config.scenario
    parts = {"plant_mismatch": dc.asdict(sc.plant_mismatch),
             "q_desired": dc.asdict(sc.q_desired), "t_final": sc.t_final,
             "log_period": config.output.log_period}
    parts["model"] = dc.asdict(sc.model)
    return json.dumps(parts, sort_keys=True)


def desired_positions(q_desired, t: np.ndarray, n: int) -> np.ndarray:
    """q_d at the times ``t`` (rows) of a ``scenario.q_desired`` block: sinusoid or waypoints."""
    wp = q_desired.waypoints
    if len(wp.times):
        traj = waypoint_trajectory(wp.times, wp.positions, n=n)
        return np.array([traj.value(float(ti)).ravel() for ti in t])
    return sinusoidal_reference(t[:, None], q_desired.offset, q_desired.cos_amplitude,
                                q_desired.sin_amplitude, q_desired.frequency)[0]


@functools.lru_cache(maxsize=4096)
def _peak_gravity(key: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``(max_t |G_i(q_d(t))|, a time of it)`` per joint for a :func:`_gravity_key`."""
    k = json.loads(key)
    pm, qd_raw = k["plant_mismatch"], dict(k["q_desired"])
    qd_raw["waypoints"] = WaypointsConfig(**qd_raw["waypoints"])
    arm, ctx = simulated_arm(ModelConfig(**k["model"]), pm["link_mass_scale"],
                             pm["payload_mass"])
    t = sample_times(k["t_final"], k["log_period"])
    qd = desired_positions(DesiredTrajectoryConfig(**qd_raw), t, arm.n)
    dynamics = ArmDynamics.of_arm(arm, ctx)
    gravity = np.array([dynamics.gravity(qi) for qi in qd]).reshape(qd.shape)
    peak_index = np.argmax(np.abs(gravity), axis=0)
    peak = np.abs(gravity[peak_index, np.arange(gravity.shape[1])])
    return tuple(peak.tolist()), tuple(t[peak_index].tolist())

"""Waypoint desired trajectories: ``scenario.q_desired.waypoints``.

Rest-to-rest motion through joint-space waypoints: Drake's clamped cubic
spline with two free knots that make q_d_ddot zero at both ends, then held
at the last waypoint.  Its value and first two derivatives are the desired
state ``q_d, q_d_dot, q_d_ddot`` the tracking error z1 of (16) is measured from.
"""

import dataclasses as dc
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from .describe import quote

# NOTE: no ``from __future__ import annotations`` here: pydrake's YAML loader
# reads the real types of WaypointsConfig's fields.

Array = NDArray[np.float64]

#: The dotted config field the waypoints come from, used in error messages.
WAYPOINTS_FIELD = "scenario.q_desired.waypoints"
#: Length (s) of the constant segment after the last waypoint; see the module notes.
HOLD_SEGMENT = 1.0
#: Name of the ``TrajectorySource`` output port ``[q_d; q_d_dot; q_d_ddot]``.
DESIRED_STATE_OUTPUT = "y0"


class WaypointError(ValueError):
    """Waypoint times or positions that cannot define a trajectory.

    The message starts with the dotted field (and list index) at fault.
    """


@dc.dataclass
class WaypointsConfig:
    """``scenario.q_desired.waypoints``: rest-to-rest motion through joint positions.

    ``times`` (s) starts at exactly 0 and increases strictly; ``positions``
    has one row per time, each with one position per controlled joint (rad).
    The last position is held after the last time.  See
    :func:`waypoint_trajectory` for the curve.
    """

    times: list[float] = dc.field(default_factory=list)
    positions: list[list[float]] = dc.field(default_factory=list)


def _entries(x: object, where: str, what: str) -> list:
    """The entries of the list ``x``, or a :class:`WaypointError` naming ``where``."""
    if (isinstance(x, np.ndarray) and x.ndim >= 1) or isinstance(x, (list, tuple)):
        return list(x)
    raise WaypointError(f"{where}: expected {what}, got {quote(x)}")


def _finite(x: object, where: str) -> float:
    """``x`` as a finite float, or a :class:`WaypointError` naming ``where``."""
    if isinstance(x, bool):
        raise WaypointError(f"{where}: expected a finite number, got {quote(x)}")
    try:
        value = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise WaypointError(f"{where}: expected a finite number, got {quote(x)}") from None
    if not math.isfinite(value):
        raise WaypointError(f"{where}: expected a finite number, got {value!r}")
    return value


def validate_waypoints(
    times: ArrayLike,
    positions: ArrayLike,
    n: int | None = None,
    field: str = WAYPOINTS_FIELD,
) -> tuple[Array, Array]:
    """Check waypoint times and positions; return them as arrays.

    Parameters
    ----------
    times : array_like, shape (K,)
        Waypoint times (s): at least one, the first exactly 0, finite and
        strictly increasing.
    positions : array_like, shape (K, n)
        One row per time, each with n finite joint positions (rad).
    n : int, optional
        The number of controlled joints every row must have.  By default
        the length of row 0.
    field : str
        Dotted name of the waypoints block, prefixed to every message.

    Returns
    -------
    times : ndarray, shape (K,)
    positions : ndarray, shape (K, n)

    Raises
    ------
    WaypointError
        Naming ``{field}.times[k]`` or ``{field}.positions[k]`` (or
        ``[k][j]``) and what would be valid.
    """
    tf, pf = f"{field}.times", f"{field}.positions"
    t = np.array([_finite(x, f"{tf}[{k}]")
                  for k, x in enumerate(_entries(times, tf, "a list of times (s)"))])
    if t.size == 0:
        raise WaypointError(f"{tf}: expected at least one time (s), the first 0; got none")
    if t[0] != 0.0:
        raise WaypointError(f"{tf}[0]: the first time must be 0, got {float(t[0])!r}")
    for k in range(1, t.size):
        if not t[k] > t[k - 1]:
            raise WaypointError(f"{tf}[{k}]: times must increase strictly, but {float(t[k])!r} "
                                f"follows {tf}[{k - 1}] = {float(t[k - 1])!r}")
    rows = _entries(positions, pf, "a list of rows of joint positions (rad), one row per time")
    if len(rows) != t.size:
        raise WaypointError(f"{pf}: expected {t.size} rows (one per entry of {tf}), "
                            f"got {len(rows)}")
    if n is not None and n < 1:
        raise ValueError(f"n must be a positive number of joints, got {n!r}")
    p = []
    for k, row in enumerate(rows):
        row = _entries(row, f"{pf}[{k}]", "a list of joint positions (rad)")
        if n is None:
            if not row:
                raise WaypointError(f"{pf}[0]: expected one position per joint, got none")
            n = len(row)
        if len(row) != n:
            expected = "one per joint" if k == 0 else f"one per joint, as in {pf}[0]"
            raise WaypointError(f"{pf}[{k}]: expected {n} values ({expected}), "
                                f"got {len(row)}")
        p.append([_finite(x, f"{pf}[{k}][{j}]") for j, x in enumerate(row)])
    return t, np.array(p, dtype=float).reshape(t.size, -1)


def _with_free_knots(times: Array) -> tuple[Array, int, int]:
    """Breaks with the two free knots inserted, and the knots' indices."""
    if times.size == 2:
        inner = times[0] + (times[1] - times[0]) * np.array([1.0, 2.0]) / 3.0
    else:
        inner = np.array([0.5 * (times[0] + times[1]), 0.5 * (times[-2] + times[-1])])
    breaks = np.concatenate([times[:1], inner[:1], times[1:-1], inner[1:], times[-1:]])
    return breaks, 1, breaks.size - 2


def _clamped_spline(breaks: Array, samples: Array) -> PiecewisePolynomial:
    """Drake's C2 cubic spline through ``samples`` (rows, breaks) at rest at both ends."""
    zero = np.zeros((samples.shape[0], 1))
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        breaks.tolist(), samples, zero, zero)


def waypoint_trajectory(
    times: ArrayLike, positions: ArrayLike, n: int | None = None
) -> PiecewisePolynomial:
    """The C2 rest-to-rest trajectory through waypoints, holding the last one.

    See the module notes for the construction (Drake's clamped cubic spline
    plus two free knots that zero the end accelerations), what it changes
    with respect to the plain clamped spline, and how ``t`` outside
    ``[0, times[-1]]`` evaluates.

    Parameters
    ----------
    times : array_like, shape (K,)
        Waypoint times (s), ``times[0] == 0``, strictly increasing, K >= 1.
    positions : array_like, shape (K, n)
        Joint positions (rad) at each time.
    n : int, optional
        Number of joints each row must have (default: the length of row 0).

    Returns
    -------
    PiecewisePolynomial
        An n x 1 trajectory with ``start_time() == 0`` and
        ``end_time() == times[-1] + HOLD_SEGMENT``.  It passes through every
        waypoint, is C2 for ``t >= 0``, has zero velocity and acceleration at
        0 and at ``times[-1]``, and equals ``positions[-1]`` (derivatives 0)
        for every ``t >= times[-1]``.  K = 1 gives the constant
        ``positions[0]``.

    Raises
    ------
    WaypointError
        If :func:`validate_waypoints` rejects the input, naming the field.
    """
    t, p = validate_waypoints(times, positions, n)
    last = p[-1][:, None]
    hold = PiecewisePolynomial.FirstOrderHold([t[-1], t[-1] + HOLD_SEGMENT],
                                              np.hstack([last, last]))
    if t.size == 1:
        return hold
    n_joints = p.shape[1]
    breaks, i1, i2 = _with_free_knots(t)
    # Superposition: rows 0..n-1 are the waypoints with the free knots at 0,
    # row n (n + 1) the unit response of the knot i1 (i2).
    samples = np.zeros((n_joints + 2, breaks.size))
    samples[:n_joints, [k for k in range(breaks.size) if k not in (i1, i2)]] = p.T
    samples[n_joints, i1] = samples[n_joints + 1, i2] = 1.0
    probe = _clamped_spline(breaks, samples)
    a0 = probe.EvalDerivative(breaks[0], 2).ravel()
    aT = probe.EvalDerivative(breaks[-1], 2).ravel()
    A = np.array([[a0[n_joints], a0[n_joints + 1]], [aT[n_joints], aT[n_joints + 1]]])
    knots = np.linalg.solve(A, -np.vstack([a0[:n_joints], aT[:n_joints]]))  # (2, n)
    samples = samples[:n_joints]
    samples[:, i1], samples[:, i2] = knots[0], knots[1]
    trajectory = _clamped_spline(breaks, samples)
    trajectory.ConcatenateInTime(hold)
    return trajectory


def desired_state_source(trajectory: PiecewisePolynomial,
                         name: str = "desired_state_source") -> TrajectorySource:
    """A ``TrajectorySource`` emitting ``[q_d; q_d_dot; q_d_ddot]`` of ``trajectory``.

    Parameters
    ----------
    trajectory : PiecewisePolynomial
        An n x 1 trajectory, e.g. from :func:`waypoint_trajectory`.
    name : str
        The system's name in a diagram.

    Returns
    -------
    TrajectorySource
        One output port, named :data:`DESIRED_STATE_OUTPUT` (``"y0"``, Drake's
        name), of size 3n: ``q_d`` (rad), ``q_d_dot`` (rad/s), ``q_d_ddot``
        (rad/s^2) stacked.  It keeps its own copy of ``trajectory``; its
        derivatives are zero outside ``[start_time(), end_time()]``
        (Drake's ``zero_derivatives_beyond_limits``), which matches the
        hold of :func:`waypoint_trajectory` after the last waypoint.
    """
    if trajectory.cols() != 1:
        raise ValueError(f"trajectory must be a column (n x 1), got {trajectory.rows()} x "
                         f"{trajectory.cols()}")
    source = TrajectorySource(trajectory, output_derivative_order=2)
    source.set_name(name)
    return source


def desired_state_at(
    trajectory: PiecewisePolynomial, t: float
) -> tuple[Array, Array, Array]:
    """``(q_d, q_d_dot, q_d_ddot)`` at time ``t``, as :func:`desired_state_source` emits them.

    The same triple as :func:`drake_fxt.math.trajectory.sinusoidal_reference`,
    for code (a monitor, the initial-state check) that evaluates the desired
    state outside a diagram.  Like the source, the derivatives are zero
    outside ``[start_time(), end_time()]``.
    """
    q = trajectory.value(t).ravel()
    if trajectory.start_time() <= t <= trajectory.end_time():
        return q, trajectory.EvalDerivative(t, 1).ravel(), trajectory.EvalDerivative(t, 2).ravel()
    return q, np.zeros_like(q), np.zeros_like(q)


__all__ = [
    "DESIRED_STATE_OUTPUT",
    "HOLD_SEGMENT",
    "WAYPOINTS_FIELD",
    "WaypointError",
    "WaypointsConfig",
    "desired_state_at",
    "desired_state_source",
    "validate_waypoints",
    "waypoint_trajectory",
]

"""Waypoint desired trajectories: ``scenario.q_desired.waypoints``.

The paper's Section 4 reference is the sinusoid of
:func:`drake_fxt.math.trajectory.sinusoidal_reference`.  This module adds the
other family a user can configure: rest-to-rest motion through joint-space
waypoints, as a Drake ``PiecewisePolynomial`` whose value and first two
derivatives feed the controller's ``q_d, q_d_dot, q_d_ddot`` (the desired
state the tracking error ``z1 = q - q_d`` of (16) is measured from) through
a ``TrajectorySource``.

The curve
---------
Given times ``0 = t_0 < t_1 < ... < t_{K-1} = T`` and positions
``p_0, ..., p_{K-1}`` (one row of n joint positions each, rad), the
trajectory ``q_d(t)``

- passes through every waypoint, ``q_d(t_k) = p_k``;
- has continuous first and second derivatives for every ``t >= 0``,
  the last waypoint included;
- starts and ends at rest: ``q_d_dot = q_d_ddot = 0`` at ``t = 0`` and at
  ``t = T``;
- holds ``p_{K-1}`` for every ``t >= T`` (value constant, derivatives zero).

Construction and its justification
----------------------------------
Drake's ``PiecewisePolynomial.CubicWithContinuousSecondDerivatives`` with
zero end velocities (the clamped cubic spline) gives the first three
properties except ``q_d_ddot = 0`` at the ends: a clamped spline has
nonzero end accelerations in general, so holding the last position would put
a jump in ``q_d_ddot`` (a step of the controller's feed-forward torque) at
``T``, and a start from rest would see one at ``t = 0``.  Two free knots
remove both: one extra break inside the first interval and one inside the
last (their midpoints; the thirds of the interval when K = 2, where both
fall in the same interval).  The spline's samples enter its coefficients
linearly, so the end accelerations are affine in the two free knot values,
with a 2 x 2 matrix that is the same for every joint.  That matrix and the
offset are read off Drake's own spline (one spline of the waypoints with the
free knots at zero, and one unit spline per free knot), and a 2 x 2 solve per
joint sets both end accelerations to zero.  Every equation of the curve is
therefore Drake's; this module adds only the two end conditions.

The alternative, a quintic Hermite spline, needs velocities and accelerations
at every interior waypoint that some other rule would have to choose; the
clamped cubic spline chooses them by C2 continuity, and the two free knots
are the standard way of adding two end conditions to it (two conditions, two
unknowns).

Zero acceleration at ``t = 0`` as well as at ``T`` is a choice: the arm
normally starts at rest at ``p_0``, and with ``q_d_ddot(0) = 0`` the
desired state is C2 across ``t = 0`` as if it had been held there before.

**The path does change.**  The free knots are new breaks inside the first
and last intervals, and a cubic spline couples all its segments, so the
curve differs from Drake's plain clamped spline through the same waypoints
on every interval: most in ``[t_0, t_1]`` and ``[t_{K-2}, t_{K-1}]``, less
further in.  The waypoints themselves are met exactly.

Evaluation outside ``[0, T]``
-----------------------------
After the spline comes one constant segment ``[T, T + HOLD_SEGMENT]``
(a first-order hold between two equal samples, so its slope is exactly 0).
``PiecewisePolynomial`` evaluates its last segment's polynomial beyond
``end_time()``, and that polynomial is the constant ``p_{K-1}``, so the
value is ``p_{K-1}`` and every derivative is 0 for *any* ``t >= T``, however
large; no ``hold_until`` is needed.  ``end_time()`` is therefore
``T + HOLD_SEGMENT``, not ``T``.  Before ``t = 0`` the first cubic segment is
extrapolated (a ``TrajectorySource`` then reports zero derivatives); a
simulation starts at 0 and never asks.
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

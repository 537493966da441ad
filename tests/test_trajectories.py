"""Waypoint trajectories (drake_fxt/trajectories.py): C2, rest-to-rest, held after the end."""

import dataclasses as dc
import re

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.framework import DiagramBuilder
from pydrake.trajectories import PiecewisePolynomial

from drake_fxt.trajectories import (
    DESIRED_STATE_OUTPUT,
    HOLD_SEGMENT,
    WaypointError,
    WaypointsConfig,
    desired_state_at,
    desired_state_source,
    validate_waypoints,
    waypoint_trajectory,
)

#: (K waypoints, n joints) of the random cases.
CASES = [(1, 1), (2, 1), (2, 3), (3, 1), (3, 7), (5, 3), (6, 7), (9, 2)]


def random_waypoints(rng: np.random.Generator, K: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Irregular times (steps 0.1 s to 10 s) from 0 and positions in [-2, 2] rad."""
    steps = 10.0 ** rng.uniform(-1.0, 1.0, K - 1)
    times = np.concatenate([[0.0], np.cumsum(steps)])
    return times, rng.uniform(-2.0, 2.0, (K, n))


def one_sided(pp: PiecewisePolynomial, t: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Left and right limits at the break ``t`` of the ``order``-th derivative.

    Each limit is its own segment's polynomial evaluated exactly at ``t``
    (a one-segment slice), so a jump of any size shows.
    """
    i = pp.get_segment_times().index(t)
    left = pp.slice(i - 1, 1).EvalDerivative(t, order).ravel()
    right = pp.slice(i, 1).EvalDerivative(t, order).ravel()
    return left, right


def accel_scale(pp: PiecewisePolynomial) -> float:
    """A tolerance scale: 1 + the largest |q_ddot| sampled over the trajectory."""
    ts = np.linspace(pp.start_time(), pp.end_time(), 401)
    return 1.0 + max(np.abs(pp.EvalDerivative(t, 2)).max() for t in ts)


def max_jump(pp: PiecewisePolynomial, order: int) -> float:
    """Largest left/right difference of the ``order``-th derivative over all interior breaks."""
    breaks = pp.get_segment_times()[1:-1]
    return max((np.abs(np.subtract(*one_sided(pp, t, order))).max() for t in breaks),
               default=0.0)


@pytest.fixture(params=CASES, ids=[f"K{K}-n{n}" for K, n in CASES])
def waypoints(request, rng):
    return random_waypoints(rng, *request.param)


def test_passes_through_every_waypoint(waypoints):
    times, positions = waypoints
    pp = waypoint_trajectory(times, positions)
    assert (pp.rows(), pp.cols()) == (positions.shape[1], 1)
    assert pp.start_time() == 0.0
    assert pp.end_time() == pytest.approx(times[-1] + HOLD_SEGMENT)
    for t, p in zip(times, positions, strict=True):
        np.testing.assert_allclose(pp.value(t).ravel(), p, rtol=0, atol=1e-12)
    if len(times) > 1:  # the left limit at each later waypoint too
        for t, p in zip(times[1:], positions[1:], strict=True):
            np.testing.assert_allclose(one_sided(pp, t, 0)[0], p, rtol=0, atol=1e-12)


def test_continuous_up_to_the_second_derivative_at_every_break(waypoints):
    times, positions = waypoints
    pp = waypoint_trajectory(times, positions)
    scale = accel_scale(pp)
    # Every waypoint and the hold's start are breaks; K >= 2 adds the two free knots.
    assert set(times[1:]) <= set(pp.get_segment_times())
    for order, tol in [(0, 1e-12), (1, 1e-10 * scale), (2, 1e-9 * scale)]:
        assert max_jump(pp, order) <= tol, f"derivative {order} jumps"


def test_the_continuity_check_sees_a_jump_in_acceleration(rng):
    # Negative control: Drake's plain clamped spline, held after its end,
    # has a nonzero end acceleration, hence a jump at the last waypoint.
    times, positions = random_waypoints(rng, 4, 3)
    zero = np.zeros((3, 1))
    plain = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        times.tolist(), positions.T, zero, zero)
    last = positions[-1][:, None]
    plain.ConcatenateInTime(PiecewisePolynomial.FirstOrderHold(
        [times[-1], times[-1] + 1.0], np.hstack([last, last])))
    assert max_jump(plain, 1) <= 1e-10 * accel_scale(plain)
    assert max_jump(plain, 2) > 1e-3


def test_at_rest_at_both_ends(waypoints):
    times, positions = waypoints
    pp = waypoint_trajectory(times, positions)
    scale = accel_scale(pp)
    n = positions.shape[1]
    # t = 0: the first segment's own values.
    np.testing.assert_allclose(pp.EvalDerivative(0.0, 1).ravel(), np.zeros(n), atol=1e-12)
    np.testing.assert_allclose(pp.EvalDerivative(0.0, 2).ravel(), np.zeros(n),
                               atol=1e-12 * scale)
    if len(times) > 1:  # t = T from the left: the spline's last segment, not the hold.
        T = times[-1]
        np.testing.assert_allclose(one_sided(pp, T, 1)[0], np.zeros(n), atol=1e-10 * scale)
        np.testing.assert_allclose(one_sided(pp, T, 2)[0], np.zeros(n), atol=1e-9 * scale)


def test_holds_the_last_position_after_the_last_time(waypoints):
    times, positions = waypoints
    pp = waypoint_trajectory(times, positions)
    n = positions.shape[1]
    for t in [times[-1], times[-1] + 0.5, times[-1] + 1.0, times[-1] + 1e3]:
        np.testing.assert_array_equal(pp.value(t).ravel(), positions[-1])
        np.testing.assert_array_equal(pp.EvalDerivative(t, 1).ravel(), np.zeros(n))
        np.testing.assert_array_equal(pp.EvalDerivative(t, 2).ravel(), np.zeros(n))


def test_single_waypoint_is_held():
    pp = waypoint_trajectory([0.0], [[0.3, -1.2, 2.0]])
    for t in [0.0, 0.5, 1e3]:
        np.testing.assert_array_equal(pp.value(t).ravel(), [0.3, -1.2, 2.0])
        np.testing.assert_array_equal(pp.EvalDerivative(t, 1).ravel(), np.zeros(3))
        np.testing.assert_array_equal(pp.EvalDerivative(t, 2).ravel(), np.zeros(3))


def test_two_waypoints_move_monotonically_from_rest_to_rest():
    pp = waypoint_trajectory([0.0, 2.0], [[0.0], [1.0]])
    ts = np.linspace(0.0, 2.0, 401)
    q = np.array([pp.value(t)[0, 0] for t in ts])
    v = np.array([pp.EvalDerivative(t, 1)[0, 0] for t in ts])
    assert np.all(np.diff(q) > 0), "two waypoints: no overshoot, no reversal"
    assert v[0] == pytest.approx(0.0, abs=1e-12) and v[-1] == pytest.approx(0.0, abs=1e-12)
    assert v[1:-1].min() > 0


@pytest.mark.parametrize("K, n", [(1, 2), (2, 1), (4, 3), (5, 7)])
def test_trajectory_source_emits_value_and_two_derivatives(rng, K, n):
    times, positions = random_waypoints(rng, K, n)
    pp = waypoint_trajectory(times, positions)
    builder = DiagramBuilder()
    source = builder.AddSystem(desired_state_source(pp))
    port = source.GetOutputPort(DESIRED_STATE_OUTPUT)
    assert source.num_output_ports() == 1 and port.size() == 3 * n
    builder.ExportOutput(port, "desired_state")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    samples = np.concatenate([rng.uniform(0.0, times[-1], 20), times,
                              [times[-1] + 0.3, times[-1] + 1e3]])
    for t in samples:
        context.SetTime(t)
        y = diagram.get_output_port(0).Eval(context)
        expected = np.concatenate([pp.value(t).ravel(), pp.EvalDerivative(t, 1).ravel(),
                                   pp.EvalDerivative(t, 2).ravel()])
        np.testing.assert_allclose(y, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(y, np.concatenate(desired_state_at(pp, t)), rtol=0, atol=0)


def test_desired_state_at_matches_the_source_outside_the_time_range(rng):
    # TrajectorySource zeroes the derivatives outside [start, end]; so does desired_state_at.
    times, positions = random_waypoints(rng, 3, 2)
    pp = waypoint_trajectory(times, positions)
    source = desired_state_source(pp)
    context = source.CreateDefaultContext()
    for t in [-0.5, pp.end_time() + 2.0]:
        context.SetTime(t)
        y = source.get_output_port(0).Eval(context)
        np.testing.assert_array_equal(y, np.concatenate(desired_state_at(pp, t)))
        np.testing.assert_array_equal(y[2:], np.zeros(4))


FIELD = "scenario.q_desired.waypoints"


@pytest.mark.parametrize("times, positions, n, where, what", [
    ([], [], None, f"{FIELD}.times:", "at least one"),
    (0.0, [[1.0]], None, f"{FIELD}.times:", "list of times"),
    ([0.5, 1.0], [[1.0], [2.0]], None, f"{FIELD}.times[0]:", "must be 0"),
    ([0.0, 1.0, 1.0], [[1.0], [2.0], [3.0]], None, f"{FIELD}.times[2]:", "increase strictly"),
    ([0.0, 2.0, 1.0], [[1.0], [2.0], [3.0]], None, f"{FIELD}.times[2]:", "increase strictly"),
    ([0.0, float("nan")], [[1.0], [2.0]], None, f"{FIELD}.times[1]:", "finite"),
    ([0.0, float("inf")], [[1.0], [2.0]], None, f"{FIELD}.times[1]:", "finite"),
    ([0.0, "x"], [[1.0], [2.0]], None, f"{FIELD}.times[1]:", "finite number"),
    ([0.0, 1.0], [[1.0, 2.0]], None, f"{FIELD}.positions:", "expected 2 rows"),
    ([0.0, 1.0], 3.0, None, f"{FIELD}.positions:", "rows of joint positions"),
    ([0.0, 1.0], [[1.0, 2.0], [3.0]], None, f"{FIELD}.positions[1]:", "expected 2 values"),
    ([0.0, 1.0], [[1.0], 2.0], None, f"{FIELD}.positions[1]:", "list of joint positions"),
    ([0.0], [[]], None, f"{FIELD}.positions[0]:", "one position per joint"),
    ([0.0, 1.0], [[1.0, 2.0], [1.0, 2.0]], 7, f"{FIELD}.positions[0]:", "expected 7 values"),
    ([0.0, 1.0], [[1.0, 2.0], [3.0, float("inf")]], None, f"{FIELD}.positions[1][1]:",
     "finite"),
    ([0.0, 1.0], [[1.0, True], [3.0, 4.0]], None, f"{FIELD}.positions[0][1]:", "finite number"),
])
def test_validation_names_the_field(times, positions, n, where, what):
    for check in (validate_waypoints, waypoint_trajectory):
        with pytest.raises(WaypointError, match=re.escape(where) + ".*" + re.escape(what)):
            check(times, positions, n)
    assert issubclass(WaypointError, ValueError)


def test_validation_returns_the_arrays():
    t, p = validate_waypoints([0, 1, 2.5], [[1, 2, 3], [4, 5, 6], [7, 8, 9]], n=3)
    assert t.dtype == p.dtype == np.float64
    np.testing.assert_array_equal(t, [0.0, 1.0, 2.5])
    np.testing.assert_array_equal(p, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])


def test_waypoints_config_loads_with_drake_yaml():
    cfg = yaml_load_typed(schema=WaypointsConfig,
                          data="times: [0, 1.5, 4]\npositions: [[0, 1], [0.5, -1], [1, 2]]")
    assert cfg.times == [0.0, 1.5, 4.0]
    assert cfg.positions == [[0.0, 1.0], [0.5, -1.0], [1.0, 2.0]]
    assert yaml_load_typed(schema=WaypointsConfig, data=yaml_dump_typed(cfg)) == cfg
    pp = waypoint_trajectory(cfg.times, cfg.positions)
    np.testing.assert_allclose(pp.value(1.5).ravel(), [0.5, -1.0], rtol=0, atol=1e-12)


def test_waypoints_config_nests_as_an_optional_block():
    @dc.dataclass
    class Parent:
        offset: list[float] = dc.field(default_factory=lambda: [0.6, 0.3])
        waypoints: WaypointsConfig | None = None

    assert yaml_load_typed(schema=Parent, data="offset: [1.0]").waypoints is None
    parent = yaml_load_typed(schema=Parent,
                             data="waypoints: {times: [0], positions: [[1, 2, 3]]}")
    assert parent.waypoints == WaypointsConfig(times=[0.0], positions=[[1.0, 2.0, 3.0]])

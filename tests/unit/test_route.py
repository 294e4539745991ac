"""The leader's route: around circles, through the roomy gap, and where it aims."""

from __future__ import annotations

import numpy as np
import pytest

from vessel_agent import route
from vessel_agent.route import Grid


def _clearance_along(points: np.ndarray, circles: np.ndarray, step: float = 2.0) -> float:
    """The least edge distance from a polyline, sampled every `step` m, to the circles."""
    least = np.inf
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(2, int(np.hypot(*(b - a)) / step) + 1)
        pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        d = np.hypot(pts[:, None, 0] - circles[None, :, 0], pts[:, None, 1] - circles[None, :, 1]) - circles[None, :, 2]
        least = min(least, float(d.min()))
    return least


def test_open_water_route_is_the_straight_line() -> None:
    path = route.plan_route(np.array([0.0, 0.0]), np.array([0.0, 1000.0]), np.zeros((0, 3)))
    assert path is not None
    assert path.tolist() == [[0.0, 0.0], [0.0, 1000.0]]


def test_route_goes_round_a_circle_on_the_line() -> None:
    circles = np.array([[0.0, 500.0, 100.0]])
    path = route.plan_route(np.array([0.0, 0.0]), np.array([0.0, 1000.0]), circles)
    assert path is not None
    assert path[0].tolist() == [0.0, 0.0] and path[-1].tolist() == [0.0, 1000.0]
    assert _clearance_along(path, circles) >= Grid().blocked - 1e-6
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    assert length < 1000.0 + 2 * 150.0  # a detour, not a wander


def test_route_takes_the_wide_gap_over_the_narrow_one() -> None:
    # a wall of circles across the line with a 30 m gap on the line and a 200 m gap 300 m to the east
    wall = [[x, 500.0, 40.0] for x in (-600.0, -520.0, -440.0, -360.0, -280.0, -200.0, -120.0, -55.0)]
    wall += [[55.0, 500.0, 40.0], [120.0, 500.0, 40.0], [200.0, 500.0, 40.0]]  # gap (-15, 15) at x = 0
    wall += [[500.0, 500.0, 40.0], [580.0, 500.0, 40.0], [660.0, 500.0, 40.0]]  # gap (240, 460) at x = 350
    circles = np.array(wall)
    path = route.plan_route(np.array([0.0, 0.0]), np.array([0.0, 1000.0]), circles)
    assert path is not None
    crossing = path[np.argmin(np.abs(path[:, 1] - 500.0))]
    near_wall = [p for p in path if 400.0 <= p[1] <= 600.0]
    assert near_wall, path
    assert all(240.0 < p[0] < 460.0 for p in near_wall), path
    assert crossing is not None
    assert _clearance_along(path, circles) >= Grid().blocked - 1e-6


def test_no_route_when_the_goal_is_walled_in() -> None:
    ring = np.array([[1000.0 + 120.0 * np.cos(a), 1000.0 + 120.0 * np.sin(a), 40.0] for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)])
    assert route.plan_route(np.array([0.0, 0.0]), np.array([1000.0, 1000.0]), ring) is None


def test_aim_is_the_end_of_the_leg_lookahead_metres_along_the_route() -> None:
    path = np.array([[0.0, 0.0], [0.0, 100.0], [100.0, 100.0], [100.0, 300.0]])
    assert route.aim(path, np.array([5.0, 20.0]), 50.0).tolist() == [0.0, 100.0]  # 70 m along: the first leg
    assert route.aim(path, np.array([0.0, 90.0]), 50.0).tolist() == [100.0, 100.0]  # 140 m along: the second
    assert route.aim(path, np.array([0.0, 90.0]), 150.0).tolist() == [100.0, 300.0]
    assert route.aim(path, np.array([0.0, 90.0]), 5000.0).tolist() == [100.0, 300.0]  # the goal at most


def test_off_route_is_the_distance_to_the_polyline() -> None:
    path = np.array([[0.0, 0.0], [0.0, 100.0], [100.0, 100.0]])
    assert route.off_route(path, np.array([30.0, 50.0])) == pytest.approx(30.0)
    assert route.off_route(path, np.array([50.0, 130.0])) == pytest.approx(30.0)
    assert route.off_route(path[:1], np.array([30.0, 40.0])) == pytest.approx(50.0)  # one point


def test_blocked_and_segment_gap() -> None:
    circles = np.array([[50.0, 0.0, 10.0]])
    assert route.blocked(np.array([0.0, 0.0]), np.array([100.0, 0.0]), circles, 0.0)
    assert not route.blocked(np.array([0.0, 20.0]), np.array([100.0, 20.0]), circles, 5.0)
    assert route.blocked(np.array([0.0, 20.0]), np.array([100.0, 20.0]), circles, 15.0)
    assert route.segment_gap(np.array([0.0, 20.0]), np.array([100.0, 20.0]), circles) == pytest.approx(10.0)


def test_steer_plans_once_then_again_only_when_it_must() -> None:
    here, goal = np.array([0.0, 0.0]), np.array([0.0, 1000.0])
    one = np.array([[0.0, 500.0, 100.0]])
    aim, plan = route.steer(route.Plan(), 0.0, here, goal, one, None, 150.0)
    assert len(plan.points) > 2 and plan.at == 0.0 and plan.known == 1
    assert aim.tolist() != goal.tolist()  # the first leg's end, round the circle
    # the same circles a tick later: the same plan
    assert route.steer(plan, 1.0, here, goal, one, None, 150.0)[1] is plan
    # a new circle in view: not before REPLAN s
    two = np.array([[0.0, 500.0, 100.0], [300.0, 800.0, 50.0]])
    assert route.steer(plan, 10.0, here, goal, two, None, 150.0)[1] is plan
    assert route.steer(plan, route.REPLAN, here, goal, two, None, 150.0)[1].known == 2
    # far off the route: at once
    assert route.steer(plan, 2.0, np.array([400.0, 0.0]), goal, one, None, 150.0)[1].at == 2.0


def test_a_failed_plan_is_tried_again_after_replan_seconds_not_every_tick() -> None:
    ring = np.array([[1000.0 + 120.0 * np.cos(a), 1000.0 + 120.0 * np.sin(a), 40.0] for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)])
    here, goal = np.array([0.0, 0.0]), np.array([1000.0, 1000.0])
    aim, plan = route.steer(route.Plan(), 0.0, here, goal, ring, None, 150.0)
    assert plan.points == () and aim.tolist() == goal.tolist()
    assert route.steer(plan, 5.0, here, goal, ring, None, 150.0)[1] is plan
    assert route.steer(plan, route.REPLAN, here, goal, ring, None, 150.0)[1].at == route.REPLAN


def test_a_way_out_beyond_the_margin_is_found_on_the_whole_area() -> None:
    # A wall across the line from x = -200 to 200; the grid's 60 m margin does not reach past
    # its ends, the scenario's area does: the plan tries the whole area once the margin fails.
    wall = np.array([[x, 100.0, 30.0] for x in np.arange(-200.0, 201.0, 50.0)])
    start, goal, g = np.array([0.0, 0.0]), np.array([0.0, 200.0]), Grid(margin=60.0)
    assert route.plan_route(start, goal, wall, None, g) is None
    path = route.plan_route(start, goal, wall, ((-400.0, 400.0), (-100.0, 300.0)), g)
    assert path is not None and np.abs(path[:, 0]).max() > 230.0  # round one end of the wall
    assert _clearance_along(path, wall) >= g.blocked - 1.0

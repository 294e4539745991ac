"""Slot tracking, slower thrust levels, the leader's wait by lag, feasible slot changes (issue 10)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.core import formation as core
from fleet.core.params import Controller, Slot, Task, VesselModel
from vessel_agent import control_set, cost, formation

P = VesselModel()


def test_tracking_is_scale_over_scale_plus_mean_distance():
    # two rollouts of 3 points; the reference runs along y = 0. Candidate A sits 10 m off
    # (mean 10 m: 30 / (30 + 10) = 0.75), B 30 m off (30 / 60 = 0.5); index 0 is not counted.
    traj = np.zeros((2, 3, 9))
    traj[:, :, 0] = [0.0, 5.0, 10.0]
    traj[0, 1:, 1], traj[1, 1:, 1] = 10.0, 30.0
    ref = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    assert_allclose(cost.tracking(traj, ref, 30.0), [0.75, 0.5])


def turn_turn(point: tuple[float, float], radius: float, reach: float) -> float:
    """The shortest path from the origin heading east that turns to starboard by a, then to
    port until within `reach` of `point`, found by stepping a 0.1 deg at a time (m)."""
    best = math.inf
    for a in np.radians(np.arange(0.0, 360.0, 0.1)):
        x, y, heading = radius * math.sin(a), -radius * (1.0 - math.cos(a)), -a
        cx, cy = x - radius * math.sin(heading), y + radius * math.cos(heading)  # the port circle
        if abs(math.hypot(point[0] - cx, point[1] - cy) - radius) > reach + 0.02 * radius:
            continue  # this circle never comes near enough
        for b in np.radians(np.arange(0.0, 360.0, 0.1)):
            px = cx + radius * math.sin(heading + b)
            py = cy - radius * math.cos(heading + b)
            if math.hypot(point[0] - px, point[1] - py) <= reach + 0.02 * radius:
                best = min(best, radius * (a + b))
                break
    return best


def test_the_path_to_a_point_turns_then_runs_straight():
    # heading east at the origin on a 10 m turn: 100 m dead ahead is 100 m; a point 20 m to
    # port (the far side of the port turning circle) is half that circle, 10 pi.
    pose = np.zeros((2, 3))
    assert_allclose(cost.point_path(pose[:1], np.array([100.0, 0.0]), 10.0), [100.0])
    assert_allclose(cost.point_path(pose[:1], np.array([0.0, 20.0]), 10.0), [10.0 * math.pi])
    # 50 m astern: a half turn and 2 atan(10 / 50) more (either side alike), then 50 m
    astern = cost.point_path(pose, np.array([-50.0, 0.0]), 10.0)
    assert_allclose(astern, [10.0 * (math.pi + 2.0 * math.atan2(10.0, 50.0)) + 50.0] * 2)
    # into a disc of 20 m round a point 60 m ahead: 40 m
    assert_allclose(cost.point_path(pose[:1], np.array([60.0, 0.0]), 10.0, 20.0), [40.0])
    # the port circle's centre, or a point 3 m to port, cannot be reached turning to port:
    # to starboard first and back (shorter than the long way round to starboard, 300 deg
    # and sqrt(300) m for the centre), as a brute-force search of such paths finds
    centre = cost.point_path(pose[:1], np.array([0.0, 10.0]), 10.0)[0]
    assert centre < 10.0 * math.radians(300.0) + math.sqrt(300.0)
    assert centre == pytest.approx(turn_turn((0.0, 10.0), 10.0, 0.0), abs=0.5)
    # into a disc round a point: the second turn starts as soon as it reaches the disc, an
    # upper bound within 4 % of the search (which may switch later for a shorter second turn)
    searched = turn_turn((0.0, 3.0), 10.0, 2.0)
    assert searched - 0.5 <= cost.point_path(pose[:1], np.array([0.0, 3.0]), 10.0, 2.0)[0] <= 1.04 * searched


def test_the_end_slot_scores_the_path_still_to_go():
    # An end slot at the origin. A circles it 60 m off and ends at (-60, 0) heading south,
    # the slot 60 m to port: a quarter turn and atan(10 / sqrt(2400)) more on a 10 m turn,
    # then sqrt(50^2 - 10^2) = sqrt(2400) m straight, less the reach.
    # B passes 10 m off it, within reach (15 m): nothing to go, the top score.
    traj = np.zeros((2, 3, 9))
    traj[0, :, 0], traj[0, :, 1] = [60.0, 0.0, -60.0], [0.0, 60.0, 0.0]
    traj[0, :, 2] = [math.pi / 2, math.pi, 3 * math.pi / 2]
    traj[1, :, 0], traj[1, :, 1] = [60.0, 10.0, -40.0], [0.0, 0.0, 0.0]
    traj[1, :, 2] = math.pi
    togo = 10.0 * (math.pi / 2 + math.atan2(10.0, math.sqrt(2400.0))) + math.sqrt(2400.0) - 15.0
    assert_allclose(cost.approach(traj, np.zeros(2), 15.0, ((0.0, 20.0), (10.0, 10.0)), 30.0), [30.0 / (30.0 + togo), 1.0])


def test_slower_levels_give_a_quarter_half_and_three_quarters_of_top_speed():
    # from 4000 r/min the grid reaches 3600; levels 4000 sqrt(k/4): 2000, 2828.4, 3464.1
    cmds = control_set.slower(0.0, 4000.0, P, Controller(), 1.0, 3)
    assert_allclose(np.unique(cmds[:, 1]), [2000.0, 4000.0 * math.sqrt(0.5), 4000.0 * math.sqrt(0.75)])
    assert len(cmds) == 11 * 3  # the steering axis of eq. 5 for each level
    # from 2500 the grid reaches 2100: only 2000 lies below it
    assert_allclose(np.unique(control_set.slower(0.0, 2500.0, P, Controller(), 1.0, 3)[:, 1]), [2000.0])


def test_leader_wait_is_linear_in_speed_share_down_to_its_floor():
    assert formation.leader_wait_rpm(10.0, 3700.0, 15.0, 200.0, 0.5) == 3700.0
    # 115 m: share 1 - 100/200 = 0.5
    assert formation.leader_wait_rpm(115.0, 3700.0, 15.0, 200.0, 0.5) == pytest.approx(3700.0 * math.sqrt(0.5))
    assert formation.leader_wait_rpm(900.0, 3700.0, 15.0, 200.0, 0.5) == pytest.approx(3700.0 * math.sqrt(0.5))


def test_an_exchange_is_stretched_to_the_change_rate_and_staggered():
    # +-55 deg at 120 m: 2 * 120 sin 55 = 196.6 m sideways. Rank 1 bulges 30 m ahead at
    # f = 0.75 (its forward leg: 30 / 0.75 = 40 m of window share), rank 2 30 m astern at
    # f = 0.25 and back ahead on 40 m too: sqrt(196.6^2 + 40^2) / 3 m/s = 66.9 s > 20 s,
    # and 40 m / 1 m/s = 40 s forward alone.
    a, b = Slot(120.0, math.radians(55.0), 1), Slot(120.0, math.radians(-55.0), 2)
    c = Controller()
    side = 240.0 * math.sin(math.radians(55.0))
    assert core.change_window(a, b, 120.0, 20.0, c) == pytest.approx(120.0 + math.hypot(side, 40.0) / 3.0)
    assert core.change_window(b, a, 120.0, 20.0, c) == pytest.approx(120.0 + math.hypot(side, 40.0) / 3.0)
    assert core.change_window(a, b, 120.0, 20.0, Controller(formation="paper")) == 140.0
    # a slow forward bound rules: 40 m at 0.5 m/s
    assert core.change_window(a, b, 120.0, 20.0, Controller(change_ahead=0.5)) == pytest.approx(200.0)
    tasks = (Task(120.0, 20.0, {"F1": b, "F2": a}),)
    t2 = core.change_window(a, b, 120.0, 20.0, c)
    mid = 120.0 + (t2 - 120.0) / 2.0
    one = core.desired_position("F1", a, tasks, mid, np.zeros(2), 0.0, c)
    two = core.desired_position("F2", b, tasks, mid, np.zeros(2), 0.0, c)
    # mid-change both are on the leader's track, change_stagger (40 m) apart: F1, taking
    # priority 2, astern, each at 2/3 of its 30 m bulge
    assert_allclose(two - one, [40.0, 0.0], atol=1e-9)
    assert_allclose(one, [-120.0 * math.cos(math.radians(55.0)) - 20.0, 0.0], atol=1e-9)
    # at the ends no bulge: the slots themselves
    assert_allclose(core.desired_position("F1", a, tasks, t2, np.zeros(2), 0.0, c), core.slot_position(np.zeros(2), 0.0, b), atol=1e-9)


def test_an_end_slot_counts_as_reached_well_inside_the_end_area():
    # Two rollouts heading east for an end slot at the origin: A eases off and ends 29 m short
    # (inside the 30 m end area, but only just), B goes on to 20 m short. At the whole radius
    # both scored as there, and a follower could creep onto the area's edge and stop on it,
    # tick after tick; at END_REACH (0.75) of it only B has nothing to go.
    from vessel_agent import cas

    reach = Controller().goal_radius * cas.END_REACH
    assert reach == pytest.approx(22.5)
    traj = np.zeros((2, 3, 9))
    traj[0, :, 0], traj[1, :, 0] = [-40.0, -32.0, -29.0], [-40.0, -30.0, -20.0]
    circles = ((0.0, 20.0), (10.0, 10.0))
    a, b = cost.approach(traj, np.zeros(2), reach, circles, 30.0)
    assert b == 1.0 and a < b
    assert_allclose(cost.approach(traj, np.zeros(2), 30.0, circles, 30.0), [1.0, 1.0])

"""A follower's helm eased to an angle and steadied (`control_set.easing`, `model.steering_ramp`
with `until`), and the heading window followed round the whole rollout (`cost.heading_window`)."""

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.config import scenario as scenario_io
from fleet.config.tables import ScenarioError
from fleet.core.model import PSI, initial_state, rollout
from fleet.core.params import Controller, VesselModel
from vessel_agent import cas, control_set, cost

TEST_ONE = Path(__file__).resolve().parents[2] / "scenarios" / "paper-test-1.toml"
P = VesselModel()
C = Controller()
EAST = np.array([[0.0, 0.0], [5.0, 0.0]])  # a slot moving east at 10 m/s (0.5 s steps)


def test_easing_steps_towards_each_goal_at_the_rate_limit_with_every_thrust_of_the_grid():
    # from 25 deg the grid reaches 20..30 deg (5 deg in one 1 s interval): 0 deg is beyond it
    last = math.radians(25.0)
    grid = control_set.candidates(last, 3000.0, P, C, 1.0)
    cmds, until = control_set.easing(last, grid, P, C, 1.0)
    assert len(cmds) == 9 and len(until) == 9  # one goal x the grid's 9 thrust levels
    assert_allclose(np.degrees(cmds[:, 0]), 20.0)  # one full step towards 0
    assert_allclose(until, 0.0)
    assert_allclose(np.sort(cmds[:, 1]), np.arange(2600.0, 3401.0, 100.0))


def test_a_goal_within_one_intervals_reach_is_a_held_candidate_already():
    last = math.radians(3.0)
    grid = control_set.candidates(last, 3000.0, P, C, 1.0)
    cmds, until = control_set.easing(last, grid, P, C, 1.0)
    assert cmds.shape == (0, 2) and until.shape == (0,)


def test_several_goals_and_none():
    last = math.radians(-30.0)
    grid = control_set.candidates(last, 3000.0, P, C, 1.0)
    c = Controller(steer_to=(0.0, math.radians(-28.0), math.radians(15.0)))
    cmds, until = control_set.easing(last, grid, P, c, 1.0)
    assert_allclose(sorted(set(np.degrees(until).round(6))), [0.0, 15.0])  # -28 is within reach of -30
    assert_allclose(np.degrees(cmds[:, 0]), -25.0)
    assert control_set.easing(last, grid, P, Controller(steer_to=()), 1.0)[0].shape == (0, 2)


def test_an_eased_rollout_turns_less_than_the_held_one_and_steadies():
    x0 = initial_state(0.0, 0.0, 0.0)
    x0[3], x0[8] = 9.0, 4000.0
    last = math.radians(25.0)
    held = rollout(x0, np.array([[math.radians(20.0), 4000.0]]), P, 15.0, 0.5)
    eased = rollout(x0, np.array([[math.radians(20.0), 4000.0]]), P, 15.0, 0.5, last, 1.0, ramp_until=np.array([0.0]))
    kept_rate = rollout(x0, np.array([[math.radians(20.0), 4000.0]]), P, 15.0, 0.5, last, 1.0)
    turn = [abs(t[0, -1, PSI] - t[0, 0, PSI]) for t in (held, eased, kept_rate)]
    assert turn[1] < turn[0]
    # steadied: after the helm reaches 0 (5 s) and the yaw dies down, the heading barely moves
    assert abs(eased[0, -1, PSI] - eased[0, -5, PSI]) < math.radians(1.0)
    # on past 0 at its rate (no `until`), the rudder goes to the other side: it turns back
    assert kept_rate[0, -1, PSI] < eased[0, -1, PSI]


def test_followers_get_the_eased_candidates_and_the_leader_the_papers_set():
    x0 = initial_state(0.0, 0.0, 0.0)
    last = (math.radians(25.0), 3000.0)
    follower, _ = cas.rollouts(x0, last, P, C, 1.0, None, True, 0.0, False)
    leader, _ = cas.rollouts(x0, last, P, C, 1.0, None, False, 0.0, False)
    assert len(leader) == len(control_set.candidates(*last, P, C, 1.0))
    assert len(follower) == len(leader) + len(control_set.slower(*last, P, C, 1.0, C.speed_levels)) + 9


def circling(headings_deg: list[float], steps: int = 8) -> np.ndarray:
    """Rollouts (K, steps+1, 9) from heading 0 that turn evenly to these end headings (unwrapped)."""
    traj = np.zeros((len(headings_deg), steps + 1, 9))
    traj[:, :, PSI] = np.radians(np.asarray(headings_deg, dtype=float))[:, None] * np.linspace(0.0, 1.0, steps + 1)[None, :]
    return traj


def test_a_candidate_that_goes_round_is_outside_however_it_ends_pointing():
    # 350 deg round ends 10 deg off the slot's course; followed round, it is 350 deg off
    traj = circling([30.0, 350.0, -340.0])
    kept = cost.heading_window(traj, EAST, np.ones(3, dtype=bool), np.full(3, 200.0), math.radians(90.0), math.radians(30.0))
    assert kept.tolist() == [True, False, False]


def test_a_follower_turned_away_turns_back_the_short_way():
    # it heads 150 deg off the slot's course (to port); none can end within 90 deg: the window
    # widens to the least offset (+30 deg of slack) and keeps the turns back to starboard
    traj = circling([-50.0, -20.0, 0.0, 40.0, 200.0])
    traj[:, :, PSI] += math.radians(150.0)
    kept = cost.heading_window(traj, EAST, np.ones(5, dtype=bool), np.full(5, 200.0), math.radians(90.0), math.radians(30.0))
    assert kept.tolist() == [True, True, False, False, False]  # 100 and 130 deg off; 150, 190 and 350 not


def test_steer_to_is_read_in_degrees_and_checked():
    sc = scenario_io.load(TEST_ONE, ["controller.steer_to_deg=[0.0, -10.0]"])
    assert_allclose(sc.controller.steer_to, [0.0, math.radians(-10.0)])
    assert scenario_io.load(TEST_ONE, ["controller.steer_to_deg=[]"]).controller.steer_to == ()
    with pytest.raises(ScenarioError) as err:
        scenario_io.load(TEST_ONE, ["controller.steer_to_deg=[0.0, 95.0]"])
    assert "steer_to_deg" in str(err.value) and "list of angles" in str(err.value)


def test_the_window_follows_the_slots_own_turn_not_the_short_way_to_where_it_ends():
    # The slot turns 149 deg to port over the rollout (course 130 -> 279 deg, the leader
    # turning round in a bay); the follower heads 75 deg. Turning 160 deg to port with it
    # ends 44 deg off (-55 + 160 - 149); turning 158 deg to starboard, the short way to the
    # slot's final course, ends 362 deg off: that is the follower going round against the
    # leader's turn (untuned/concave-bay's loop), and it is outside.
    courses = np.radians(np.linspace(130.0, 279.0, 8))
    track = np.vstack([[0.0, 0.0], np.cumsum(5.0 * np.stack([np.cos(courses), np.sin(courses)], axis=1), axis=0)])
    traj = circling([160.0, -158.0])
    traj[:, :, PSI] += math.radians(75.0)
    kept = cost.heading_window(traj, track, np.ones(2, dtype=bool), np.full(2, 200.0), math.radians(90.0), math.radians(30.0))
    assert kept.tolist() == [True, False]

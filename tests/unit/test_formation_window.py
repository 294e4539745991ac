"""The leader's formation window (`vessel_agent.cost.formation_window`, `controller.slot_speed`):
whoever leads keeps the candidates along which every follower's slot stays within that
follower's speed, when that costs no safety."""

import numpy as np

from fleet.core.model import PSI, U, X, Y
from vessel_agent import cost

STEP = 0.5  # s between rollout points


def arcs(rates: list[float], speed: float = 10.0, steps: int = 30) -> np.ndarray:
    """Rollouts (K, S+1, 9) from the origin heading east at `speed` m/s, each turning at one
    of `rates` rad/s (positive: to port)."""
    t = np.arange(steps + 1) * STEP
    traj = np.zeros((len(rates), steps + 1, 9))
    for k, w in enumerate(rates):
        psi = w * t
        if w == 0.0:
            x, y = speed * t, 0.0 * t
        else:
            x, y = speed / w * np.sin(psi), speed / w * (1.0 - np.cos(psi))
        traj[k, :, X], traj[k, :, Y], traj[k, :, PSI], traj[k, :, U] = x, y, psi, speed
    return traj


def test_a_slot_moves_at_the_leaders_speed_on_a_straight_and_faster_outside_a_turn():
    offsets = np.array([[-300.0, 200.0], [-300.0, -200.0]])  # 300 m astern, 200 m to port / starboard
    straight, turning = cost.slot_speeds(arcs([0.0, -0.02]), offsets, STEP)
    np.testing.assert_allclose(straight, 10.0, atol=1e-9)
    # turning to starboard at 0.02 rad/s: the port slot, on the outside, moves at |v + w x r|
    outside = np.hypot(10.0 + 0.02 * 200.0, 0.02 * 300.0)
    inside = np.hypot(10.0 - 0.02 * 200.0, 0.02 * 300.0)
    np.testing.assert_allclose(turning[:, 0], outside, rtol=2e-3)
    np.testing.assert_allclose(turning[:, 1], inside, rtol=2e-3)


def test_the_window_keeps_the_turns_every_follower_can_sail():
    traj = arcs([0.0, -0.005, -0.02, -0.05])
    offsets = np.array([[-300.0, 200.0]])
    keep = np.ones(4, dtype=bool)
    kept = cost.formation_window(traj, offsets, np.array([11.5]), keep, np.full(4, 200.0), STEP)
    assert kept.tolist() == [True, True, False, False]  # 10 and 11.1 m/s fit in 11.5; 15.2 and 21.9 do not
    # a slot near the leader follows any of these turns
    near = cost.formation_window(traj, np.array([[-30.0, 20.0]]), np.array([11.5]), keep, np.full(4, 200.0), STEP)
    assert near.all()


def test_with_none_that_fits_the_window_takes_the_least_excess_and_the_slack():
    traj = arcs([0.0, -0.02, -0.05])
    offsets = np.array([[-300.0, 200.0]])
    keep = np.ones(3, dtype=bool)
    # a follower that makes 8 m/s: the straight asks 2 m/s too much, the turns more
    assert cost.formation_window(traj, offsets, np.array([8.0]), keep, np.full(3, 200.0), STEP).tolist() == [True, False, False]
    assert cost.formation_window(traj, offsets, np.array([8.0]), keep, np.full(3, 200.0), STEP, slack=6.0).tolist() == [True, True, False]


def test_pruned_candidates_stay_pruned_and_no_follower_means_no_window():
    traj = arcs([0.0, -0.05])
    keep = np.array([False, True])
    offsets = np.array([[-300.0, 200.0]])
    assert cost.formation_window(traj, offsets, np.array([11.0]), keep, np.full(2, 200.0), STEP).tolist() == [False, True]
    assert cost.formation_window(traj, np.zeros((0, 2)), np.zeros(0), np.ones(2, dtype=bool), np.full(2, 200.0), STEP).all()


def test_the_window_gives_way_to_a_hazard_but_not_to_a_far_obstacle():
    traj = arcs([0.0, -0.05])
    offsets = np.array([[-300.0, 200.0]])
    keep = np.ones(2, dtype=bool)
    hazard = np.array([30.0, 120.0])  # straight on runs 30 m past an obstacle's edge, the turn 120 m
    assert cost.formation_window(traj, offsets, np.array([11.0]), keep, hazard, STEP, clear=50.0).tolist() == [True, True]
    far = np.array([80.0, 120.0])  # 80 m is clear enough: the formation holds the leader to the straight
    assert cost.formation_window(traj, offsets, np.array([11.0]), keep, far, STEP, clear=50.0).tolist() == [True, False]


def test_the_hull_keeps_the_corners_only():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [1.0, 1.0], [1.0, 0.0]])
    assert sorted(cost.hull(square).tolist()) == [0, 1, 2, 3]  # the centre and an edge's midpoint are not corners
    assert sorted(cost.hull(square[:2]).tolist()) == [0, 1]
    assert sorted(cost.hull(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])).tolist()) == [0, 2]


def test_the_window_over_the_hull_is_the_window_over_every_slot():
    # a V of 29 slots against rollouts turning either way at many rates, two top speeds
    rank, side = np.arange(29) // 2 + 1, np.where(np.arange(29) % 2, -1.0, 1.0)
    offsets = np.c_[-70.0 * rank * np.cos(0.7), 70.0 * side * rank * np.sin(0.7)]
    top = np.where(np.arange(29) < 10, 11.0, 10.0)
    traj = arcs(list(np.linspace(-0.03, 0.03, 13)))
    every = np.maximum(cost.slot_speeds(traj, offsets, STEP) - top, 0.0).max(axis=(1, 2))
    keep = np.ones(len(traj), dtype=bool)
    kept = cost.formation_window(traj, offsets, top, keep, np.full(len(traj), 200.0), STEP, slack=0.5)
    assert kept.tolist() == (every <= every.min() + 0.5).tolist()
    assert 0 < kept.sum() < len(traj)

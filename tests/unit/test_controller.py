"""The control set, the cost terms and the formation layer against hand-computed numbers."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.core.params import PD, Controller, Slot, Task, VesselModel
from vessel_agent import control_set, cost, formation

P = VesselModel()
C = Controller()


def test_control_set_size_of_table_1():
    # eq. 7 counts (2*5/1) x (2*400/100) = 80 intervals; with both ends 11 x 9 = 99 values
    cmds = control_set.candidates(0.0, 2000.0, P, C, 1.0)
    assert cmds.shape == (99, 2)
    assert len(np.unique(cmds[:, 0])) == 11 and len(np.unique(cmds[:, 1])) == 9
    assert_allclose(np.unique(cmds[:, 1]), np.arange(1600.0, 2401.0, 100.0))


def test_control_set_is_clipped_to_the_actuator_ranges():
    # eq. 6: at n = 0 only 0..400 r/min remain (5 values); at delta = 28 deg only up to 30 deg
    assert control_set.candidates(0.0, 0.0, P, C, 1.0).shape == (55, 2)
    cmds = control_set.candidates(math.radians(28.0), 2000.0, P, C, 1.0)
    assert np.degrees(cmds[:, 0]).max() == pytest.approx(30.0)
    assert len(np.unique(cmds[:, 0])) == 8  # 23..30 deg


def test_control_set_respects_a_lowered_thrust_limit():
    cmds = control_set.candidates(0.0, 3600.0, P, C, 1.0, n_max=3000.0)
    assert cmds[:, 1].max() == 3000.0


def test_normalise_divides_by_the_sum_of_kept_candidates():
    term = np.array([1.0, 2.0, 3.0, 4.0])
    keep = np.array([True, True, True, False])
    # 1/6, 2/6, 3/6 over the kept ones
    assert_allclose(cost.normalise(term, keep)[:3], [1 / 6, 2 / 6, 3 / 6])


def test_normalise_guards_a_zero_sum():
    assert_allclose(cost.normalise(np.zeros(3), np.ones(3, dtype=bool)), 0.0)


def test_score_and_choose_pick_the_weighted_best():
    # two candidates: A better on f1, B better on f2; w2 = 2 makes B win
    terms = np.array([[3.0, 1.0], [50.0, 150.0], [0.5, 0.5], [9.0, 9.0]])
    keep = np.array([True, True])
    j = cost.score(terms, np.array([1.0, 2.0, 0.3, 2.0]), keep)
    # A: 1*0.75 + 2*0.25 + 0.3*0.5 + 2*0.5 = 2.4 ; B: 1*0.25 + 2*0.75 + 0.15 + 1.0 = 2.9
    assert_allclose(j, [2.4, 2.9])
    assert cost.choose(j, keep, terms[1], terms[3]) == (1, False)


def test_pruned_candidates_never_win():
    terms = np.array([[3.0, 1.0], [50.0, 150.0], [0.5, 0.5], [9.0, 9.0]])
    keep = np.array([True, False])
    j = cost.score(terms, np.ones(4), keep)
    # B would win on f2 (0.75 against 0.25) but is pruned: J = -inf
    assert j[1] == -np.inf
    assert cost.choose(j, keep, terms[1], terms[3]) == (0, False)


def test_fallback_when_everything_is_pruned_takes_the_safest_then_slowest():
    do, speed = np.array([5.0, 8.0, 8.0]), np.array([9.0, 7.0, 3.0])
    keep = np.zeros(3, dtype=bool)
    # do = 8 for candidates 1 and 2; the slower (3 m/s) wins
    assert cost.choose(np.full(3, -np.inf), keep, do, speed) == (2, True)


def test_stop_distance_prunes_fast_candidates_near_obstacles():
    traj = np.zeros((2, 2, 9))
    traj[:, -1, 3] = [2.0, 9.5]  # u at the end of the rollout
    # stop distances 4.2 m and 20.1 m against do = 10 m
    assert cost.admissible(traj, np.array([10.0, 10.0]), P).tolist() == [True, False]


def test_attainability_is_pi_when_heading_for_the_target():
    traj = np.zeros((2, 2, 9))
    traj[:, -1, 3] = 5.0
    traj[1, -1, 2] = math.pi / 2  # the second ends heading +y, target along +x
    f1 = cost.attainability(traj, np.array([100.0, 0.0]))
    assert_allclose(f1, [math.pi, math.pi / 2])


def test_stability_term():
    assert_allclose(cost.stability(np.array([[math.radians(10), 0.0]]), math.radians(30)), math.radians(20))


def test_slot_geometry_by_hand():
    # leader at (100, 200) heading +y (course 90 deg): i = (0, 1), j = (1, 0) (to starboard)
    # d = 120, beta = 55 deg: D = 120 cos55 i + 120 sin55 j = (98.298, 68.829) in (j, i) terms
    # P_d = P_L - D = (100 - 98.298, 200 - 68.829) = (1.702, 131.171): astern, to port
    slot = Slot(120.0, math.radians(55.0), 1)
    assert_allclose(formation.slot_position(np.array([100.0, 200.0]), math.pi / 2, slot), [1.7018, 131.1708], atol=1e-3)


def test_sub_target_is_d_track_ahead_of_the_slot():
    # V_L = 9, horizon 15: d_track = 135 m ahead of the slot along i = +y
    slot = Slot(120.0, math.radians(55.0), 1)
    target = formation.sub_target(np.array([100.0, 200.0]), math.pi / 2, 9.0, slot, 15.0, 1.0, np.zeros(2), 20.0)
    assert_allclose(target, [1.7018, 131.1708 + 135.0], atol=1e-3)


def test_deformation_contracts_the_formation_to_a_line():
    # B = 0: priority 1 keeps d cos(beta) astern and moves onto the leader's track;
    # priority 2 goes to 2 d cos(beta) + d_i astern: 2 * 68.83 + 20 = 157.65 m
    s1 = Slot(120.0, math.radians(55.0), 1)
    s2 = Slot(120.0, math.radians(-55.0), 2)
    lead = np.array([0.0, 0.0])
    t1 = formation.sub_target(lead, math.pi / 2, 0.0, s1, 15.0, 0.0, np.zeros(2), 20.0)
    t2 = formation.sub_target(lead, math.pi / 2, 0.0, s2, 15.0, 0.0, np.zeros(2), 20.0)
    assert_allclose(t1, [0.0, -68.829], atol=1e-3)
    assert_allclose(t2, [0.0, -157.658], atol=1e-3)


def test_a_large_v_contracts_to_a_line_at_the_fleets_smallest_spacing():
    # fleet-10: slots 70 .. 350 m at +-40 deg; the line's unit is 70 cos40 = 53.62 m, so f08
    # (280 m, priority 8) goes to 8 * 53.62 = 428.99 m astern (+ d_i 20 m) at B = 0, not
    # eq. 17's 8 * 280 cos40 = 1716 m; at B = 1 it keeps 280 cos40 = 214.49 m
    slots = tuple(Slot(70.0 * (1 + k // 2), math.radians(40.0 if k % 2 == 0 else -40.0), k + 1) for k in range(9))
    f08 = slots[7]
    line = formation.line_distance(f08, slots)
    assert line == pytest.approx(428.99, abs=0.01)
    lead = np.array([0.0, 0.0])
    at_zero = formation.sub_target(lead, math.pi / 2, 0.0, f08, 15.0, 0.0, np.zeros(2), 20.0, line)
    at_one = formation.sub_target(lead, math.pi / 2, 0.0, f08, 15.0, 1.0, np.zeros(2), 20.0, line)
    assert_allclose(at_zero, [0.0, -448.99], atol=0.01)
    assert at_one[1] == pytest.approx(-214.49, abs=0.01)
    # the paper's equal slots: the same as eq. 17 (2 d cos(beta) + d_i for priority 2)
    s1, s2 = Slot(120.0, math.radians(55.0), 1), Slot(120.0, math.radians(-55.0), 2)
    t2 = formation.sub_target(lead, math.pi / 2, 0.0, s2, 15.0, 0.0, np.zeros(2), 20.0, formation.line_distance(s2, (s1, s2)))
    assert_allclose(t2, [0.0, -157.658], atol=1e-3)


def test_along_factor_agrees_with_the_paper_for_priorities_1_and_2():
    for b in (0.0, 0.3, 1.0):
        assert formation.along_factor(1, b) == 1.0
        assert formation.along_factor(2, b) == pytest.approx((2 - b) / (2 - 1))


def test_pd_correction_and_gate():
    pd = PD(kp=1.0, kd=0.3, max_correction=60.0, hazard_gate=0.9)
    # first call: no derivative; e = (10, -5) -> r = (10, -5)
    r, mem = formation.pd_correction(np.array([10.0, -5.0]), formation.PDState(), pd, 1.0)
    assert_allclose(r, [10.0, -5.0])
    # second: e = (20, -5): r = 20 + 0.3 * 10 = 23, -5
    r, mem = formation.pd_correction(np.array([20.0, -5.0]), mem, pd, 1.0)
    assert_allclose(r, [23.0, -5.0])
    # clamped at 60 m
    r, _ = formation.pd_correction(np.array([500.0, 0.0]), mem, pd, 1.0)
    assert r[0] == 60.0
    # hazard below the gate: off
    r, _ = formation.pd_correction(np.array([20.0, -5.0]), mem, pd, 0.5)
    assert_allclose(r, 0.0)


def test_leader_thrust_limit():
    # eq. 19-20: min(min(3200, 3500) + 500, 3700) = 3700 -> 3700; min(2000 + 500, 3700) = 2500
    assert formation.leader_rpm_limit([3200.0, 3500.0], 3700.0, 500.0) == 3700.0
    assert formation.leader_rpm_limit([2000.0, 3500.0], 3700.0, 500.0) == 2500.0
    assert formation.leader_rpm_limit([], 3700.0, 500.0) == 3700.0


def test_transition_is_linear_in_time():
    # eq. 21: a quarter of the way through [120, 140] is a quarter of the way there
    a, b = np.array([0.0, 0.0]), np.array([40.0, -20.0])
    assert_allclose(formation.transition(a, b, 125.0, 120.0, 140.0), [10.0, -5.0])
    assert_allclose(formation.transition(a, b, 100.0, 120.0, 140.0), a)
    assert_allclose(formation.transition(a, b, 150.0, 120.0, 140.0), b)


def test_active_slots_follow_the_tasks():
    base = Slot(120.0, math.radians(55.0), 1)
    new = Slot(120.0, math.radians(-55.0), 2)
    tasks = (Task(120.0, 20.0, {"f1": new}),)
    assert formation.active_slots("f1", base, tasks, 100.0)[:2] == (base, base)
    assert formation.active_slots("f1", base, tasks, 130.0) == (base, new, 120.0, 140.0)
    assert formation.active_slots("f1", base, tasks, 150.0)[:2] == (new, new)

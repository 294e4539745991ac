"""The COLREGs term f6 (vessel_agent.colregs): candidates that break the rule of the
situation score worse, weighted by the risk; off, it is not evaluated."""

import dataclasses
import math

import numpy as np
import pytest

from fleet.core import colregs as rules
from fleet.core.model import U, initial_state, rollout
from fleet.core.params import Colregs, Controller, VesselModel, Weights
from vessel_agent import cas, colregs

P = VesselModel()
S = Colregs()
PORT, STARBOARD, AHEAD = 0.2, -0.2, 0.0  # steering commands: + turns counter-clockwise, to port


def own(speed: float = 8.0) -> np.ndarray:
    state = initial_state(0.0, 0.0, 0.0)  # heading +x
    state[U], state[8] = speed, 3000.0
    return state


def batch(state: np.ndarray, deltas=(PORT, AHEAD, STARBOARD), rpm: float = 3000.0) -> tuple[np.ndarray, np.ndarray]:
    cmds = np.array([[d, rpm] for d in deltas])
    traj = rollout(state, cmds, P, 15.0, 0.5)
    return traj, np.linspace(0.0, 15.0, traj.shape[1])


def mover(x: float, y: float, course_deg: float, speed: float, radius: float = 20.0) -> np.ndarray:
    c = math.radians(course_deg)
    return np.array([x, y, radius, speed * math.cos(c), speed * math.sin(c)])


def test_head_on_a_port_turn_scores_worse_than_a_starboard_turn():
    target = mover(600.0, 5.0, 180.0, 8.0)
    assert colregs.situation(own(), target, 3.5, S)[0] == rules.HEAD_ON
    traj, times = batch(own())
    port, ahead, starboard = colregs.score(traj, times, target[None, :], 3.5, S)
    assert port < ahead < starboard <= 1.0
    assert starboard > 0.8 and port < 0.5  # the risk is near 1 (CPA 5 m in 37 s)


def test_give_way_crossing_ahead_of_the_bow_scores_worse_than_passing_astern():
    # a target on the starboard bow crossing from right to left (courses: 90 deg is +y)
    target = mover(300.0, -300.0, 90.0, 8.0)
    assert colregs.situation(own(), target, 3.5, S)[0] == rules.GIVE_WAY
    traj, times = batch(own(), deltas=(AHEAD, STARBOARD), rpm=3000.0)
    ahead, starboard = colregs.score(traj, times, target[None, :], 3.5, S)
    assert starboard > ahead  # turning to starboard passes astern of it
    # at full speed ahead own would cross its bow; slowing right down passes astern
    fast, slow = batch(own(), deltas=(AHEAD,), rpm=4000.0), batch(own(), deltas=(AHEAD,), rpm=1000.0)
    assert colregs.score(*slow, target[None, :], 3.5, S)[0] > colregs.score(*fast, target[None, :], 3.5, S)[0]


def test_stand_on_keeps_course_and_speed_until_the_cpa_is_near_then_never_turns_to_port():
    far = mover(700.0, 700.0, -90.0, 8.0)  # on the port bow, crossing to starboard, CPA ~ 88 s away
    kind, risk, t_cpa = colregs.situation(own(), far, 3.5, S)
    assert kind == rules.STAND_ON and risk > 0.0 and t_cpa > S.act_time
    traj, times = batch(own())
    port, ahead, starboard = colregs.score(traj, times, far[None, :], 3.5, S)
    assert ahead > port and ahead > starboard
    near = mover(90.0, 90.0, -90.0, 8.0)  # the same encounter 76 s on: 127 m apart, CPA ~ 11 s away
    kind, _, t_cpa = colregs.situation(own(), near, 3.5, S)
    assert kind == rules.STAND_ON and math.hypot(90.0, 90.0) < S.act_range
    port, ahead, starboard = colregs.score(traj, times, near[None, :], 3.5, S)
    assert port < ahead == starboard == pytest.approx(1.0)


def test_no_risk_no_cost():
    traj, times = batch(own())
    opening = mover(-300.0, 0.0, 180.0, 8.0)  # astern and going away
    wide = mover(600.0, 400.0, 180.0, 8.0)  # head-on courses, 400 m apart abeam
    still = mover(300.0, 0.0, 0.0, 0.0)  # a fixed circle is no ship
    assert colregs.score(traj, times, np.array([opening, wide, still]), 3.5, S).tolist() == [1.0, 1.0, 1.0]


def test_the_risk_grows_as_the_cpa_closes():
    risks = [colregs.situation(own(), mover(x, 10.0, 180.0, 8.0), 3.5, S)[1] for x in (2000.0, 1500.0, 1000.0, 500.0)]
    assert risks == sorted(risks) and risks[0] == 0.0 and risks[-1] > 0.7


def test_a_decision_with_the_term_on_turns_to_starboard_head_on():
    c = dataclasses.replace(Controller(), weights=dataclasses.replace(Controller().weights, colregs=2.0))
    target = mover(450.0, 10.0, 180.0, 8.0)  # nearly dead ahead, a little to port
    d_on = cas.decide(own(), (0.0, 3000.0), np.array([2000.0, 0.0]), target[None, :], [], P, c, 1.0)
    d_off = cas.decide(own(), (0.0, 3000.0), np.array([2000.0, 0.0]), target[None, :], [], P, Controller(), 1.0)
    assert d_on.command[0] < 0.0 <= d_off.command[0]  # on: starboard; off: the paper's J holds on
    assert d_on.terms["colregs"] > 0.9
    assert "colregs" not in d_off.terms


def test_the_term_is_off_by_default():
    assert Weights().colregs == 0.0


def test_a_target_keeps_the_situation_and_own_course_of_its_first_detection():
    target = mover(300.0, -300.0, 90.0, 8.0)  # give-way: on the starboard bow, crossing
    first = colregs.remember((), target[None, :], own(), 10.0)
    assert first[0].kind == rules.GIVE_WAY and first[0].course == pytest.approx(0.0)
    # 5 s later own has turned 60 deg to starboard and the target has moved on: the same ship
    turned = own()
    turned[2] = math.radians(-60.0)
    later = target.copy()
    later[1] += 5.0 * 8.0
    again = colregs.remember(first, later[None, :], turned, 15.0)
    assert again[0].kind == rules.GIVE_WAY and again[0].course == pytest.approx(0.0) and again[0].t == 15.0
    assert colregs.kind_of(turned, later) == rules.STAND_ON  # classified afresh: on the port bow now
    # a ship somewhere else is a new one, classified now
    other = colregs.remember(first, mover(-300.0, 900.0, -60.0, 8.0)[None, :], turned, 15.0)
    assert other[0].course == pytest.approx(math.radians(-60.0))


def test_against_the_remembered_course_a_give_way_vessel_that_has_turned_enough_pays_nothing_more():
    target = mover(300.0, -300.0, 90.0, 8.0)
    known = colregs.remember((), target[None, :], own(), 0.0)
    turned = own()
    turned[2] = math.radians(-35.0)  # already 35 deg to starboard of its course at detection
    traj, times = batch(turned, deltas=(AHEAD, PORT))
    hold, back = colregs.score(traj, times, target[None, :], 3.5, S, known)
    assert hold > back  # turning back to port, towards the old course, pays


def test_a_follower_holds_its_course_and_speed_for_the_riskiest_target_while_it_stands_on():
    stand_on = mover(700.0, 700.0, -90.0, 8.0)  # on the port bow, crossing to starboard: stand-on, CPA ~ 88 s
    known = colregs.remember((), stand_on[None, :], own(), 0.0)
    assert known[0].kind == rules.STAND_ON
    assert colregs.holding(known, stand_on[None, :], own(), 3.5, S) == known[0]
    reference = np.zeros((31, 2)) + [50.0, -80.0]  # a slot that has moved off to starboard
    aim, held = colregs.hold((stand_on[None, :], known), own(), 3.5, S, 15.0, np.array([60.0, -90.0]), reference)
    assert held[:, 1] == pytest.approx(0.0) and held[-1, 0] == pytest.approx(8.0 * 15.0)  # own course (+x), own speed
    assert aim[1] == pytest.approx(0.0) and aim[0] > held[-1, 0]
    # near enough to act for (rule 17 (b)): the slot again
    near = mover(90.0, 90.0, -90.0, 8.0)
    assert colregs.holding(colregs.remember((), near[None, :], own(), 0.0), near[None, :], own(), 3.5, S) is None
    # a riskier target own must keep out of the way of: the slot, and f6 decides
    give_way = mover(300.0, -300.0, 90.0, 8.0)
    both = np.array([stand_on, give_way])
    known2 = colregs.remember((), both, own(), 0.0)
    assert colregs.risks(own(), both, 3.5, S)[0].argmax() == 1
    assert colregs.holding(known2, both, own(), 3.5, S) is None
    a, ref = colregs.hold((both, known2), own(), 3.5, S, 15.0, np.array([60.0, -90.0]), reference)
    assert ref is reference and a.tolist() == [60.0, -90.0]

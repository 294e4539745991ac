"""A whole tick of one vessel (`vessel_agent.pilot.step`) against hand-computed numbers.

The default model: T(n) = 1.49445 (n/60)^2 N, u = T / d11 with d11 = 598.4, so the steady
speed at 3000 r/min is 1.49445 * 2500 / 598.4 = 6.2435 m/s; hull radius 7.02 / 2 = 3.51 m.
Frame (fleet.core.formation): i along the leader's course, j to its right; a slot
(d, beta) sits at P_L - d (cos(beta) i + sin(beta) j). For course 0, i = (1, 0), j = (0, -1).
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.core.model import initial_state, steady_surge
from fleet.core.params import Controller, Slot, Vessel, VesselModel
from fleet.core.report import Report
from vessel_agent import lead, pilot

P = VesselModel()
C = Controller()
PAPER = Controller(formation="paper")  # eq. 19-20's wait by thrust, eq. 21 as written
WAIT = Controller(lag_tolerance=15.0, wait_span=200.0)  # a wait whose linear stretch the numbers below cross
GOAL = (1000.0, 0.0)


def vessel(vid: str, role: str, slot: Slot | None = None, max_rpm: float | None = None) -> Vessel:
    return Vessel(vid, role, (0.0, 0.0), 0.0, P, goal=GOAL if role == "leader" else None, max_rpm=max_rpm, slot=slot)


def cruising(x: float, y: float, n: float) -> np.ndarray:
    """At (x, y), heading +x, at the steady speed of thruster speed n."""
    state = initial_state(x, y, 0.0)
    state[3] = steady_surge(n, P)
    state[8] = n
    return state


def report(
    vid: str, t: float, role: str, x: float, y: float, n: float = 0.0, speed: float = 0.0, arrived: bool = False
) -> Report:
    """A peer's report sent at t: at (x, y), course 0, planned straight on at `speed` for 15 s."""
    plan = np.stack([x + speed * 0.5 * np.arange(31), np.full(31, y)], axis=1)
    return Report(
        sender=vid, k=int(t), t=t, role=role, x=x, y=y, course=0.0, speed=speed, n=n, arrived=arrived, plan=plan, plan_step=0.5
    )


def leader_pilot(max_rpm: float | None = None, followers: tuple[Vessel, ...] = (), c: Controller = C) -> pilot.Pilot:
    lead = vessel("L", "leader", max_rpm=max_rpm)
    limit = max_rpm if max_rpm is not None else P.max_rpm
    return pilot.Pilot(lead, c, 1.0, fleet_goal=GOAL, fleet=(lead, *followers), leader_rpm=limit)


def snap(t: float, state: np.ndarray, role: str, reports=(), obstacles=None, live=()) -> pilot.Snapshot:
    obstacles = np.zeros((0, 5)) if obstacles is None else np.asarray(obstacles, dtype=float)
    return pilot.Snapshot(t, state, obstacles, {}, {r.sender: r for r in reports}, role, "L", frozenset(live))


def test_leader_alone_heading_for_its_goal_keeps_course_at_its_limit():
    # n_Lm = 3200; at n = 3000 the reachable speeds are 2600..3400, capped at 3200
    out, memory = pilot.step(leader_pilot(max_rpm=3200.0), snap(0.0, cruising(0.0, 0.0, 3000.0), "leader"), pilot.Memory())
    # nobody to wait for: the limit is the leader's own (eq. 20 with no follower)
    assert out.rpm_limit == 3200.0
    # the goal is dead ahead, no obstacle: rudder amidships, the most thrust allowed
    assert out.command == (0.0, 3200.0)
    assert out.target == GOAL
    assert (out.arrived, out.fallback, out.hazard, out.peer_modes) == (False, False, 1.0, {})
    assert memory.last_command == (0.0, 3200.0)
    # the plan runs straight along +x: y stays 0
    assert_allclose(out.plan[:, 1], 0.0, atol=1e-9)


def test_leader_at_full_thrust_without_a_limit():
    out, _ = pilot.step(leader_pilot(), snap(0.0, cruising(0.0, 0.0, 4000.0), "leader"), pilot.Memory())
    assert (out.rpm_limit, out.command) == (4000.0, (0.0, 4000.0))
    # 15 s at T(4000)/d11 = 6642.0 / 598.4 = 11.0996 m/s: 166.494 m
    assert out.plan[-1, 0] == pytest.approx(15.0 * 6642.0 / 598.4, abs=1e-3)


def test_leader_waits_for_a_lagging_follower_eq_19_20():
    # F1 slot (50 m, 0 deg): desired P_L - 50 i = (-50, 0). Reported at (-80, 0): 30 m astern,
    # more than lag_tolerance = 15 m, with n_F = 2000 r/min.
    # F2 slot (50 m, 90 deg): desired P_L - 50 j = (0, 50). At (-5, 50): 5 m astern, not lagging
    # (its n = 1000 is ignored). F3 (60 m, 0 deg) is 40 m astern but its report is 6 s old,
    # more than report_timeout = 5 s (its n = 500 is ignored). F4 slot (50 m, -90 deg): desired
    # P_L + 50 j = (0, -50); at (-20, -50) it lags 20 m too, at n = 2800.
    f1 = vessel("F1", "follower", Slot(50.0, 0.0, 1))
    f2 = vessel("F2", "follower", Slot(50.0, math.pi / 2, 2))
    f3 = vessel("F3", "follower", Slot(60.0, 0.0, 3))
    f4 = vessel("F4", "follower", Slot(50.0, -math.pi / 2, 4))
    reports = (
        report("F1", 9.0, "follower", -80.0, 0.0, n=2000.0),
        report("F2", 9.0, "follower", -5.0, 50.0, n=1000.0),
        report("F3", 4.0, "follower", -100.0, 0.0, n=500.0),
        report("F4", 9.0, "follower", -20.0, -50.0, n=2800.0),
    )
    p = leader_pilot(followers=(f1, f2, f3, f4), c=PAPER)
    s = snap(10.0, cruising(0.0, 0.0, 3000.0), "leader", reports, live=("L", "F1", "F2", "F3", "F4"))
    assert lead.lagging_followers(p, s) == [2000.0, 2800.0]
    out, _ = pilot.step(p, s, pilot.Memory())
    # min(min(n_F) + n_c, n_Lm) = min(min(2000, 2800) + 500, 4000) = 2500
    assert out.rpm_limit == 2500.0
    # candidates centre on min(3000, 2500): 2100..2500; the goal is dead ahead
    assert out.command == (0.0, 2500.0)


def test_leader_limit_is_its_own_when_that_is_lower():
    # min(2000 + 500, 2200) = 2200
    f1 = vessel("F1", "follower", Slot(50.0, 0.0, 1))
    p = leader_pilot(max_rpm=2200.0, followers=(f1,), c=PAPER)
    s = snap(10.0, cruising(0.0, 0.0, 2000.0), "leader", (report("F1", 9.0, "follower", -80.0, 0.0, n=2000.0),), live=("L", "F1"))
    assert pilot.step(p, s, pilot.Memory())[0].rpm_limit == 2200.0


def test_leader_waits_by_lag_and_stops_waiting_for_a_follower_that_makes_no_progress():
    # F1 slot (50 m, 0 deg): desired (-50, 0); reported at (-165, 0): 115 m astern. Past
    # lag_tolerance 15 m by 100 m of wait_span 200 m: speed share 1 - 100/200 = 0.5, so the
    # limit is 4000 sqrt(0.5) = 2828.4 r/min (steady surge grows with n^2).
    f1 = vessel("F1", "follower", Slot(50.0, 0.0, 1))
    p = leader_pilot(followers=(f1,), c=WAIT)
    lagging = (report("F1", 9.0, "follower", -165.0, 0.0, n=4000.0),)
    out, memory = pilot.step(p, snap(10.0, cruising(0.0, 0.0, 3000.0), "leader", lagging, live=("L", "F1")), pilot.Memory())
    assert out.rpm_limit == pytest.approx(4000.0 * math.sqrt(0.5))
    assert memory.progress == (("F1", 115.0, 10.0),)
    # 61 s later it is still 115 m astern: more than wait_timeout = 60 s without progress
    later = (report("F1", 70.0, "follower", -165.0, 0.0, n=4000.0),)
    out, _ = pilot.step(p, snap(71.0, cruising(0.0, 0.0, 3000.0), "leader", later, live=("L", "F1")), memory)
    assert out.rpm_limit == 4000.0


def test_leader_waits_again_for_a_follower_that_recovers_after_it_stopped_counting():
    # As above, F1 stopped counting at t = 71 s (115 m astern for 61 s). It then falls back to
    # 215 m (t = 100 s: still not counted, its worst lag since is kept), and at t = 130 s it is
    # 190 m astern: 25 m closed on that worst, more than RECOVERED (20 m), so it counts again:
    # 175 m past lag_tolerance of wait_span 200 m, share 1 - 175/200 = 0.125, floored at 0.5.
    f1 = vessel("F1", "follower", Slot(50.0, 0.0, 1))
    p = leader_pilot(followers=(f1,), c=WAIT)
    memory = pilot.Memory(progress=(("F1", 115.0, 10.0),))
    at = lambda t, x: snap(t, cruising(0.0, 0.0, 3000.0), "leader", (report("F1", t - 1.0, "follower", x, 0.0, n=4000.0),), live=("L", "F1"))  # noqa: E731
    out, memory = pilot.step(p, at(71.0, -165.0), memory)
    assert out.rpm_limit == 4000.0
    out, memory = pilot.step(p, at(100.0, -265.0), memory)
    assert out.rpm_limit == 4000.0 and memory.progress == (("F1", 215.0, 10.0),)
    out, memory = pilot.step(p, at(110.0, -250.0), memory)  # 15 m closed: not yet
    assert out.rpm_limit == 4000.0
    out, memory = pilot.step(p, at(130.0, -240.0), memory)
    assert memory.progress == (("F1", 190.0, 130.0),)
    assert out.rpm_limit == pytest.approx(4000.0 * math.sqrt(0.5))


def test_leader_stops_waiting_once_its_wait_budget_is_spent():
    # F1 115 m astern as above: speed share 0.5, so each 1 s tick gives up (1 - 0.5) * 1 s =
    # 0.5 s of arrival; after 29.5 s given up one more tick still waits (29.5 < 30, the
    # total becomes 30.0), and the tick after that the leader keeps its own limit.
    f1 = vessel("F1", "follower", Slot(50.0, 0.0, 1))
    p = leader_pilot(followers=(f1,), c=WAIT)
    lagging = (report("F1", 9.0, "follower", -165.0, 0.0, n=4000.0),)
    s = snap(10.0, cruising(0.0, 0.0, 3000.0), "leader", lagging, live=("L", "F1"))
    out, memory = pilot.step(p, s, pilot.Memory(waited=29.5))
    assert out.rpm_limit == pytest.approx(4000.0 * math.sqrt(0.5))
    assert memory.waited == pytest.approx(30.0)
    out, memory = pilot.step(p, s, memory)
    assert out.rpm_limit == 4000.0
    assert memory.waited == pytest.approx(30.0)


def test_a_wait_that_pays_in_open_water_is_free_of_the_budget():
    # The budget is spent (30 s). F1 is 115 m astern (speed share 0.5) and was 185 m astern
    # 10 s ago: it closes at 7 m/s, against the 11.1 - 6.2 = 4.9 m/s it could (its top speed
    # less the leader's at 3000 r/min), more than wait_closing (0.3) of that: the leader
    # waits, and the budget stays where it was. Closing at 0.5 m/s (from 120 m) it does not
    # pay, nor does it with a circle's edge 130 m off the leader (not open water).
    f1 = vessel("F1", "follower", Slot(50.0, 0.0, 1))
    p = leader_pilot(followers=(f1,), c=WAIT)
    lagging = (report("F1", 9.0, "follower", -165.0, 0.0, n=4000.0),)
    fast = pilot.Memory(waited=30.0, closing=(("F1", 185.0, 0.0, 0.0),))
    slow = pilot.Memory(waited=30.0, closing=(("F1", 120.0, 0.0, 0.0),))
    s = snap(10.0, cruising(0.0, 0.0, 3000.0), "leader", lagging, live=("L", "F1"))
    out, memory = pilot.step(p, s, fast)
    assert out.rpm_limit == pytest.approx(4000.0 * math.sqrt(0.5))
    assert memory.waited == 30.0 and memory.closing == (("F1", 115.0, 10.0, 7.0),)
    assert pilot.step(p, s, slow)[0].rpm_limit == 4000.0
    land = snap(10.0, cruising(0.0, 0.0, 3000.0), "leader", lagging, [[0.0, 150.0, 20.0, 0.0, 0.0]], live=("L", "F1"))
    assert pilot.step(p, land, fast)[0].rpm_limit == 4000.0


def follower_pilot(slot: Slot, c: Controller = C) -> pilot.Pilot:
    me = vessel("F", "follower", slot)
    return pilot.Pilot(me, c, 1.0, base_slot=slot, fleet_goal=GOAL, fleet=(vessel("L", "leader"), me), leader_rpm=4000.0)


def leader_at_100() -> Report:
    """The leader's report from t = 9 s: at (100, 0), course 0, planned at 5 m/s along +x."""
    return report("L", 9.0, "leader", 100.0, 0.0, n=3000.0, speed=5.0)


def test_follower_sub_target_in_open_water_eq_15_16():
    # Deciding at t = 10 s the report is 1 s old (fresh). Its plan, shifted by that age, puts
    # the leader at 100 + 5 * 1 = 105 now and, beyond the plan's 14 s, at constant velocity,
    # at 100 + 5 * 16 = 180 one horizon (15 s) ahead, course atan2(0, 5) = 0.
    # Slot (40 m, 30 deg, k = 1): desired = (105, 0) - 40 (cos 30 i + sin 30 j)
    #   = (105 - 34.641, 0 + 20) = (70.359, 20)
    slot = Slot(40.0, math.radians(30.0), 1)
    own = cruising(70.359 + 3.0, 20.0 - 2.0, 3000.0)
    out, memory = pilot.step(follower_pilot(slot), snap(10.0, own, "follower", (leader_at_100(),)), pilot.Memory())
    # error e = ((P - P_d).i, (P - P_d).j) = (3, -2 * -1) = (3, 2); first tick, no derivative:
    # r = kp e = (3, 2); open water, B = 1 >= the gate 0.9, so it applies (eq. 14)
    assert memory.pd.last_error == pytest.approx((3.0, 2.0), abs=1e-3)
    # d_si = 40 cos 30 + 3 = 37.641; d_sj = 1 * 40 sin 30 + 2 = 22
    # P_sub = (180, 0) - (37.641 i + 22 j) = (180 - 37.641, 0 + 22) = (142.359, 22)
    assert_allclose(out.target, [142.359, 22.0], atol=1e-3)
    assert out.hazard == 1.0
    assert out.peer_modes == {"L": "fresh"}
    assert out.rpm_limit == 4000.0  # only the leader is limited
    # the trail now holds the leader's reported (t, x, y)
    assert memory.trail == ((9.0, 100.0, 0.0),) and memory.trail_of == "L"


def test_follower_sub_target_deforms_near_an_obstacle_eq_17_18():
    # Slot (40 m, 60 deg, k = 2); leader as above: now (105, 0), ahead (180, 0).
    # desired = (105 - 40 cos 60, 0 + 40 sin 60) = (85, 34.641): the follower sits there (e = 0)
    # A circle r = 50 at (85, -115.359) is 150 - 50 = 100 m from the follower: Xi = 100/200 = 0.5.
    # The undeformed sub-target (180 - 20, 34.641) = (160, 34.641) is hypot(75, 150) - 50
    # = 117.705 m from it (Xi = 0.589), so B = min(0.5, 0.589) = 0.5 (< 0.9: the PD is off).
    slot = Slot(40.0, math.radians(60.0), 2)
    side = 40.0 * math.sin(math.radians(60.0))  # 34.641
    assert math.hypot(75.0, 150.0) - 50.0 == pytest.approx(117.705, abs=1e-3)
    own = cruising(85.0, side, 3000.0)
    obstacle = [[85.0, side - 150.0, 50.0, 0.0, 0.0]]
    out, _ = pilot.step(follower_pilot(slot), snap(10.0, own, "follower", (leader_at_100(),), obstacle), pilot.Memory())
    assert out.hazard == pytest.approx(0.5, abs=1e-9)
    # along: (1 + (2 - 1)(1 - 0.5)) * 40 cos 60 + (1 - 0.5) * 20 = 1.5 * 20 + 10 = 40
    # across: 0.5 * 40 sin 60 = 17.3205
    # P_sub = (180 - 40, 0 + 17.3205) = (140, 17.3205)
    assert_allclose(out.target, [140.0, 17.3205], atol=1e-3)


@pytest.mark.parametrize(
    ("ahead", "track", "paper"),
    [
        # the circle 170 m beyond the sub-target: 150 m from it, 225 m from the follower and its slot
        (170.0, 1.0, 150.0 / 200.0),
        # 80 m beyond: 60 m from the sub-target, 135 m from the follower and its slot
        (80.0, 60.0 / 140.0, 60.0 / 200.0),
    ],
)
def test_the_sub_target_deforms_the_formation_over_a_shorter_range(ahead, track, paper):
    # Slot (40 m, 60 deg, k = 2) as above: the follower at desired (85, 34.641), its undeformed
    # sub-target at (160, 34.641), one horizon ahead. A circle r = 20 straight ahead of it.
    # "paper": B = min(Xi at the follower, Xi at the sub-target over d_r = 200 m).
    # "track": B = min(Xi at the follower, at its slot, over d_r, and at the sub-target over
    # 0.7 d_r = 140 m): the look-ahead alone deforms the formation only within 140 m of it.
    slot = Slot(40.0, math.radians(60.0), 2)
    side = 40.0 * math.sin(math.radians(60.0))
    own = cruising(85.0, side, 3000.0)
    obstacle = [[160.0 + ahead, side, 20.0, 0.0, 0.0]]
    here = min((160.0 + ahead - 85.0 - 20.0) / 200.0, 1.0)  # the follower and its slot alike
    for c, expected in ((C, min(here, track)), (PAPER, min(here, paper))):
        out, _ = pilot.step(follower_pilot(slot, c), snap(10.0, own, "follower", (leader_at_100(),), obstacle), pilot.Memory())
        assert out.hazard == pytest.approx(expected, abs=1e-9), c.formation


def test_behind_land_the_reference_is_the_leaders_wake_run_along_at_its_speed():
    # Slot 50 m astern; the leader (as above) came along y = 0 from x = 0. The follower at
    # (0, -60) has a circle (r 20 at (60, -30)) between it and where its slot will be, so
    # f5 holds it to the wake instead: from the trail point nearest to it, (0, 0), along
    # the trail at max(5, WAKE_SPEED = 6) m/s, up to the trail's newest point (100, 0).
    slot = Slot(50.0, 0.0, 1)
    p = follower_pilot(slot)
    own = cruising(0.0, -60.0, 3000.0)
    s = snap(10.0, own, "follower", (leader_at_100(),), [[60.0, -30.0, 20.0, 0.0, 0.0]])
    memory = pilot.Memory(trail=((0.0, 0.0, 0.0), (5.0, 50.0, 0.0), (9.0, 100.0, 0.0)), trail_of="L")
    est = pilot.leader_estimate(s, p.controller, p.interval)
    ref = pilot.follower_reference(p, s, s.obstacles, memory, np.zeros(2), 1.0, False, est)
    at = np.linspace(0.0, 15.0, 31)
    assert_allclose(ref, np.stack([np.minimum(6.0 * at, 100.0), np.zeros(31)], axis=1))
    # in open water it is the slot's own track, which runs on past the trail
    clear = snap(10.0, own, "follower", (leader_at_100(),))
    assert pilot.follower_reference(p, clear, clear.obstacles, memory, np.zeros(2), 1.0, False, est)[-1, 0] > 100.0


def test_follower_at_its_slot_when_the_leader_has_arrived_stops():
    # the leader reports arrived: the slot itself is the end area, (105 - 40, 0) = (65, 0)
    slot = Slot(40.0, 0.0, 1)
    done = report("L", 9.0, "leader", 100.0, 0.0, speed=5.0, arrived=True)
    own = cruising(65.0 + 10.0, 0.0, 1000.0)  # 10 m from the slot, inside goal_radius = 30
    out, memory = pilot.step(follower_pilot(slot), snap(10.0, own, "follower", (done,)), pilot.Memory())
    assert_allclose(out.target, [65.0, 0.0], atol=1e-9)
    # arrived: thruster to zero, rudder amidships
    assert (out.arrived, out.command, memory.arrived) == (True, (0.0, 0.0), True)


def test_follower_without_a_leader_estimate_holds_its_position():
    # no report and no contact of the leader: the target is where the follower is, B = 1
    slot = Slot(40.0, 0.0, 1)
    out, _ = pilot.step(follower_pilot(slot), snap(10.0, cruising(12.0, -7.0, 2000.0), "follower"), pilot.Memory())
    assert out.target == (12.0, -7.0)
    assert out.hazard == 1.0


def test_leader_arrives_inside_the_goal_radius():
    # 20 m short of the goal (< goal_radius 30 m): arrived, thruster to zero
    out, memory = pilot.step(leader_pilot(), snap(0.0, cruising(980.0, 0.0, 2000.0), "leader"), pilot.Memory())
    assert (out.arrived, out.command, memory.last_command) == (True, (0.0, 0.0), (0.0, 0.0))

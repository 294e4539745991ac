"""One CAS decision (`vessel_agent.cas.decide`, eq. 5-11) against hand-computed numbers.

Numbers used throughout, for the default `VesselModel` (Table 1):
thrust T(n) = 0.9 * 1025 * (n/60)^2 * 0.3^4 * 0.2 = 1.49445 (n/60)^2 N, so
T(4000) = 1.49445 * 4444.44 = 6642.0 N and u = T / d11 = 6642.0 / 598.4 = 11.0996 m/s;
the hull radius is 7.02 / 2 = 3.51 m; the stop distance (eq. 9) is V m11 / (2 d11) = 2.1140 V.
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.core.model import initial_state, steady_surge
from fleet.core.params import Controller, VesselModel
from vessel_agent import cas

P = VesselModel()
C = Controller()
NO_OBSTACLES = np.zeros((0, 5))
FAR_AHEAD = np.array([1000.0, 0.0])
U_FULL = 6642.0 / 598.4  # T(4000) / d11 = 11.0996 m/s


def cruising(n: float = 4000.0) -> np.ndarray:
    """At (0, 0), heading +x, at the steady surge speed of thruster speed n, rudder amidships."""
    state = initial_state(0.0, 0.0, 0.0)
    state[3] = steady_surge(n, P)
    state[8] = n
    return state


def decide(state, last, target=FAR_AHEAD, obstacles=NO_OBSTACLES, c=C, interval=1.0, n_max=None):
    return cas.decide(state, last, target, obstacles, [], P, c, interval, n_max)


def test_steady_speed_at_full_thrust_is_t_over_d11():
    assert steady_surge(4000.0, P) == pytest.approx(U_FULL, rel=1e-12)
    assert U_FULL == pytest.approx(11.0996, abs=1e-4)


@pytest.mark.parametrize(
    ("last", "c", "interval", "n_max", "count"),
    [
        # Table 1: (2 * 5 deg/s * 1 s / 1 deg + 1) x (2 * 400 r/min/s * 1 s / 100 r/min + 1) = 11 x 9 = 99
        ((0.0, 2000.0), C, 1.0, None, 99),
        # coarser steps: (2 * 5 / 2.5 + 1) x (2 * 400 / 200 + 1) = 5 x 5 = 25
        ((0.0, 2000.0), Controller(delta_step=math.radians(2.5), rpm_step=200.0), 1.0, None, 25),
        # half the interval: (2 * 5 * 0.5 / 1 + 1) x (2 * 400 * 0.5 / 100 + 1) = 5 x 5 = 25
        ((0.0, 2000.0), C, 0.5, None, 25),
        # n = 200: -200..600 clipped at 0 leaves 0..600, 7 speeds; 11 x 7 = 77
        ((0.0, 200.0), C, 1.0, None, 77),
        # at full thrust only 3600..4000 remain: 11 x 5 = 55
        ((0.0, 4000.0), C, 1.0, None, 55),
        # limit n_max = 3000 below n = 3500: centred on 3000, 2600..3000, 11 x 5 = 55
        ((0.0, 3500.0), C, 1.0, 3000.0, 55),
    ],
)
def test_candidate_count_of_eq_7(last, c, interval, n_max, count):
    state = cruising(last[1])
    assert decide(state, last, c=c, interval=interval, n_max=n_max).candidates == count


def test_open_water_target_dead_ahead_keeps_course_at_full_thrust():
    d = decide(cruising(4000.0), (0.0, 4000.0))
    # no obstacle: every f2 = d_r = 200 and nothing is pruned; delta = 0 is the only candidate
    # with theta = 0 (f1 = pi) and the largest f3 = 30 deg = 0.5236 rad; n = 4000 the fastest
    assert d.command == (0.0, 4000.0)
    assert (d.candidates, d.pruned, d.fallback) == (55, 0, False)
    # f4: already at u = T(4000)/d11 with the thruster held there, the speed stays 11.0996 m/s
    assert_allclose(
        [d.terms[n] for n in ("attainability", "safety", "stability", "rapidity")],
        [math.pi, 200.0, math.radians(30.0), U_FULL],
        rtol=1e-6,
    )
    # plan: 31 points 0.5 s apart; 15 s * 11.0996 m/s = 166.494 m straight along +x
    assert d.plan.shape == (31, 2) and d.plan_step == 0.5
    assert_allclose(d.plan[-1], [15.0 * U_FULL, 0.0], atol=1e-3)


def test_thrust_limit_caps_the_chosen_speed():
    # n_max = 3000 < 3400 (= 3000 + 400 reachable): the best candidate stops at the limit
    d = decide(cruising(3000.0), (0.0, 3000.0), n_max=3000.0)
    assert d.command == (0.0, 3000.0)


def test_obstacle_to_port_of_the_track_turns_to_starboard():
    # circle r = 30 at (200, 15). Straight on at full thrust the vessel reaches x = 166.494 m;
    # its least edge gap is hypot(200 - 166.494, 15) - 30 - 3.51 = 36.711 - 33.51 = 3.20 m,
    # below the stop distance 2.114 * 11.0996 = 23.46 m: eq. 9 prunes it
    assert math.hypot(200.0 - 15.0 * U_FULL, 15.0) - 33.51 == pytest.approx(3.20, abs=0.01)
    assert 2.114 * U_FULL > 3.21
    port = decide(cruising(), (0.0, 4000.0), obstacles=np.array([[200.0, 15.0, 30.0, 0.0, 0.0]]))
    assert port.pruned >= 1 and not port.fallback
    # psi grows with +delta (yaw_sign +1): away from a circle at +y means delta < 0, here the
    # full 5 deg a second, which leaves f3 = 30 - 5 = 25 deg
    assert port.command[0] == pytest.approx(-math.radians(5.0))
    assert port.terms["stability"] == pytest.approx(math.radians(25.0))
    assert port.plan[-1, 1] < 0.0
    # the chosen plan's least edge gap is positive (it clears the circle) and is its do
    gap = np.hypot(port.plan[:, 0] - 200.0, port.plan[:, 1] - 15.0).min() - 30.0 - 3.51
    assert gap > 0.0
    assert port.do == pytest.approx(gap, abs=1e-9)


def test_mirrored_obstacle_mirrors_the_choice():
    # the same circle at (200, -15): the problem is the mirror image in y, so is the answer
    port = decide(cruising(), (0.0, 4000.0), obstacles=np.array([[200.0, 15.0, 30.0, 0.0, 0.0]]))
    starboard = decide(cruising(), (0.0, 4000.0), obstacles=np.array([[200.0, -15.0, 30.0, 0.0, 0.0]]))
    assert starboard.command[0] == pytest.approx(-port.command[0])
    assert starboard.command[1] == port.command[1]
    assert_allclose(starboard.plan * [1.0, -1.0], port.plan, atol=1e-9)
    assert starboard.do == pytest.approx(port.do)


def test_obstacle_dead_ahead_steers_off_the_line():
    # circle r = 30 at (200, 0): straight on, the edge gap ends at 200 - 30 - 166.494 - 3.51
    # = -0.004 m (a touch), so delta = 0 at full thrust is pruned; the choice turns off
    assert 200.0 - 30.0 - 15.0 * U_FULL - 3.51 == pytest.approx(-0.004, abs=1e-3)
    d = decide(cruising(), (0.0, 4000.0), obstacles=np.array([[200.0, 0.0, 30.0, 0.0, 0.0]]))
    assert abs(d.command[0]) == pytest.approx(math.radians(5.0))
    assert d.do > 0.0 and not d.fallback
    # f1 < pi: the turned course no longer points at the target
    assert d.terms["attainability"] < math.pi - 0.5


def test_fallback_when_every_candidate_is_pruned_at_rest():
    # at rest, inside a circle r = 1 centred on the vessel: at t = 0 every rollout's edge gap
    # is 0 - 1 - 3.51 = -4.51 m, and no stop distance (>= 0) fits in a negative do (eq. 9).
    # The fallback takes the largest do (all tie at -4.51, the rollouts only move away) and
    # then the lowest speed: n = 0 leaves the hull at rest, V = 0, whatever the rudder.
    d = decide(initial_state(0.0, 0.0, 0.0), (0.0, 0.0), obstacles=np.array([[0.0, 0.0, 1.0, 0.0, 0.0]]))
    assert d.fallback
    # 11 deltas x (0..400 r/min: 5 speeds) = 55, all pruned
    assert (d.candidates, d.pruned) == (55, 55)
    assert d.command[1] == 0.0
    assert d.do == pytest.approx(-4.51)
    assert d.terms["rapidity"] == 0.0


def test_fallback_at_full_speed_close_ahead():
    # circle r = 30 at (45, 0): the edge is 45 - 30 - 3.51 = 11.49 m away at t = 0, so every
    # do <= 11.49 m; every candidate keeps n >= 3600, whose steady speed is
    # 1.49445 * 60^2 / 598.4 = 8.99 m/s, stop distance >= 2.114 * 8.99 = 19.0 m > 11.49: all pruned
    assert 1.49445 * 60.0**2 / 598.4 * 2.114 > 45.0 - 33.51
    d = decide(cruising(), (0.0, 4000.0), obstacles=np.array([[45.0, 0.0, 30.0, 0.0, 0.0]]))
    assert d.fallback
    assert (d.candidates, d.pruned) == (55, 55)
    assert d.do <= 45.0 - 33.51


def _peer(name: str, start: tuple[float, float], velocity: tuple[float, float], age: float = 1.0) -> cas.Peer:
    times = np.arange(31) * 0.5 - age
    track = np.asarray(start) + np.outer(times + age, velocity)
    return cas.Peer(name, times, track, 3.51 + C.peer_margin)


@pytest.mark.parametrize("c", [C, Controller(peer_range=400.0)], ids=["shipped", "peer_range beyond d_r"])
def test_peers_out_of_reach_change_nothing_and_are_not_looked_at(c, monkeypatch):
    """`cas.near_peers`: a decision with every peer and one with only those in reach are the
    same to the last bit, also where a far peer would read less than d_r (peer_range > d_r)."""
    near = [_peer("close", (60.0, 40.0), (5.0, -2.0)), _peer("abeam", (0.0, -150.0), (9.0, 0.0))]
    far = [_peer(f"far{i}", (2000.0 + 300 * i, 1500.0), (-9.0, 0.0)) for i in range(6)]
    state, last = cruising(3500.0), (0.0, 3500.0)
    reach = 1.2 * steady_surge(P.max_rpm, P) * c.horizon + 10.0 + c.safety_range + P.length / 2
    assert [p.id for p in cas.near_peers(near + far, state[:2], reach, c.horizon)] == ["close", "abeam"]
    # a peer far away now but sailing past the plan's end towards the vessel is kept
    inbound = _peer("inbound", (900.0, 0.0), (-30.0, 0.0), age=6.0)
    assert [p.id for p in cas.near_peers(far + [inbound], state[:2], reach, c.horizon)] == ["inbound"]
    assert [p.id for p in cas.near_peers(far, state[:2], reach, c.horizon)] == ["far0"]  # the nearest stays
    for peers in (near + far, far):
        kept = cas.decide(state, last, FAR_AHEAD, NO_OBSTACLES, peers, P, c, 1.0)
        with monkeypatch.context() as m:
            m.setattr(cas, "near_peers", lambda peers, *_: peers)  # the decision as before: every peer
            every = cas.decide(state, last, FAR_AHEAD, NO_OBSTACLES, peers, P, c, 1.0)
        assert every.command == kept.command and every.terms == kept.terms and every.pruned == kept.pruned
        assert np.array_equal(every.plan, kept.plan)

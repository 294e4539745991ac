"""Several formations in one sea (issue 15): parsing, election, whom a vessel follows and avoids, the referee."""

from __future__ import annotations

import numpy as np

from fleet.config.scenario import loads
from fleet.core import groups
from fleet.core.model import initial_state
from fleet.core.params import DEFAULT_FORMATION
from fleet.core.report import Report
from tests.unit.config.cases import BASE
from vessel_agent import cas, pilot
from vessel_agent import groups as agent_groups
from world_sim.world import World

TWO = """\
[[vessels]]
id = "a"
formation = "north"
role = "leader"
start = [0.0, 0.0]
goal = [0.0, 1500.0]

[[vessels]]
id = "a1"
formation = "north"
role = "follower"
start = [-98.0, -69.0]
slot = { distance = 120.0, angle_deg = 55.0, priority = 1 }

[[vessels]]
id = "a2"
formation = "north"
role = "follower"
start = [98.0, -69.0]
slot = { distance = 120.0, angle_deg = -55.0, priority = 2 }

[[vessels]]
id = "b"
formation = "south"
role = "leader"
start = [600.0, 1500.0]
heading_deg = -90.0
goal = [600.0, 0.0]

[[vessels]]
id = "b1"
formation = "south"
role = "follower"
start = [698.0, 1569.0]
heading_deg = -90.0
slot = { distance = 120.0, angle_deg = 55.0, priority = 1 }
"""


def test_a_scenario_without_formation_keys_is_one_formation():
    s = loads(BASE)
    assert {v.formation for v in s.vessels} == {DEFAULT_FORMATION}
    assert groups.names(s.vessels) == (DEFAULT_FORMATION,)
    assert groups.leader_of(s.vessels, DEFAULT_FORMATION) == s.leader


def test_formations_are_read_and_slots_may_repeat_across_them():
    s = loads(TWO)  # b1 has a1's slot: around another leader, so no clash
    assert groups.names(s.vessels) == ("north", "south")
    assert [v.id for v in groups.members(s.vessels, "south")] == ["b", "b1"]
    assert [v.id for v in groups.crew(s.vessels, "a2")] == ["a", "a1", "a2"]
    assert groups.leader_of(s.vessels, "south").id == "b"


def test_each_formation_elects_within_itself():
    s = loads(TWO)
    everyone = [v.id for v in s.vessels]
    assert groups.elect(s.vessels, everyone) == {"north": "a", "south": "b"}
    # north's leader gone: its priority-1 follower leads it, not south's live leader
    assert groups.elect(s.vessels, ["a1", "a2", "b", "b1"]) == {"north": "a1", "south": "b"}
    # south wholly gone but for its follower: it leads its formation of one; north untouched
    assert groups.elect(s.vessels, ["a", "a1", "a2", "b1"]) == {"north": "a", "south": "b1"}
    assert groups.elect(s.vessels, ["a", "a1", "a2"])["south"] is None


def test_a_pilot_knows_its_own_formation_and_the_others_as_traffic():
    s = loads(TWO)
    p = pilot.Pilot.from_scenario(s, "b1")
    assert [v.id for v in p.fleet] == ["b", "b1"]
    assert p.traffic_ids == frozenset({"a", "a1", "a2"})
    assert p.fleet_goal == (600.0, 0.0)  # its own leader's goal, for a failover


def report(sender: str, role: str, x: float, y: float, course: float = 0.0) -> Report:
    plan = np.array([[x + 5.0 * k * np.cos(course), y + 5.0 * k * np.sin(course)] for k in range(31)])
    return Report(sender=sender, k=9, t=9.0, role=role, x=x, y=y, course=course, speed=10.0, n=3000.0, arrived=False, plan=plan, plan_step=0.5)


def snapshot(role: str, leader: str, reports: dict[str, Report], live: frozenset[str]) -> pilot.Snapshot:
    return pilot.Snapshot(10.0, initial_state(0.0, 0.0, np.pi / 2), np.zeros((0, 5)), {}, reports, role, leader, live)


def test_the_leader_avoids_traffic_but_leaves_its_own_followers_to_them():
    s = loads(TWO)
    p = pilot.Pilot.from_scenario(s, "a")
    reports = {"a1": report("a1", "follower", -98.0, -69.0), "b": report("b", "leader", 0.0, 100.0), "b1": report("b1", "follower", 90.0, 160.0)}
    live = frozenset({"a", "a1", "a2", "b", "b1"})
    peers, traffic, modes = agent_groups.others(p, snapshot("leader", "a", reports, live))
    assert peers == []  # its own live follower avoids it, not the other way round
    assert [t.id for t in traffic] == ["b", "b1"]
    assert modes == {"a1": "fresh", "b": "fresh", "b1": "fresh"}


def test_a_follower_has_its_own_peers_and_the_other_formation_as_traffic():
    s = loads(TWO)
    p = pilot.Pilot.from_scenario(s, "a1")
    reports = {"a": report("a", "leader", 0.0, 50.0), "a2": report("a2", "follower", 98.0, -69.0), "b": report("b", "leader", 0.0, 100.0)}
    peers, traffic, _ = agent_groups.others(p, snapshot("follower", "a", reports, frozenset({"a", "a1", "a2", "b"})))
    assert [x.id for x in peers] == ["a", "a2"]
    assert [x.id for x in traffic] == ["b"]


def test_traffic_ahead_changes_the_decision_and_none_changes_nothing():
    s = loads(TWO)
    v, c = s.vessel("a"), s.controller
    state = initial_state(0.0, 0.0, np.pi / 2)
    state[3] = 8.0  # under way, +y
    args = (state, (0.0, 3000.0), np.array([0.0, 1500.0]), np.zeros((0, 5)), [], v.model, c, 1.0)
    plain = cas.decide(*args)
    empty = cas.decide(*args, traffic=[])
    assert empty.command == plain.command and np.array_equal(empty.plan, plain.plan) and empty.terms == plain.terms
    # a vessel of another formation coming down the leader's line, head-on
    times = np.arange(31) * 0.5
    track = np.stack([np.zeros(31), 140.0 - 9.0 * times], axis=1)
    ship = cas.Peer("b", times, track, v.model.length / 2.0 + c.peer_margin)
    dodged = cas.decide(*args, traffic=[ship])
    assert dodged.command != plain.command
    assert dodged.terms["safety"] < plain.terms["safety"]
    # far traffic is not even looked at: the same decision as with none
    far = cas.Peer("b", times, track + np.array([3000.0, 0.0]), ship.radius)
    assert cas.decide(*args, traffic=[far]).command == plain.command
    assert cas.near_traffic([ship, far], state[:2], 400.0) == [ship]


def test_the_referee_measures_each_follower_against_its_own_leader():
    s = loads(TWO)
    w = World(s)
    assert w.leaders == {"north": "a", "south": "b"}
    b1 = w.desired("b1")
    # south sails -y: b1's slot is astern (+y) of b and to its port (+x), whatever a does
    lead = np.array(s.vessel("b").start)
    assert abs(np.hypot(*(b1 - lead)) - 120.0) < 1e-9
    assert b1[1] > lead[1] and b1[0] > lead[0]
    w.leaders["north"] = "a1"  # a failover in north moves north's slots, not south's
    assert np.allclose(w.desired("b1"), b1)
    assert w.desired("a1") is None

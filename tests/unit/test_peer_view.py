"""What a vessel knows of a peer: fresh, stale, contact, none (`vessel_agent.pilot.peer_view`),
which peers a tick avoids (`pilot.step`), and which report the agent's snapshot hands over
(`vessel_agent.node.Agent.snapshot`), all against hand-computed positions.

Default controller: horizon 15 s, interval 1 s, so a report is fresh up to 1.5 * 1 = 1.5 s
old and stale up to 15 s old; a peer is avoided with radius 7.02 / 2 + 10 = 13.51 m.
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.core import geometry
from fleet.core.model import initial_state
from fleet.core.params import Comms, Controller, Run, Scenario, Slot, Vessel, VesselModel
from fleet.core.report import Report
from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus
from vessel_agent import pilot
from vessel_agent.node import Agent

P = VesselModel()
C = Controller()
RADIUS = 7.02 / 2.0 + 10.0  # 13.51 m


def plan_along_x(x0: float, y0: float, speed: float, count: int = 31, step: float = 0.5) -> np.ndarray:
    """`count` positions `step` s apart from (x0, y0) along +x at `speed` m/s: (count, 2)."""
    return np.stack([x0 + speed * step * np.arange(count), np.full(count, y0)], axis=1)


def report(t: float, x: float = 100.0, y: float = 0.0, speed: float = 5.0, vid: str = "F") -> Report:
    return Report(
        sender=vid, k=int(t), t=t, role="follower", x=x, y=y, course=0.0, speed=speed, n=2000.0, arrived=False,
        plan=plan_along_x(x, y, speed), plan_step=0.5,
    )


def contact(vid: str = "F") -> pilot.Contact:
    """Seen at (50, -20), course 90 deg (+y), 4 m/s."""
    return pilot.Contact(vid, 50.0, -20.0, math.pi / 2, 4.0)


def test_fresh_report_is_its_plan_shifted_by_its_age():
    # sent at 9 s, now 10 s: age 1 <= 1.5 s
    mode, times, track = pilot.peer_view(report(9.0), contact(), 10.0, C, 1.0)
    assert mode == "fresh"
    # plan point j was for 9 + 0.5 j s, i.e. 0.5 j - 1 s from now: -1.0, -0.5, 0.0, ..., 14.0
    assert_allclose(times[[0, 2, -1]], [-1.0, 0.0, 14.0])
    assert track is not None and track.shape == (31, 2)
    # now: 100 + 5 * 1 = 105; 15 s ahead, one second past the plan's end at 5 m/s: 100 + 5 * 16 = 180
    at = geometry.resample_track(times, track, np.array([0.0, 7.0, 15.0]))
    assert_allclose(at, [[105.0, 0.0], [140.0, 0.0], [180.0, 0.0]])


def test_fresh_up_to_one_and_a_half_intervals():
    assert pilot.peer_view(report(8.5), None, 10.0, C, 1.0)[0] == "fresh"  # age 1.5 = 1.5 * 1
    assert pilot.peer_view(report(8.4), None, 10.0, C, 1.0)[0] == "stale"  # age 1.6
    # with 2 s ticks, fresh up to 3 s
    assert pilot.peer_view(report(7.0), None, 10.0, C, 2.0)[0] == "fresh"


def test_stale_report_within_the_horizon_extends_at_constant_velocity():
    # sent at 4 s, now 10 s: age 6 s, 1.5 < 6 <= 15
    mode, times, track = pilot.peer_view(report(4.0), contact(), 10.0, C, 1.0)
    assert mode == "stale"
    assert_allclose(times[[0, -1]], [-6.0, 9.0])  # 0 - 6 and 15 - 6
    # now: 100 + 5 * 6 = 130; at 15 s, 6 s past the plan's end: 100 + 5 * 21 = 205
    at = geometry.resample_track(times, track, np.array([0.0, 9.0, 15.0]))
    assert_allclose(at, [[130.0, 0.0], [175.0, 0.0], [205.0, 0.0]])


def test_report_exactly_one_horizon_old_is_still_stale():
    # age 15 = horizon: the plan's last point, for 0.5 * 30 - 15 = 0 s from now, is where the
    # peer is now: 100 + 5 * 15 = 175
    mode, times, track = pilot.peer_view(report(-5.0), None, 10.0, C, 1.0)
    assert mode == "stale"
    assert_allclose(geometry.resample_track(times, track, np.array([0.0])), [[175.0, 0.0]])


def test_contact_when_the_report_is_older_than_the_horizon():
    # age 16 > 15: the report is ignored; the contact (50, -20), 4 m/s along +y, is held for
    # 15 s: it ends at (50, -20 + 4 * 15) = (50, 40)
    mode, times, track = pilot.peer_view(report(-6.0), contact(), 10.0, C, 1.0)
    assert mode == "contact"
    assert_allclose(times, [0.0, 15.0])
    assert_allclose(track, [[50.0, -20.0], [50.0, 40.0]], atol=1e-12)
    # half way: (50, -20 + 4 * 7.5) = (50, 10)
    assert_allclose(geometry.resample_track(times, track, np.array([7.5])), [[50.0, 10.0]], atol=1e-12)


def test_contact_without_any_report():
    mode, _, track = pilot.peer_view(None, pilot.Contact("F", 0.0, 0.0, math.pi, 2.0), 10.0, C, 1.0)
    # course 180 deg at 2 m/s for 15 s: (-30, 0)
    assert mode == "contact"
    assert_allclose(track[-1], [-30.0, 0.0], atol=1e-12)


def test_none_without_report_or_contact():
    assert pilot.peer_view(None, None, 10.0, C, 1.0) == ("none", None, None)
    assert pilot.peer_view(report(-6.0), None, 10.0, C, 1.0) == ("none", None, None)  # too old, unseen


def peers_seen_by_decide(monkeypatch, role: str, reports: dict, contacts: dict, live=frozenset()):
    """Run one tick and return the modes and the peers handed to the CAS."""
    seen = {}
    real = pilot.decide

    def spy(*args, **kwargs):
        seen["peers"] = args[4]
        return real(*args, **kwargs)

    monkeypatch.setattr(pilot, "decide", spy)
    me = Vessel(
        "me",
        role,
        (0.0, 0.0),
        0.0,
        P,
        goal=(1000.0, 0.0) if role == "leader" else None,
        slot=None if role == "leader" else Slot(40.0, 0.0, 1),
    )
    p = pilot.Pilot(me, C, 1.0, base_slot=me.slot, fleet_goal=(1000.0, 0.0), fleet=(me,), leader_rpm=4000.0)
    snap = pilot.Snapshot(10.0, initial_state(0.0, 0.0, 0.0), np.zeros((0, 5)), contacts, reports, role, "L", frozenset(live))
    out, _ = pilot.step(p, snap, pilot.Memory())
    return out.peer_modes, seen["peers"]


def test_a_stale_peer_is_avoided_along_its_plan_and_as_a_contact(monkeypatch):
    modes, peers = peers_seen_by_decide(monkeypatch, "follower", {"F": report(4.0)}, {"F": contact()})
    assert modes == {"F": "stale"}
    assert [pr.id for pr in peers] == ["F", "F:contact"]
    assert all(pr.radius == pytest.approx(RADIUS) for pr in peers)
    assert_allclose(peers[0].times[[0, -1]], [-6.0, 9.0])
    assert_allclose(peers[1].track, [[50.0, -20.0], [50.0, 40.0]], atol=1e-12)


def test_a_fresh_peer_is_avoided_along_its_plan_only(monkeypatch):
    modes, peers = peers_seen_by_decide(monkeypatch, "follower", {"F": report(9.0)}, {"F": contact()})
    assert modes == {"F": "fresh"} and [pr.id for pr in peers] == ["F"]
    modes, peers = peers_seen_by_decide(monkeypatch, "follower", {}, {"G": contact("G")})
    assert modes == {"G": "contact"} and [pr.id for pr in peers] == ["G"]


def test_the_leader_avoids_only_peers_whose_agent_is_gone(monkeypatch):
    # F's agent is live (it avoids the leader itself); G's hull drifts with no agent
    reports = {"F": report(9.0, vid="F")}
    contacts = {"F": contact("F"), "G": contact("G")}
    modes, peers = peers_seen_by_decide(monkeypatch, "leader", reports, contacts, live={"me", "F"})
    assert modes == {"F": "fresh", "G": "contact"}
    assert [pr.id for pr in peers] == ["G"]


def agent_with_reports(latency: float) -> Agent:
    """Follower F's agent holding the leader's reports of ticks 0..5 (sent at t = k s)."""
    vessels = (
        Vessel("L", "leader", (0.0, 0.0), 0.0, P, goal=(1000.0, 0.0)),
        Vessel("F", "follower", (-40.0, 0.0), 0.0, P, slot=Slot(40.0, 0.0, 1)),
    )
    sc = Scenario(Run(), ((-500.0, 1500.0), (-500.0, 500.0)), P, C, vessels, comms=Comms(latency=latency))
    agent = Agent(MemoryBus(Hub(), "test"), sc, "F", "test")
    for k in range(6):
        agent.take(
            Report(
                sender="L", k=k, t=float(k), role="leader", x=10.0 * k, y=0.0, course=0.0, speed=10.0, n=3000.0,
                arrived=False, plan=plan_along_x(10.0 * k, 0.0, 10.0), plan_step=0.5,
            )
        )
    state = initial_state(-40.0, 0.0, 0.0)
    agent.states[5] = messages.State(
        sender="sim", k=5, t=5.0, vessel="F", x=state, contact_ids=("L",), contacts=np.array([[50.0, 0.0, 0.0, 10.0]])
    )
    agent.ticks[5] = messages.Tick(sender="sim", k=5, t=5.0, alive=("L", "F"))
    agent.obstacles[5] = messages.Obstacles(sender="sim", k=5, t=5.0, ids=(), circles=np.zeros((0, 5)))
    return agent


@pytest.mark.parametrize(
    ("latency", "tick", "mode"),
    [
        # deciding tick 5 at t = 5 s: reports of ticks <= 4 only; tick j is visible from j + L
        (0.0, 4, "fresh"),  # 4 + 0 <= 5: the last tick's report, 1 s old
        (1.0, 4, "fresh"),  # 4 + 1 = 5 <= 5: visible exactly L after it was sent
        (1.01, 3, "stale"),  # 4 + 1.01 > 5; 3 + 1.01 <= 5: tick 3, 2 s old
        (2.5, 2, "stale"),  # j + 2.5 <= 5 -> j <= 2
    ],
)
def test_the_snapshot_holds_the_newest_visible_report(latency, tick, mode):
    snap = agent_with_reports(latency).snapshot(5)
    got = snap.reports["L"]
    assert got.t == float(tick) and got.x == 10.0 * tick
    assert pilot.peer_view(got, snap.contacts.get("L"), snap.t, C, 1.0)[0] == mode
    # the radar contact as the simulator sent it: (50, 0), course 0, 10 m/s
    assert snap.contacts["L"] == pilot.Contact("L", 50.0, 0.0, 0.0, 10.0)
    assert (snap.role, snap.leader_id) == ("follower", "L")


def test_the_snapshot_has_no_report_when_none_is_visible_yet():
    # latency 6 s: tick 0 is visible from 6 s, after the decision at 5 s; the contact remains
    snap = agent_with_reports(6.0).snapshot(5)
    assert "L" not in snap.reports
    assert pilot.peer_view(None, snap.contacts["L"], snap.t, C, 1.0)[0] == "contact"

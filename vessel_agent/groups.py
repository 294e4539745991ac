"""Whom a vessel avoids, and how: its own formation's peers, and the traffic of every other formation.

A scenario may hold several formations (`fleet.core.groups`). A vessel's own formation's
vessels are its peers (sec. IV-C): internal obstacles that its followers avoid inside
`peer_range` only, and that a live leader leaves to them. The vessels of every other
formation are traffic: their reports arrive on the bus like any peer's and their predicted
tracks are known the same way (`vessel_agent.peers`: fresh, stale, contact), but they keep no
slot with this vessel, so everyone, whoever leads included, avoids them at their predicted
tracks at the full safety range d_r, like moving obstacles (`terms.TrafficClearance`).
A follower never takes another formation's leader for its own: `snap.leader_id` is elected
within its own formation (`vessel_agent.node`), and nothing here changes whom it follows.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vessel_agent.cas import Peer
from vessel_agent.peers import held, peer_view

if TYPE_CHECKING:
    from vessel_agent.pilot import Pilot, Snapshot


def others(pilot: Pilot, snap: Snapshot) -> tuple[list[Peer], list[Peer], dict[str, str]]:
    """The peers of its own formation, the traffic of the others (each as a predicted track
    and a radius), and how each was known (fresh, stale, contact, none), by id."""
    c, p = pilot.controller, pilot.vessel.model
    peers: list[Peer] = []
    traffic: list[Peer] = []
    modes: dict[str, str] = {}
    radius = p.length / 2.0 + c.peer_margin
    for pid in sorted(set(snap.reports) | set(snap.contacts)):
        mode, times, track = peer_view(snap.reports.get(pid), snap.contacts.get(pid), snap.t, c, pilot.interval)
        modes[pid] = mode
        contact = snap.contacts.get(pid)
        gone = bool(snap.live) and pid not in snap.live
        if gone and contact is not None:
            times, track = held(contact, c.horizon)  # its last plan is no one's any more
        ours = pid not in pilot.traffic_ids
        # The paper's leader leaves internal collision avoidance to its followers; a hull
        # whose agent is gone follows nobody, so the leader avoids it like any obstacle.
        # Traffic keeps no slot with anyone here: the leader avoids it as well.
        if ours and snap.role == "leader" and pid in snap.live:
            continue
        into = peers if ours else traffic
        if times is not None and track is not None:
            into.append(Peer(pid, times, track, radius))
        if mode == "stale" and contact is not None and not gone:
            # A stale plan may be wrong (the peer may have stopped): its radar contact, at
            # constant velocity, is avoided as well.
            _, ctimes, ctrack = peer_view(None, contact, snap.t, c, pilot.interval)
            into.append(Peer(f"{pid}:contact", ctimes, ctrack, radius))  # type: ignore[arg-type]
    return peers, traffic, modes

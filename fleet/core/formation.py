"""Formation geometry: where each slot is, how a slot change moves it, who leads (eq. 12-13, 21).

Shared by the vessels (who steer to their slots) and the simulator (who measures the
formation error E against them): the referee and the players use one definition of the slot.

Frame (docs/paper-notes.md): `i` is the unit vector along the leader's course and `j` the
one to its right, so that P_d = P_L - (d cos(beta) i + d sin(beta) j) puts a follower with
beta > 0 astern and to port of the leader. The paper's text says `i` points against the
course, but then eq. 13 and 16 would put the followers ahead; this reading is the one whose
equations place them astern.
"""

from __future__ import annotations

import numpy as np

from fleet.core.params import Controller, Slot, Task


def frame(course: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors i (along the course) and j (to its right): two (2,)."""
    c, s = np.cos(course), np.sin(course)
    return np.array([c, s]), np.array([s, -c])


def slot_position(leader: np.ndarray, course: float, slot: Slot) -> np.ndarray:
    """Desired follower position P_d = P_L - D (eq. 12-13): (2,) m."""
    i, j = frame(course)
    return leader - slot.distance * (np.cos(slot.angle) * i + np.sin(slot.angle) * j)


def slot_error(follower: np.ndarray, desired: np.ndarray, course: float) -> np.ndarray:
    """Formation error (e_i, e_j) of a follower against its desired position, in the i, j frame, m.

    With P = P_L - (a i + b j), e = (a_d - a, b_d - b) = ((P - P_d).i, (P - P_d).j): e_i > 0
    when the follower is ahead of its slot, and the PD then moves the sub-target astern.
    """
    i, j = frame(course)
    gap = follower - desired
    return np.array([gap @ i, gap @ j])


def transition(start: np.ndarray, end: np.ndarray, t: float, t1: float, t2: float, stagger: np.ndarray | None = None) -> np.ndarray:
    """Move from one sub-target to another over [t1, t2] (eq. 21): linear, plus
    `stagger` (2,) m times sin(pi f) so that two slots that exchange pass apart."""
    if t2 <= t1:
        return end if t >= t1 else start
    f = float(np.clip((t - t1) / (t2 - t1), 0.0, 1.0))
    bulge = stagger * np.sin(np.pi * f) if stagger is not None else 0.0
    return start + (end - start) * f + bulge


def change_window(before: Slot, after: Slot, at: float, duration: float, c: Controller | None) -> float:
    """The end t2 of a slot change from `at` (eq. 21), s.

    The paper's t2 = at + duration (`c` None, or `formation = "paper"`). Otherwise stretched
    to what the slot's move needs at `change_rate` m/s along and across the leader's track:
    an exchange of the slots at +-55 deg, 120 m moves each follower 197 m sideways, and a
    follower's sideways margin over a leader at 9.5 m/s is sqrt(11.1^2 - 9.5^2) = 5.7 m/s,
    so the 20 s of Test two cannot be done (docs/paper-notes.md, "Feasible slot changes").
    """
    if c is None or c.formation == "paper":
        return at + duration
    along = abs(before.distance * np.cos(before.angle) - after.distance * np.cos(after.angle))
    across = abs(before.distance * np.sin(before.angle) - after.distance * np.sin(after.angle))
    return at + max(duration, float(np.hypot(along, across)) / c.change_rate)


def stagger(course: float, after: Slot, c: Controller | None) -> np.ndarray | None:
    """How far astern the moving slot bulges mid-change (2,) m: `change_stagger` per priority
    rank past the first, so that slots that exchange pass at different distances astern
    instead of meeting in the middle. None for the paper's eq. 21."""
    if c is None or c.formation == "paper":
        return None
    i, _ = frame(course)
    return -i * c.change_stagger * (after.priority - 1)


def active_slots(vessel_id: str, base: Slot, tasks: tuple[Task, ...], t: float, c: Controller | None = None) -> tuple[Slot, Slot, float, float]:
    """The slot before and after the formation change at time t, and its window [t1, t2].

    Tasks apply in time order; outside a change both slots are the same and t1 = t2 = t.
    With a controller `c` in "track" form, a window is stretched (`change_window`), up to
    the next change of the same vessel.
    """
    current = base
    mine = [k for k in sorted(tasks, key=lambda k: k.at) if vessel_id in k.slots]
    for n, task in enumerate(mine):
        if t < task.at:
            break
        nxt = task.slots[vessel_id]
        end = change_window(current, nxt, task.at, task.duration, c)
        if n + 1 < len(mine):
            end = min(end, mine[n + 1].at)
        if t < end:
            return current, nxt, task.at, end
        current = nxt
    return current, current, t, t


def desired_position(
    vessel_id: str, base: Slot, tasks: tuple[Task, ...], t: float, leader: np.ndarray, course: float, c: Controller | None = None
) -> np.ndarray:
    """Where the follower should be at time t, with any change under way (eq. 13, 21): (2,).

    `c`: the scenario's controller, whose "track" form stretches and staggers changes; None
    for the paper's eq. 21."""
    before, after, t1, t2 = active_slots(vessel_id, base, tasks, t, c)
    start, end = slot_position(leader, course, before), slot_position(leader, course, after)
    return transition(start, end, t, t1, t2, stagger(course, after, c))


def elect_leader(vessels: tuple, alive: tuple[str, ...] | set[str]) -> str | None:
    """Who leads, given the agents alive: the scenario's leader, else the follower with the
    best (lowest) slot priority, ties by id. Every node computes the same answer from the
    simulator's list of live agents, so failover needs no extra messages."""
    leader = next(v for v in vessels if v.role == "leader")
    if leader.id in alive:
        return leader.id
    ranked = sorted((v.slot.priority if v.slot else 1_000_000, v.id) for v in vessels if v.id in alive and v.role != "leader")
    return ranked[0][1] if ranked else None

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


STAGGER_PEAK = 0.25  # share of a change's window at which an astern bulge is deepest (a forward one: 1 - this)


def bulge_share(f: float, peak: float) -> float:
    """How much of its bulge a changing slot has at share f of the window: 0 at both ends, 1
    at `peak`, linear between. The slow side is the forward one, the expensive direction."""
    return f / peak if f < peak else (1.0 - f) / (1.0 - peak)


def transition(start: np.ndarray, end: np.ndarray, t: float, t1: float, t2: float, stagger: np.ndarray | None = None, peak: float = 0.5) -> np.ndarray:
    """Move from one sub-target to another over [t1, t2] (eq. 21): linear, plus `stagger`
    (2,) m times `bulge_share(f, peak)` so that two slots that exchange pass apart."""
    if t2 <= t1:
        return end if t >= t1 else start
    f = float(np.clip((t - t1) / (t2 - t1), 0.0, 1.0))
    bulge = stagger * bulge_share(f, peak) if stagger is not None else 0.0
    return start + (end - start) * f + bulge


def stagger_offset(after: Slot, c: Controller) -> float:
    """How far ahead (> 0) or astern (< 0) of its linear move a changing slot bulges at its
    peak, m: ranks 1, 2, 3 ... at +1/2, -1/2, -3/2 ... times `change_stagger / h`, h the
    bulge's share mid-change, so that slots of successive ranks pass `change_stagger` apart
    mid-change instead of meeting there."""
    return (1.5 - after.priority) * c.change_stagger / bulge_share(0.5, STAGGER_PEAK)


def stagger_peak(offset: float) -> float:
    """Where in the window the bulge peaks: early for an astern one (easing off is cheap),
    late for a forward one, so that the forward leg, which only the follower's speed margin
    over the leader pays for, is the long one."""
    return STAGGER_PEAK if offset < 0.0 else 1.0 - STAGGER_PEAK


def change_window(before: Slot, after: Slot, at: float, duration: float, c: Controller | None) -> float:
    """The end t2 of a slot change from `at` (eq. 21), s.

    The paper's t2 = at + duration (`c` None, or `formation = "paper"`). Otherwise stretched
    until the changing slot, bulge included, moves across and ahead no faster than
    `change_rate` m/s relative to the leader, and ahead no faster than `change_ahead` m/s
    (astern is not bounded: a follower eases off for it). An exchange of the slots at
    +-55 deg, 120 m moves each follower 197 m sideways, and a follower flat out is only
    1.6 m/s faster than a leader at 9.5 m/s, so the 20 s of Test two cannot be done
    (docs/paper-notes.md, "Feasible slot changes"). The move is linear and the bulge
    piecewise linear, so the slot's relative velocity takes two values, one per leg.
    """
    if c is None or c.formation == "paper":
        return at + duration
    along = after.distance * np.cos(after.angle) - before.distance * np.cos(before.angle)  # m astern
    across = after.distance * np.sin(after.angle) - before.distance * np.sin(before.angle)
    offset = stagger_offset(after, c)
    peak = stagger_peak(offset)
    need = duration
    for leg in (offset / peak, -offset / (1.0 - peak)):
        forward = leg - along  # m ahead the slot moves relative to the leader over this leg's window share
        ahead = max(forward, 0.0)  # astern is not bounded: a follower eases off for it
        need = max(need, float(np.hypot(ahead, across)) / c.change_rate, ahead / c.change_ahead)
    return at + need


def stagger(course: float, after: Slot, c: Controller | None) -> tuple[np.ndarray | None, float]:
    """The moving slot's bulge at its peak (2,) m, and where in the window that is
    (`stagger_offset`, `stagger_peak`). (None, 0.5) for the paper's eq. 21."""
    if c is None or c.formation == "paper":
        return None, 0.5
    i, _ = frame(course)
    offset = stagger_offset(after, c)
    return i * offset, stagger_peak(offset)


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
    return transition(start, end, t, t1, t2, *stagger(course, after, c))


def elect_leader(vessels: tuple, alive: tuple[str, ...] | set[str]) -> str | None:
    """Who leads, given the agents alive: the scenario's leader, else the follower with the
    best (lowest) slot priority, ties by id. Every node computes the same answer from the
    simulator's list of live agents, so failover needs no extra messages."""
    leader = next(v for v in vessels if v.role == "leader")
    if leader.id in alive:
        return leader.id
    ranked = sorted((v.slot.priority if v.slot else 1_000_000, v.id) for v in vessels if v.id in alive and v.role != "leader")
    return ranked[0][1] if ranked else None

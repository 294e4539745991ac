"""The formation layer: sub-targets, PD, hazard deformation, thrust limit, transitions (eq. 12-21).

Frame (paper/NOTES.md): `i` is the unit vector along the leader's course and `j` the one to
its right, so that P_d = P_L - (d cos(beta) i + d sin(beta) j) puts a follower with beta > 0
astern and to port of the leader, and its sub-target d_track ahead of its slot.
The paper's text says `i` points against the course, but then eq. 13 and 16 would put the
followers ahead; this reading is the one whose equations place them astern.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleet.params import PD, Slot, Task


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


@dataclass(frozen=True)
class PDState:
    """The regulator's memory: the last error (e_i, e_j), or None before the first."""

    last_error: tuple[float, float] | None = None


def pd_correction(error: np.ndarray, memory: PDState, pd: PD, hazard: float) -> tuple[np.ndarray, PDState]:
    """Sub-target adjustment (r_i, r_j) from the formation error (eq. 14), clamped.

    Off (zero) when the hazard B is below the gate: near obstacles the formation deforms on
    purpose and correcting the error is meaningless (the paper's B > b reads backwards, since
    B = 1 is safe; see NOTES.md). The error memory is kept either way.
    """
    last = np.asarray(memory.last_error) if memory.last_error is not None else error
    new_memory = PDState((float(error[0]), float(error[1])))
    if hazard < pd.hazard_gate:
        return np.zeros(2), new_memory
    r = pd.kp * error + pd.kd * (error - last)
    return np.clip(r, -pd.max_correction, pd.max_correction), new_memory


def along_factor(priority: int, hazard: float) -> float:
    """How far the along-track slot distance stretches under hazard B (eq. 17).

    Priority 1 keeps d cos(beta); the paper's (k - B)/(k - 1) gives 2 - B for k = 2. For
    k >= 3 the paper's form shrinks again (1.5, 1.33 at B = 0), which would stack followers
    on one another in the line; 1 + (k - 1)(1 - B) agrees with the paper for k = 1 and 2 and
    puts follower k at k d cos(beta) when the formation is a straight line (B = 0).
    """
    return 1.0 + (priority - 1) * (1.0 - hazard)


def sub_target(
    leader: np.ndarray,
    course: float,
    speed: float,
    slot: Slot,
    horizon: float,
    hazard: float,
    correction: np.ndarray,
    spacing: float,
) -> np.ndarray:
    """The follower's sub-target P_sub (eq. 15-18): (2,) m.

    d_track = V_L * horizon keeps the sub-target ahead of the slot; the deformation applies
    to d cos(beta) only (NOTES.md: scaling the tracking distance too pushes follower 2 ahead
    of the leader); `spacing` is eq. 18's fixed distance d_i.
    """
    i, j = frame(course)
    b = float(np.clip(hazard, 0.0, 1.0))
    along = slot.distance * np.cos(slot.angle)
    if slot.priority >= 2:
        along = along_factor(slot.priority, b) * along + (1.0 - b) * spacing
    d_si = along - speed * horizon + correction[0]
    d_sj = b * slot.distance * np.sin(slot.angle) + correction[1]
    return leader - (d_si * i + d_sj * j)


def hazard(clearance: float, d_r: float) -> float:
    """Xi = do / d_r in [0, 1]: 1 in open water, 0 at an obstacle's edge (sec. IV-B)."""
    return float(np.clip(clearance / d_r, 0.0, 1.0))


def leader_rpm_limit(follower_rpms: list[float], own_limit: float, margin: float) -> float:
    """The leader's thruster limit min(min_k n_Fk + n_c, n_Lm) (eq. 19-20).

    With no follower to wait for, the leader's own limit.
    """
    if not follower_rpms:
        return own_limit
    return min(min(follower_rpms) + margin, own_limit)


def transition(start: np.ndarray, end: np.ndarray, t: float, t1: float, t2: float) -> np.ndarray:
    """Linear move from one sub-target to another over [t1, t2] (eq. 21)."""
    if t2 <= t1:
        return end if t >= t1 else start
    f = float(np.clip((t - t1) / (t2 - t1), 0.0, 1.0))
    return start + (end - start) * f


def active_slots(vessel_id: str, base: Slot, tasks: tuple[Task, ...], t: float) -> tuple[Slot, Slot, float, float]:
    """The slot before and after the formation change at time t, and its window [t1, t2].

    Tasks apply in time order; outside a change both slots are the same and t1 = t2 = t.
    """
    current = base
    for task in sorted(tasks, key=lambda k: k.at):
        if vessel_id not in task.slots or t < task.at:
            continue
        nxt = task.slots[vessel_id]
        if t < task.at + task.duration:
            return current, nxt, task.at, task.at + task.duration
        current = nxt
    return current, current, t, t


def desired_position(
    vessel_id: str, base: Slot, tasks: tuple[Task, ...], t: float, leader: np.ndarray, course: float
) -> np.ndarray:
    """Where the follower should be at time t, with any change under way (eq. 13, 21): (2,)."""
    before, after, t1, t2 = active_slots(vessel_id, base, tasks, t)
    return transition(slot_position(leader, course, before), slot_position(leader, course, after), t, t1, t2)


def elect_leader(vessels: tuple, alive: tuple[str, ...] | set[str]) -> str | None:
    """Who leads, given the agents alive: the scenario's leader, else the follower with the
    best (lowest) slot priority, ties by id. Every node computes the same answer from the
    simulator's list of live agents, so failover needs no extra messages."""
    leader = next(v for v in vessels if v.role == "leader")
    if leader.id in alive:
        return leader.id
    ranked = sorted((v.slot.priority if v.slot else 1_000_000, v.id) for v in vessels if v.id in alive and v.role != "leader")
    return ranked[0][1] if ranked else None

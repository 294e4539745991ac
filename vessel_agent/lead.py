"""Whoever leads: where it steers (its route), and how fast (waiting for its followers).

Pure functions of the pilot, the snapshot and the memory (`vessel_agent.pilot` holds those
types and calls `leader_plan` once a tick when the vessel leads).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from fleet.core import geometry
from fleet.core.model import course as course_of
from fleet.core.model import steady_surge
from vessel_agent import cas, formation, route

if TYPE_CHECKING:
    from vessel_agent.pilot import Memory, Pilot, Snapshot

RECOVERED = 20.0  # m: a follower no longer counted counts again once it has closed this on its worst lag since


def leader_aim(pilot: Pilot, snap: Snapshot, memory: Memory, goal: np.ndarray) -> tuple[np.ndarray, Memory]:
    """The point whoever leads steers f1 for, on its route round what it knows (`route.steer`)."""
    circles = np.array(sorted(set(pilot.chart) | memory.known), dtype=float).reshape(-1, 3)
    aim, plan = route.steer(memory.route, snap.t, snap.state[:2], goal, circles, pilot.area, pilot.controller.route_lookahead)
    return aim, replace(memory, route=plan)


def follower_lags(pilot: Pilot, snap: Snapshot) -> list[tuple[str, float, float]]:
    """(id, thruster speed, distance astern of its slot) of every follower heard from within
    `report_timeout` and not yet arrived, in the leader's present frame."""
    c = pilot.controller
    here, heading = snap.state[:2], course_of(snap.state)
    out = []
    for report in snap.reports.values():
        if report.role != "follower" or report.arrived or snap.t - report.t > c.report_timeout:
            continue
        follower = next((v for v in pilot.fleet if v.id == report.sender), None)
        if follower is None or follower.slot is None:
            continue
        desired = formation.desired_position(report.sender, follower.slot, pilot.tasks, snap.t, here, heading, c)
        behind = -formation.slot_error(np.array([report.x, report.y]), desired, heading)[0]
        out.append((report.sender, float(report.n), float(behind)))
    return sorted(out)


def lagging_followers(pilot: Pilot, snap: Snapshot) -> list[float]:
    """Thruster speeds of the followers the leader should wait for (eq. 19).

    Eq. 19-20 cap the leader at the slowest follower's thruster speed plus n_c. Taken over
    every follower, the cap feeds on itself: a slow leader puts the sub-targets close
    (d_track = V_L t_p), the followers ease off, and the cap drops again, until the whole
    formation crawls (seen on a dense field). A follower at or ahead of its slot is slow
    because it can afford to be; only those more than `lag_tolerance` astern of their
    slot, heard from within `report_timeout`, hold the leader back.
    """
    return [n for _, n, behind in follower_lags(pilot, snap) if behind > pilot.controller.lag_tolerance]


CLOSING_WINDOW = 10.0  # s over which the leader measures how fast a follower closes on its slot


def closing_rates(lags: list[tuple[str, float, float]], t: float, memory: Memory) -> tuple[tuple[str, float, float, float], ...]:
    """Each follower's (id, lag, when, m/s it closed on its slot over the window before that):
    the lag is sampled every `CLOSING_WINDOW` s. lags: `follower_lags`."""
    known = {fid: (lag, when, rate) for fid, lag, when, rate in memory.closing}
    out = []
    for fid, _, behind in lags:
        lag, when, rate = known.get(fid, (behind, t, 0.0))
        if t - when >= CLOSING_WINDOW:
            lag, when, rate = behind, t, (lag - behind) / (t - when)
        out.append((fid, lag, when, rate))
    return tuple(out)


def waiting_limit(pilot: Pilot, snap: Snapshot, memory: Memory, own_limit: float, open_water: bool = False) -> tuple[float, Memory]:
    """The leader's thruster limit from its followers' lag, and its memory of their progress.

    A follower counts while its lag shrinks: one whose least lag has not improved for
    `wait_timeout` (wedged, or gone another way) stops holding the leader back until it
    is within `lag_tolerance` again or has closed `RECOVERED` on its worst lag since (cut
    off by traffic, then catching up). The waits add up, (1 - speed share) s a second, to at
    most `wait_budget`: with many followers one of them nearly always lags and recovers a
    little, and an unbounded wait kept fleet-30's leader at its floor from t = 80 s on.
    A wait that pays is free of the budget: in open water (`open_water`: no fixed circle
    within d_r of the leader), for a follower that lags most and closes on its slot at
    `wait_closing` or more of what it could (its top speed less the leader's speed), over
    the last `CLOSING_WINDOW` s. Four-followers' rear rank, 326 m astern in the line after
    its field (eq. 17-18), closes at 6 m/s once waited for; fleet-30's far slots close at
    1-3 m/s and stay on the budget (docs/paper-notes.md, "Waiting by lag").
    """
    c = pilot.controller
    known = {fid: (least, since) for fid, least, since in memory.progress}
    lags = follower_lags(pilot, snap)
    progress, counted, worst = [], [0.0], None
    for fid, _, behind in lags:
        least, since = known.get(fid, (behind, snap.t))
        if snap.t - since > c.wait_timeout:  # not counted: `least` is its worst lag since
            if behind <= c.lag_tolerance or behind < least - RECOVERED:
                least, since = behind, snap.t
            else:
                least = max(least, behind)
        elif behind <= c.lag_tolerance or behind < least - 1.0:
            least, since = behind, snap.t
        progress.append((fid, least, since))
        if snap.t - since <= c.wait_timeout:
            counted.append(behind)
            if behind > (worst[1] if worst else 0.0):
                worst = (fid, behind)
    closing = closing_rates(lags, snap.t, memory)
    could = steady_surge(pilot.vessel.model.max_rpm, pilot.vessel.model) - float(np.hypot(snap.state[3], snap.state[4]))
    rate = next((r for fid, _, _, r in closing if worst is not None and fid == worst[0]), 0.0)
    paying = open_water and worst is not None and rate >= c.wait_closing * max(could, 0.0)
    limit = formation.leader_wait_rpm(max(counted), own_limit, c.lag_tolerance, c.wait_span, c.wait_floor)
    if memory.waited >= c.wait_budget and not paying:
        limit = own_limit
    charged = own_limit > 0.0 and not paying
    waited = memory.waited + (1.0 - (limit / own_limit) ** 2) * pilot.interval if charged else memory.waited
    return limit, replace(memory, progress=tuple(progress), waited=waited, closing=closing)


def in_open_water(pilot: Pilot, snap: Snapshot, circles: np.ndarray | None) -> bool:
    """No circle of (F, 3) within d_r of the vessel (None: none known)."""
    return circles is None or float(geometry.clearance(snap.state[:2], circles)[0]) >= pilot.controller.safety_range


def slot_offsets(pilot: Pilot, snap: Snapshot, goal: np.ndarray, obstacles: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Whoever leads: its followers' slots, (F, 2) where each is against it now (world axes,
    m, a change under way included), and (F,) the m/s each may be asked for, `slot_speed` of
    its top speed, for `cost.formation_window`; of every follower heard from within
    `report_timeout` and not yet arrived. None with `slot_speed` 0, no such follower, with a
    fixed circle of obstacles (M, 5) within d_r (`in_open_water`), where the formation
    contracts towards a line (B < 1), or a moving one that the decision weighs
    (`cas.relevant`): a target ship is met in good time (held to the window until the
    ship was within d_r, untuned/head-on-traffic's leader hit TS1), or
    within `route_lookahead` of its goal (2,): there it homes in on a point, turning as it
    must, and the followers make for their end slots (Test one's leader, held to its
    formation's turn, passed 40 m off its goal and went round)."""
    c = pilot.controller
    here, heading = snap.state[:2], course_of(snap.state)
    if c.slot_speed <= 0.0 or float(np.hypot(*(goal - here))) <= c.route_lookahead:
        return None
    moving = np.hypot(obstacles[:, 3], obstacles[:, 4]) > 0.0
    p = pilot.vessel.model
    if not in_open_water(pilot, snap, obstacles[~moving, :3]) or len(cas.relevant(obstacles[moving], here, steady_surge(p.max_rpm, p) * c.horizon, c.safety_range)):
        return None
    offsets, top = [], []
    for v in pilot.fleet:
        report = snap.reports.get(v.id)
        if v.slot is None or report is None or report.role != "follower" or report.arrived or snap.t - report.t > c.report_timeout:
            continue
        offsets.append(formation.desired_position(v.id, v.slot, pilot.tasks, snap.t, here, heading, c) - here)
        top.append(c.slot_speed * steady_surge(v.max_rpm if v.max_rpm is not None else v.model.max_rpm, v.model))
    if not offsets:
        return None
    return np.array(offsets), np.array(top)


def leader_plan(pilot: Pilot, snap: Snapshot, memory: Memory, circles: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None, float, Memory]:
    """Whoever leads: its goal, the point f1 steers for on its route (None: the goal itself),
    its thruster limit (waiting for its followers, eq. 19-20 or by lag) and its memory.
    circles: (F, 3) the fixed obstacles it has detected (`pilot.fixed_circles`), or None."""
    c, v, p = pilot.controller, pilot.vessel, pilot.vessel.model
    goal = v.goal if v.goal is not None else pilot.fleet_goal
    target = np.asarray(goal if goal is not None else snap.state[:2], dtype=float)
    steer = None
    if c.route and goal is not None:
        steer, memory = leader_aim(pilot, snap, memory, target)
    own_limit = v.max_rpm if v.max_rpm is not None else min(pilot.leader_rpm or p.max_rpm, p.max_rpm)
    if c.formation == "track":
        rpm_limit, memory = waiting_limit(pilot, snap, memory, own_limit, in_open_water(pilot, snap, circles))
    else:
        rpm_limit = formation.leader_rpm_limit(lagging_followers(pilot, snap), own_limit, c.rpm_margin)
    return target, steer, rpm_limit, memory

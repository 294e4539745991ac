"""One vessel's decision at one control tick: what it aims for, whom it avoids, the CAS.

This is the whole of an agent's logic as a pure function of a snapshot and a memory value:
`step(snapshot, memory) -> (Output, memory)`. The process shell (`vessel_agent.node`) only
gathers the snapshot from the bus and publishes the output.

What a vessel knows of a peer, best first (docs/paper-notes.md, "Sec. IV-C"):

- ``fresh``: a report from the last tick: the peer's predicted track, shifted by its age;
- ``stale``: an older report, no older than the horizon: the same shifted track, extended
  at constant velocity past its end;
- ``contact``: no usable report, but the peer is a radar contact: its true position now,
  moving at constant velocity;
- ``none``: neither (out of range and not heard from): not avoided.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace

import numpy as np

from fleet.core import geometry
from fleet.core import groups as fleet_groups
from fleet.core.model import PSI, X, Y, rollout
from fleet.core.params import Controller, Scenario, Slot, Task, Vessel, VesselModel
from fleet.core.report import Report, usable
from vessel_agent import colregs, escape, formation, groups, lead, route, subtarget, turning
from vessel_agent import drift as drift_estimate
from vessel_agent.cas import Decision, decide
from vessel_agent.peers import Contact, held, peer_view

__all__ = ["Contact", "Memory", "Output", "Pilot", "Snapshot", "held", "peer_view", "step"]
from vessel_agent.terms import NAMES


@dataclass(frozen=True)
class Snapshot:
    """Everything one decision may use. obstacles: (M, 5) x, y, radius, vx, vy."""

    t: float
    state: np.ndarray
    obstacles: np.ndarray
    contacts: dict[str, Contact]
    reports: dict[str, Report]
    role: str
    leader_id: str
    live: frozenset[str] = frozenset()  # the agents the simulator counts as alive


@dataclass(frozen=True)
class Memory:
    """The controller's memory between ticks."""

    last_command: tuple[float, float] | None = None  # None: start from the actuators' state
    pd: formation.PDState = field(default_factory=formation.PDState)
    arrived: bool = False
    trail: tuple[tuple[float, float, float], ...] = ()  # the leader's reported (t, x, y), oldest first
    trail_of: str = ""  # whose trail it is (it restarts when the lead changes hands)
    progress: tuple[tuple[str, float, float], ...] = ()  # leader: each follower's (id, least lag, since when)
    waited: float = 0.0  # leader: s of its own arrival given up to wait so far
    closing: tuple[tuple[str, float, float, float], ...] = ()  # leader: each follower's (id, lag, when, closing m/s since the one before)
    known: frozenset[tuple[float, float, float]] = frozenset()  # fixed circles detected so far
    route: route.Plan = field(default_factory=route.Plan)  # whoever leads: its route
    drift: drift_estimate.Drift = field(default_factory=drift_estimate.Drift)  # with `estimate_current`
    encounters: tuple[colregs.Encounter, ...] = ()  # the target ships met, with the COLREGs term on
    turn: turning.Turn = field(default_factory=turning.Turn)  # follower: its one-way turn against the leader's course
    aim: subtarget.Memory = field(default_factory=subtarget.Memory)  # follower: its sub-target last tick (`subtarget`)
    wedge: escape.Wedge = field(default_factory=escape.Wedge)  # slow by land, backing out (`escape`)


@dataclass(frozen=True)
class Output:
    """One tick's result: the command, the plan to publish, the target, diagnostics."""

    command: tuple[float, float]
    plan: np.ndarray
    plan_step: float
    target: tuple[float, float]
    arrived: bool
    hazard: float
    fallback: bool
    peer_modes: dict[str, str]
    rpm_limit: float
    drift: tuple[float, float] | None = None  # the drift estimate used, m/s (`estimate_current`)
    backing: bool = False  # backing out of a wedge this tick (`escape`)


@dataclass(frozen=True)
class Pilot:
    """Fixed facts one vessel decides with: itself, the controller, the formation tasks."""

    vessel: Vessel
    controller: Controller
    interval: float
    tasks: tuple[Task, ...] = ()
    base_slot: Slot | None = None
    fleet_goal: tuple[float, float] | None = None  # its formation's leader's goal, for whoever leads
    fleet: tuple[Vessel, ...] = ()  # every vessel of its own formation (their slots; the others are traffic)
    leader_rpm: float | None = None  # the leader's own limit n_Lm, for whoever leads
    chart: tuple[tuple[float, float, float], ...] = ()  # the scenario's map circles, known from the start
    area: tuple[tuple[float, float], tuple[float, float]] | None = None
    traffic_ids: frozenset[str] = frozenset()  # the vessels of every other formation (`vessel_agent.groups`)

    @classmethod
    def from_scenario(cls, scenario: Scenario, vessel_id: str) -> Pilot:
        v = scenario.vessel(vessel_id)
        lead, crew = fleet_groups.leader_of(scenario.vessels, v.formation), fleet_groups.crew(scenario.vessels, vessel_id)
        limit = lead.max_rpm if lead.max_rpm is not None else lead.model.max_rpm
        chart = tuple((c.center[0], c.center[1], c.radius) for c in scenario.map_circles)
        tasks = tuple(k for k in scenario.tasks if set(k.slots) <= {m.id for m in crew})  # its own formation's changes
        others = frozenset(o.id for o in scenario.vessels) - {m.id for m in crew}
        return cls(v, scenario.controller, scenario.run.control_interval, tasks, v.slot, lead.goal, crew, limit, chart, scenario.area, others)

    def line(self, slot: Slot) -> float | None:
        """How far astern `slot` sails in a line (B = 0), m; None for the paper's eq. 17."""
        if self.controller.formation != "track":
            return None
        return formation.line_at(slot, self.line_unit)

    @functools.cached_property
    def line_unit(self) -> float | None:
        """The fleet's line spacing (`formation.line_unit`), worked out once, not per call."""
        return formation.line_unit(tuple(v.slot for v in self.fleet if v.slot is not None))


@dataclass(frozen=True)
class LeaderView:
    """The leader as a follower knows it: now, and where it will be one horizon ahead."""

    position: np.ndarray
    course: float
    ahead: np.ndarray
    ahead_course: float
    arrived: bool
    speed: float = 0.0


def leader_estimate(snap: Snapshot, c: Controller, interval: float) -> LeaderView | None:
    """The leader's pose now and one horizon ahead, from its report or else its contact.

    The paper keeps the sub-target d_track = V_L t_p ahead of the slot along the leader's
    present course: that is where the leader will be after t_p at constant velocity. With a
    report, the leader's own predicted track says where it will be, turns and speed
    changes included, so the sub-target is placed around that predicted pose instead
    (at constant velocity the two agree). With only a contact, the paper's form.
    """
    report = snap.reports.get(snap.leader_id)
    contact = snap.contacts.get(snap.leader_id)
    mode, times, track = peer_view(report, contact, snap.t, c, interval)
    if mode in ("fresh", "stale") and report is not None and times is not None and track is not None:
        at = geometry.resample_track(times, track, np.array([0.0, c.horizon - interval, c.horizon]))
        step = at[2] - at[1]
        ahead_course = float(np.arctan2(step[1], step[0])) if np.hypot(*step) > 0.05 else report.course
        return LeaderView(at[0], report.course, at[2], ahead_course, report.arrived, report.speed)
    if contact is not None:
        here = np.array([contact.x, contact.y])
        ahead = here + contact.speed * c.horizon * np.array([np.cos(contact.course), np.sin(contact.course)])
        return LeaderView(here, contact.course, ahead, contact.course, False, contact.speed)
    return None


def leader_track(snap: Snapshot, c: Controller, interval: float, at: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The leader's predicted positions (S, 2) and courses (S,) at times `at` (S,) s from now,
    from its report (or else its contact at constant velocity); None if it is unknown."""
    report = snap.reports.get(snap.leader_id)
    mode, times, track = peer_view(report, snap.contacts.get(snap.leader_id), snap.t, c, interval)
    if times is None or track is None:
        return None
    pos = geometry.resample_track(times, track, at)
    ahead = geometry.resample_track(times, track, at + interval)
    step = ahead - pos
    start = report.course if report is not None and mode != "contact" else float(np.arctan2(*(track[-1] - track[0])[::-1]))
    courses = np.where(np.hypot(step[:, 0], step[:, 1]) > 0.05, np.arctan2(step[:, 1], step[:, 0]), start)
    return pos, courses


def slot_track(pilot: Pilot, snap: Snapshot, b: float, at: np.ndarray) -> np.ndarray | None:
    """Where the follower's (deformed) slot will be at times `at` (S,) s from now: (S, 2),
    formation changes included (eq. 13, 17-18, 21); None without a leader estimate.

    The reference of the tracking term f5: the slot moves with the leader's predicted
    track, so a follower on its slot at the leader's speed scores best, and a loop badly.
    """
    c = pilot.controller
    lead = leader_track(snap, c, pilot.interval, at)
    if lead is None or pilot.base_slot is None:
        return None
    out = np.empty((len(at), 2))
    for k, (pos, course) in enumerate(zip(*lead, strict=True)):
        before, after, t1, t2 = formation.active_slots(pilot.vessel.id, pilot.base_slot, pilot.tasks, snap.t + at[k], c)
        a, z = (formation.sub_target(pos, course, 0.0, s, c.horizon, b, np.zeros(2), c.deform_spacing, pilot.line(s)) for s in (before, after))
        out[k] = formation.transition(a, z, snap.t + at[k], t1, t2, *formation.stagger(course, after, c))
    return out


def detected(obstacles: np.ndarray, position: np.ndarray, c: Controller) -> np.ndarray:
    """The obstacles within the detection range d_a (edge distance): (M, 5) -> (M', 5)."""
    if len(obstacles) == 0:
        return obstacles
    gap = np.hypot(obstacles[:, 0] - position[0], obstacles[:, 1] - position[1]) - obstacles[:, 2]
    return obstacles[gap <= c.detection_range]


TRAIL_LENGTH = 600  # leader positions kept, one a tick
WAKE_SPEED = 6.0  # m/s: the wake point runs at least this far ahead per second of horizon, so that a stopped leader still draws a follower on


def remember_trail(memory: Memory, snap: Snapshot) -> Memory:
    """Add the leader's newest reported position to the trail the follower keeps."""
    report = snap.reports.get(snap.leader_id)
    trail = memory.trail if memory.trail_of == snap.leader_id else ()
    if report is not None and (not trail or report.t > trail[-1][0]):
        trail = (trail + ((report.t, report.x, report.y),))[-TRAIL_LENGTH:]
    return replace(memory, trail=trail, trail_of=snap.leader_id)


def fixed_circles(obstacles: np.ndarray) -> np.ndarray:
    """The obstacles (M, 5) that do not move, as circles (F, 3)."""
    return obstacles[(obstacles[:, 3] == 0.0) & (obstacles[:, 4] == 0.0), :3] if len(obstacles) else np.zeros((0, 3))


def remember_circles(memory: Memory, fixed: np.ndarray) -> Memory:
    """Add the fixed circles in view, (F, 3) (`fixed_circles`), to those the vessel knows (every
    vessel keeps them, so that whoever takes the lead after a failover plans with what it has seen)."""
    seen = {(round(float(x), 1), round(float(y), 1), round(float(r), 1)) for x, y, r in fixed} if len(fixed) else set()
    return memory if seen <= memory.known else replace(memory, known=memory.known | seen)


def follower_target(
    pilot: Pilot, snap: Snapshot, obstacles: np.ndarray, memory: Memory, est: LeaderView | None
) -> tuple[np.ndarray, float, formation.PDState, bool, subtarget.Memory]:
    """A follower's sub-target (eq. 12-18, 21), its hazard B, PD memory, whether it is at its
    final slot (the leader has arrived and the slot around it is the end area), and the
    sub-target's memory (`vessel_agent.subtarget`: with `formation = "track"` B is filtered,
    the PD gate has hysteresis and the sub-target moves at most `target_slew` m/s beyond the
    leader); est: the leader as this follower knows it (`leader_estimate`)."""
    c = pilot.controller
    own = snap.state[:2]
    if est is None or pilot.base_slot is None:
        return own.copy(), 1.0, memory.pd, False, subtarget.Memory()
    target, b, pd_memory, at_end, on, wake = slot_target(pilot, snap, obstacles, memory, est)
    if c.formation != "track" or at_end:
        return target, b, pd_memory, at_end, subtarget.Memory()
    assert on is not None  # "track" keeps the gate's verdict
    if wake:  # the leader's wake behind land: a choice of route, not noise; no bound, and afresh after it
        return target, b, pd_memory, False, subtarget.Memory(b, on, t=snap.t)
    leader = (float(est.position[0]), float(est.position[1]))
    aim = subtarget.slew((float(target[0]), float(target[1])), leader, snap.leader_id, memory.aim, snap.t, c.pd.target_slew)
    kept = subtarget.Memory(b, on, aim, leader, snap.leader_id, snap.t)
    return np.array(aim), b, pd_memory, False, kept


def slot_target(
    pilot: Pilot, snap: Snapshot, obstacles: np.ndarray, memory: Memory, est: LeaderView
) -> tuple[np.ndarray, float, formation.PDState, bool, bool | None, bool]:
    """`follower_target` before the slew bound: the sub-target, B, the PD memory, whether at
    the final slot, the PD gate's verdict ("track"; None: "paper"), and whether the target is
    on the leader's wake."""
    c = pilot.controller
    own = snap.state[:2]
    before, after, t1, t2 = formation.active_slots(pilot.vessel.id, pilot.base_slot, pilot.tasks, snap.t, c)

    def place(slot: Slot, b: float, corr: np.ndarray) -> np.ndarray:
        return formation.sub_target(est.ahead, est.ahead_course, 0.0, slot, c.horizon, b, corr, c.deform_spacing, pilot.line(slot))

    desired = formation.transition(
        formation.slot_position(est.position, est.course, before),
        formation.slot_position(est.position, est.course, after),
        snap.t,
        t1,
        t2,
        *formation.stagger(est.course, after, c),
    )
    circles = geometry.move(obstacles, 0.0)
    here = formation.hazard(float(geometry.clearance(own, circles)[0]), c.safety_range)
    if est.arrived:
        return desired, here, memory.pd, True, None, False
    ahead_stagger = formation.stagger(est.ahead_course, after, c)
    nominal = formation.transition(place(before, 1.0, np.zeros(2)), place(after, 1.0, np.zeros(2)), snap.t, t1, t2, *ahead_stagger)
    slot_gap, ahead = (float(d) for d in geometry.clearance(np.stack([desired, nominal]), circles))
    on = None  # "paper": pd_correction's own gate on B
    if c.formation != "track":
        b = min(here, formation.hazard(ahead, c.safety_range))
    else:
        # the slot's own hazard, and the sub-target's over a shorter range: it lies a horizon
        # ahead, and over the whole d_r it deforms the formation that much early
        b = min(here, formation.hazard(slot_gap, c.safety_range), formation.hazard(ahead, formation.AHEAD_RANGE * c.safety_range))
        b = subtarget.hazard(b, memory.aim, snap.t, c.pd.hazard_release)
        on = subtarget.gate(b, memory.aim, c.pd.hazard_gate, c.pd.gate_band)
    error = formation.slot_error(own, desired, est.course)
    corr, pd_memory = formation.pd_correction(error, memory.pd, c.pd, b, on)
    target = formation.transition(place(before, b, corr), place(after, b, corr), snap.t, t1, t2, *ahead_stagger)
    if c.formation == "track":
        target = formation.ahead_of(target, own, est.ahead_course, formation.AIM_AHEAD)
    fixed = fixed_circles(obstacles)
    if c.follow_trail and len(memory.trail) >= 2 and route.blocked(own, target, fixed, pilot.vessel.model.length / 2.0):
        # The sub-target is behind land from here: restricted water, where the paper's
        # formation contracts to a line. Sail in the leader's wake, which is known to be
        # clear, one tracking distance ahead of the wake point nearest to this vessel.
        return route.along_trail(memory.trail, own, c.horizon * max(est.speed, WAKE_SPEED)), b, pd_memory, False, on, True
    return target, b, pd_memory, False, on, False


def follower_reference(
    pilot: Pilot, snap: Snapshot, obstacles: np.ndarray, memory: Memory, target: np.ndarray, b: float, at_end: bool, est: LeaderView | None
) -> np.ndarray | None:
    """The track f5 holds a follower to at the rollout's times: (S+1, 2), or None.

    Its slot's predicted track in open and restricted water alike; the end slot, held still,
    once the leader has arrived; when the slot is behind land, the leader's wake, run along
    at the speed `slot_target` aims along it with (docs/paper-notes.md, "Followers in the
    leader's wake"); None (the paper's objective) with `formation = "paper"` or without a
    leader estimate.
    """
    c = pilot.controller
    if c.formation != "track":
        return None
    steps = max(1, int(round(c.horizon / c.prediction_step)))
    at = np.linspace(0.0, c.horizon, steps + 1)
    if at_end:
        return np.repeat(np.asarray(target, dtype=float)[None, :], len(at), axis=0)
    track = slot_track(pilot, snap, b, at)
    if track is None:
        return None
    fixed = fixed_circles(obstacles)
    if c.follow_trail and len(memory.trail) >= 2 and route.blocked(snap.state[:2], track[-1], fixed, pilot.vessel.model.length / 2.0):
        if est is None:
            return None
        return route.along_trail(memory.trail, snap.state[:2], at * max(est.speed, WAKE_SPEED))
    return track


def held_decision(state: np.ndarray, command: tuple[float, float], p: VesselModel, c: Controller) -> Decision:
    """A decision that is no choice (the end area's stop, a backing): `command` held, its plan."""
    plan = rollout(state, np.array([command]), p, c.horizon, c.prediction_step)[0][:, [X, Y]]
    return Decision(command, plan, c.horizon / (len(plan) - 1), dict.fromkeys(NAMES, 0.0), c.safety_range, 1, 0, False)


def guarded(snap: Snapshot) -> Snapshot:
    """The snapshot without what no single message may bring into a decision: an unusable
    report is no report, an obstacle or contact row with a non-finite number is not there."""
    reports = {pid: r for pid, r in snap.reports.items() if usable(r)}
    obstacles = snap.obstacles
    if obstacles.ndim != 2 or obstacles.shape[1] != 5:
        obstacles = np.zeros((0, 5))
    elif not np.isfinite(obstacles).all():
        obstacles = obstacles[np.isfinite(obstacles).all(axis=1)]
    contacts = {cid: ct for cid, ct in snap.contacts.items() if np.isfinite((ct.x, ct.y, ct.course, ct.speed)).all()}
    if len(reports) == len(snap.reports) and obstacles is snap.obstacles and len(contacts) == len(snap.contacts):
        return snap
    return replace(snap, reports=reports, obstacles=obstacles, contacts=contacts)


def step(pilot: Pilot, snap: Snapshot, memory: Memory) -> tuple[Output, Memory]:
    """Decide one control tick: target, internal obstacles, thrust limit, CAS (sec. III-IV)."""
    snap = guarded(snap)
    c, v = pilot.controller, pilot.vessel
    p = v.model
    drift = None
    if c.estimate_current:
        memory = replace(memory, drift=drift_estimate.update(memory.drift, snap.t, snap.state, memory.last_command, p, c, pilot.interval))
        drift = np.array(memory.drift.value)
    obstacles = detected(snap.obstacles, snap.state[:2], c)
    fixed = fixed_circles(obstacles)
    rpm_limit = p.max_rpm
    pd_memory = memory.pd
    reference = None
    if c.route:
        memory = remember_circles(memory, fixed)
    steer = course = slots = None  # course: the leader's, for a follower's turn (`turning`)
    if snap.role == "leader":
        target, steer, rpm_limit, memory = lead.leader_plan(pilot, snap, memory, fixed)
        slots = lead.slot_offsets(pilot, snap, target, obstacles) if c.formation == "track" else None
        b, at_end = 1.0, True
    else:
        memory = remember_trail(memory, snap)
        est = leader_estimate(snap, c, pilot.interval)
        target, b, pd_memory, at_end, aim = follower_target(pilot, snap, obstacles, memory, est)
        memory = replace(memory, aim=aim)
        reference = follower_reference(pilot, snap, obstacles, memory, target, b, at_end, est)
        if est is not None and not at_end and reference is not None:
            course = est.course
    memory = replace(memory, turn=turning.update(memory.turn, float(snap.state[PSI]), course))
    peers, traffic, modes = groups.others(pilot, snap)

    arrived = memory.arrived or (at_end and float(np.hypot(*(snap.state[:2] - target))) <= c.goal_radius)
    back = None
    if c.escape and not arrived:
        wedge, back = escape.update(memory.wedge, snap.t, snap.state, float(np.hypot(*snap.state[3:5])), fixed, p)
        memory = replace(memory, wedge=wedge)
    if arrived:
        # Inside the end area: thruster to zero, rudder amidships (docs/paper-notes.md, "The end areas"); the plan shows the drift.
        decision = held_decision(snap.state, (0.0, 0.0), p, c)
    elif back is not None:  # wedged against land: astern (docs/paper-notes.md, "A way out (astern)")
        decision = held_decision(snap.state, back, p, c)
    else:
        last = memory.last_command if memory.last_command is not None else (float(snap.state[6]), float(snap.state[8]))
        # Followers steer for sub-targets that move with the leader (and for its wake when
        # those are behind land); only whoever leads without a route aims past circles that
        # block its goal (a route's leg already passes the circles it knows).
        detour = c.detour and snap.role == "leader" and steer is None
        bias = 0.0 if drift is None else drift_estimate.rudder_bias(snap.state, memory.drift.yaw, p)
        ships = None
        if c.weights.colregs > 0.0:  # the target ships: the detected moving obstacles
            movers = obstacles[np.hypot(obstacles[:, 3], obstacles[:, 4]) > 0.0] if len(obstacles) else np.zeros((0, 5))
            memory = replace(memory, encounters=colregs.remember(memory.encounters, movers, snap.state, snap.t))
            ships = (movers, memory.encounters)
        aim = target if steer is None else steer
        if ships is not None and reference is not None:  # a follower keeps a stand-on vessel's course and speed
            aim, reference = colregs.hold(ships, snap.state, p.length / 2.0, c.colregs, c.horizon, aim, reference)
        unwind = turning.unwinding(memory.turn, c.unwind_after)
        end_slot = snap.role != "leader" and at_end and reference is not None
        decision = decide(snap.state, last, aim, obstacles, peers, p, c, pilot.interval, rpm_limit, detour, reference, drift, bias, ships, traffic, unwind, end_slot, slots)
    out = Output(
        command=decision.command,
        plan=decision.plan,
        plan_step=decision.plan_step,
        target=(float(target[0]), float(target[1])),
        arrived=arrived,
        hazard=b,
        fallback=decision.fallback,
        peer_modes=modes,
        rpm_limit=rpm_limit,
        drift=None if drift is None else memory.drift.value,
        backing=back is not None,
    )
    return out, replace(memory, last_command=decision.command, pd=pd_memory, arrived=arrived)  # trail kept

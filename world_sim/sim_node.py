"""The world simulator's shell: the clock, truth records, the run directory.

Per control tick k: publish the tick (with the agents it waits for) and every vessel's
state; wait at the lockstep barrier (`world_sim.barrier`) for the obstacle report of tick
k and the command of every live agent; record; integrate to tick k+1.
With `realtime`, the tick's deadline is the wall clock instead of the barrier.

Ground truth is the simulator's own: it builds the obstacle field from the scenario and seed
and judges collisions, clearance and the indices against it (the generator's reports are what
the agents sense; one that differs is an event). Commands pass `world_sim.admission` first.
The run directory is streamed per tick; any abnormal end closes metrics.json with
`completed: false` and a `reason` (`world_sim.rundir`).
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from fleet.core import groups
from fleet.core.model import X, Y, course, speed
from fleet.core.params import Scenario
from fleet.wire import messages
from fleet.wire.bus import Bus
from fleet.wire.inbox import Inbox, Liveliness
from fleet.wire.validate import Validator
from world_sim import obstacle_node, obstacles, rundir
from world_sim.admission import Admission
from world_sim.barrier import Barrier
from world_sim.world import World

log = logging.getLogger(__name__)
NAME = "world-sim"
# s the simulator waits at the end for every live node's counters (metrics.json's nodes, comms,
# rejections), and how often it sends the final tick again meanwhile (`world_sim.sim_node.collect_stats`)
STATS_WAIT, STATS_ASK = 10.0, 0.5
SLOW_FAULT = 5.0  # s: a fault that takes longer than this to take effect is logged (a sign of a link in trouble)
ANNOUNCE_AGAIN = 1.0  # s between announcements of a fault that has not taken effect yet


class StartupError(RuntimeError):
    """The nodes of a run did not all come up."""


class Simulator:
    """The world simulator node."""

    def __init__(
        self,
        bus: Bus,
        scenario: Scenario,
        run_name: str,
        out_dir: Path | None,
        realtime: float | None = None,
        startup_timeout: float = 60.0,
        step_timeout: float = 30.0,
        meta: dict | None = None,
    ) -> None:
        self.bus, self.scenario, self.out_dir, self.realtime = bus, scenario, out_dir, realtime
        self.startup_timeout, self.step_timeout = startup_timeout, step_timeout
        self.keys, self.world = messages.Keys(run_name), World(scenario)
        self.inbox, self.barrier = Inbox(), Barrier(step_timeout)
        self.field = obstacles.build(scenario)
        self.admission = Admission(scenario, self.field, obstacle_node.NAME)
        self.sent_ticks: set[tuple[int, bool]] = set()  # the clock's own ticks, heard back
        self.lost: set[str] = set()  # agents whose token went during the run
        self.writer: rundir.Writer | None = None
        self.obstacle_gen_alive = False
        self.stats: dict[str, messages.Stats] = {}
        self.timing: list[tuple[float, str, float]] = []
        self.meta, self.agent_ids = meta or {}, [v.id for v in scenario.vessels]
        self.finished = False  # after the last tick, agents leaving is not news
        self.fault_stage: dict[int, int] = {}  # index into scenario.faults -> 0 pending, 1 under way, 2 over
        self.hears: dict[str, set[str]] = {}  # which nodes each agent says it hears
        self.faulted: set[str] = set()  # agents a fault is taking down now
        self.phases: dict[str, float] = dict.fromkeys(("publish_s", "barrier_s", "cpu_s"), 0.0)  # the loop's own time, s
        self.validator = Validator(scenario)

    @property
    def alive(self) -> set[str]:
        """The agent ids with a live token (the barrier waits for them)."""
        return self.barrier.alive

    def start(self) -> None:
        k, put = self.keys, self.inbox.put
        self.bus.use(self.validator)
        self.bus.subscribe(k.all_commands, messages.Command, put)
        self.bus.subscribe(k.clock, messages.Tick, put, remote=True)  # only to count forged ticks
        self.bus.subscribe(k.obstacles, messages.Obstacles, put)
        self.bus.subscribe(k.stats, messages.Stats, put)
        self.bus.subscribe(k.events, messages.Event, put)
        self.bus.subscribe(k.links, messages.Event, self.on_links)
        self.bus.watch(k.alive_any("agent"), self.inbox.watcher())
        self.bus.watch(k.alive_any("obstacle-gen"), self.inbox.watcher())
        self.bus.serve(k.scenario, self.scenario.text.encode())
        self.bus.token(k.alive("world-sim", NAME))

    def on_links(self, event: messages.Event) -> None:
        """An agent's announcement of what it hears, on the bus's thread (events go apart)."""
        links = messages.Links.of(event)
        if links is not None:
            self.inbox.put(links)

    def take(self, item: object) -> None:
        """File one inbox item (None: nothing came)."""
        match item:
            case messages.Command():
                live = self.alive | self.barrier.rejoining
                if self.admission.command(item, self.world.k, live, self.barrier.commands.get(item.sender)):
                    self.barrier.take(item)
            case messages.Obstacles():
                if self.admission.obstacles(item, self.world.t if item.k == self.world.k else item.t):
                    self.barrier.take(item)
            case messages.Tick() if item.sender != NAME or (item.k, item.done) not in self.sent_ticks:
                self.admission.rejected["tick_forged"] += 1
            case Liveliness(role="agent", name=vessel, alive=up) if vessel in self.agent_ids:
                if up:
                    if self.barrier.up(vessel) and vessel in self.lost and not self.finished:
                        self.lost.discard(vessel)
                        self.world.events.append({"t": self.world.t, "kind": "agent_back", "vessel": vessel})
                elif vessel in self.alive and not self.finished:
                    if self.barrier.down(vessel, at_once=self.realtime is not None or vessel in self.faulted):
                        self.lose(vessel)
            case Liveliness(role="obstacle-gen", alive=up):
                self.obstacle_gen_alive = up
            case messages.Stats():
                self.stats[item.name] = item
            case messages.Links():
                self.hears[item.vessel] = set(item.hears)
            case messages.Event() if item.sender != NAME:
                self.admission.rejected["event_sender"] += 1  # only the simulator tells what happened

    def lose(self, vessel: str) -> None:
        self.lost.add(vessel)
        self.world.events.append({"t": self.world.t, "kind": "agent_lost", "vessel": vessel})
        log.warning("world-sim: lost agent %s at t=%.1f", vessel, self.world.t)

    def poll(self, timeout: float = 0.05) -> None:
        """Take what has arrived, waiting up to `timeout` s for something; then the agents in doubt too long are lost."""
        for item in self.inbox.get_all(timeout) or [None]:
            self.take(item)
        for vessel in self.barrier.confirm():
            self.lose(vessel)

    def wait_for_nodes(self) -> None:
        """Block until every agent and the obstacle generator hold a liveliness token."""
        deadline = time.monotonic() + self.startup_timeout
        while not (self.obstacle_gen_alive and self.alive >= set(self.agent_ids) and not unheard(self, self.agent_ids)):
            if time.monotonic() > deadline:
                missing = sorted(set(self.agent_ids) - self.alive) + ([] if self.obstacle_gen_alive else ["obstacle-gen"])
                raise StartupError(f"nodes did not come up within {self.startup_timeout:.0f} s: {', '.join(missing or unheard(self, self.agent_ids))}")
            self.poll(0.1)

    def emit(self, kind: str, **data: object) -> Callable[[], None]:
        """Record an event and tell the run (the launcher acts on process faults); returns
        what publishes the same event again (a fault is announced until it takes effect)."""
        self.world.events.append({"t": self.world.t, "kind": kind, **data})
        event = messages.Event(sender=NAME, t=self.world.t, kind=kind, data=dict(data))
        self.bus.publish(self.keys.events, event)
        return lambda: self.bus.publish(self.keys.events, event)

    def wait_token(self, vessel: str, up: bool, timeout: float, again: Callable[[], None] | None = None) -> bool:
        """Wait until an agent's liveliness is as wanted (a fault has taken effect); one
        coming back must also hear every live agent, or it would miss their reports.
        again: announces the fault once more, every ANNOUNCE_AGAIN s while it waits (an
        announcement lost on the way leaves the fault unplayed; the launcher plays it once)."""
        started = announced = time.monotonic()
        while (vessel in self.alive) != up or (up and not linked(self, vessel)):
            if again is not None and time.monotonic() - announced > ANNOUNCE_AGAIN:
                again()
                announced = time.monotonic()
            if time.monotonic() - started > timeout:
                gaps = "; ".join(unheard(self, (vessel,))) if up and vessel in self.alive else "its token"
                log.warning("world-sim: %s did not %s within %.0f s (%s)", vessel, "come back" if up else "go", timeout, gaps)
                return False
            self.poll()
        if time.monotonic() - started > SLOW_FAULT:
            log.warning("world-sim: %s took %.1f s to %s", vessel, time.monotonic() - started, "come back" if up else "go")
        return True

    def apply_faults(self, t: float) -> None:
        """Start and end the scenario's process faults at their simulation times.

        The simulator holds the clock until the fault has taken effect (the agent's token
        has gone, or come back), so a lockstep run with process faults repeats exactly.
        """
        for i, fault in enumerate(self.scenario.faults):
            stage = self.fault_stage.get(i, 0)
            if stage == 0 and t >= fault.at - 1e-9:
                self.faulted.add(fault.vessel)  # its token's going is the fault's doing: no grace
                if fault.vessel in self.barrier.doubtful and self.barrier.down(fault.vessel, at_once=True):
                    self.lose(fault.vessel)
                again = self.emit("fault", vessel=fault.vessel, fault=fault.kind, duration=fault.duration)
                self.wait_token(fault.vessel, up=False, timeout=15.0, again=again)
                wait_unheard(self, fault.vessel, timeout=15.0)
                self.faulted.discard(fault.vessel)
                self.fault_stage[i] = 1 if fault.kind in ("pause", "restart") else 2
            elif stage == 1 and t >= fault.at + fault.duration - 1e-9:
                again = self.emit("fault", vessel=fault.vessel, fault="resume" if fault.kind == "pause" else "rejoin")
                if self.wait_token(fault.vessel, up=True, timeout=60.0, again=again):
                    self.barrier.rejoining.add(fault.vessel)
                self.fault_stage[i] = 2

    def elect(self, alive: tuple[str, ...]) -> None:
        """Follow the agents' leader election, each formation within itself; record a change
        (naming the formation when the scenario has more than one)."""
        leaders = self.world.leaders
        for name, leader in groups.elect(self.scenario.vessels, alive).items():
            if leader is not None and leader != leaders[name]:
                leaders[name] = leader
                self.emit("leader_change", vessel=leader, **({"formation": name} if len(leaders) > 1 else {}))

    def run(self, progress: Callable[[float, float], None] | None = None) -> dict:
        """Run the scenario to its end; write the run directory; return metrics.

        On any exception (Ctrl-C, SIGTERM as `shell.Stop`, a lost generator) metrics.json is
        closed with what the run has so far, `completed: false` and the reason, and it is raised on.
        """
        started = time.monotonic()
        if self.out_dir is not None:
            self.writer = rundir.Writer(self.out_dir, self.scenario)
        try:
            self.start()
            self.wait_for_nodes()
            started, cpu = time.monotonic(), time.process_time()
            self.loop(started, progress)
            self.phases["cpu_s"] = time.process_time() - cpu
        except BaseException as exc:
            self.finish(time.monotonic() - started, reason=rundir.reason_of(exc))
            raise
        wall = time.monotonic() - started
        self.finished = True
        collect_stats(self, messages.Tick(sender=NAME, k=self.world.k, t=self.world.t, alive=(), done=True))
        return self.finish(wall)

    def loop(self, started: float, progress: Callable[[float, float], None] | None) -> None:
        """Tick by tick to the end of the scenario, the run directory flushed after each."""
        world, run = self.world, self.scenario.run
        while True:
            k, t = world.k, world.t
            self.apply_faults(t)
            waiting = tuple(sorted(self.alive))
            self.elect(waiting)
            if self.realtime:
                while time.monotonic() < started + t / self.realtime:
                    self.poll(max(0.0, started + t / self.realtime - time.monotonic()))
            publish_tick(self, k, t, waiting)
            tick_cmds, obs = self.collect(k, t, waiting, started)
            targets = {}
            for vessel, cmd in tick_cmds.items():
                world.command(vessel, (cmd.delta, cmd.n))
                targets[vessel] = (float(cmd.target[0]), float(cmd.target[1]))
                self.timing.append((t, vessel, cmd.T))
            if self.admission.mismatch_began(k):
                world.events.append({"t": t, "kind": "obstacles_mismatch", "sender": obs.sender})
            circles = self.field.at(t)  # the truth, whatever the report said
            world.record(circles, targets)
            if self.writer is not None:
                self.writer.flush(world, self.timing)
            if progress is not None:
                progress(t, run.duration)
            if world.done(self.alive):
                break
            world.advance(circles, self.field.ids)

    def publish_clock(self, tick: messages.Tick) -> None:
        """A tick on the clock, remembered so that it is known when heard back."""
        self.sent_ticks.add((tick.k, tick.done))
        self.bus.publish(self.keys.clock, tick)

    def collect(self, k: int, t: float, waiting: tuple[str, ...], started: float) -> tuple[dict[str, messages.Command], messages.Obstacles]:
        """Tick k's commands and obstacle report: every live agent's (lockstep), or what came
        by the tick's wall-clock deadline (realtime)."""
        deadline = None
        if self.realtime:
            deadline = started + (t + self.scenario.run.control_interval) / self.realtime
        waited = time.perf_counter()
        out = self.barrier.collect(
            k,
            poll=self.poll,
            resend=lambda owed: publish_tick(self, k, t, waiting, only=owed),
            generator_alive=lambda: self.obstacle_gen_alive,
            deadline=deadline,
        )
        self.phases["barrier_s"] += time.perf_counter() - waited
        return out

    def finish(self, wall: float, reason: str | None = None) -> dict:
        """metrics.json from the world and the nodes' counters; the run directory closed."""
        result = metrics_of(self, wall, reason)
        if self.writer is not None:
            self.writer.close(self.world, self.timing, result)
            self.writer = None
        return result


def collect_stats(sim: Simulator, final: messages.Tick, timeout: float = STATS_WAIT) -> None:
    """Publish the final tick and wait for the end-of-run counters of every node still
    alive, sending the tick again every STATS_ASK s to those not heard from (a node's
    counters can be lost as it closes its session; each lingers to answer:
    `fleet.wire.inbox.linger`). Those missing after `timeout` s are named in the log."""
    expected = {f"vessel-agent:{v}" for v in sim.alive} | ({"obstacle-gen"} if sim.obstacle_gen_alive else set())
    deadline = time.monotonic() + timeout
    asked = 0.0
    while missing := expected - set(sim.stats):
        if time.monotonic() > deadline:
            log.warning("world-sim: no end-of-run counters from %s in %.0f s", ", ".join(sorted(missing)), timeout)
            return
        if time.monotonic() - asked > STATS_ASK:
            sim.publish_clock(final)
            asked = time.monotonic()
        sim.poll()


def wait_unheard(sim: Simulator, vessel: str, timeout: float) -> bool:
    """Wait until no other live agent hears an agent whose fault has begun.

    Over Zenoh each process drops a frozen peer when its own lease on that peer runs
    out, not when the simulator's does; a peer still holding its link when the frozen
    one thaws can be left with half a session (its declarations are not sent again, so
    the two never hear each other: eclipse-zenoh/zenoh#2806 describes the same split).
    So the clock moves on only once every agent has said that it no longer hears it.
    """
    started = time.monotonic()
    while heard_by := sorted(o for o in sim.alive - {vessel} if vessel in sim.hears.get(o, set())):
        if time.monotonic() - started > timeout:
            log.warning("world-sim: %s still heard by %s %.0f s into its fault", vessel, ", ".join(heard_by), timeout)
            return False
        sim.poll()
    return True


def linked(sim: Simulator, vessel: str) -> bool:
    """Whether an agent and every other live agent hear each other (their links are up:
    over Zenoh peers do not relay, and a link's declarations come before its tokens)."""
    return not unheard(sim, (vessel,))


def unheard(sim: Simulator, vessels: Iterable[str]) -> list[str]:
    """Who does not hear whom between each of `vessels` and the live nodes, each once, sorted:
    ["follower1 does not hear follower2", ...]. A vessel must hear every other live agent and
    the obstacle generator (its obstacle reports come over a link of their own), and every
    other live agent must hear it."""
    gaps: set[tuple[str, str]] = set()
    for v in vessels:
        others = sim.alive - {v}
        hears = sim.hears.get(v, set())
        gaps |= {(v, o) for o in others | ({"obstacle-gen"} if sim.obstacle_gen_alive else set()) if o not in hears}
        gaps |= {(o, v) for o in others if v not in sim.hears.get(o, set())}
    return [f"{a} does not hear {b}" for a, b in sorted(gaps)]


def publish_tick(sim: Simulator, k: int, t: float, waiting: tuple[str, ...], only: set[str] | None = None) -> None:
    """The tick and every vessel's state (or only some vessels', when resending)."""
    started, world = time.perf_counter(), sim.world
    sim.validator.at(k)  # the window of what the simulator accepts follows its clock
    sim.publish_clock(messages.Tick(sender=NAME, k=k, t=t, alive=waiting))
    for i, (vessel, (ids, rows)) in enumerate(zip(sim.agent_ids, radar(world))):
        if only is None or vessel in only:
            state = messages.State(sender=NAME, k=k, t=t, vessel=vessel, x=world.states[i], contact_ids=tuple(ids), contacts=rows)
            sim.bus.publish(sim.keys.state(vessel), state)
    sim.phases["publish_s"] += time.perf_counter() - started


def radar(world: World) -> list[tuple[list[str], np.ndarray]]:
    """Every vessel's radar contacts, in vessel order: `World.contacts` of each, in one pass.

    The distances as one array per vessel and each vessel's course and speed once per
    tick, instead of per pair: the same numbers bit for bit (the same float operations)."""
    states, ids = world.states, world.ids
    d_a = world.scenario.controller.detection_range
    kinematics = [(states[j, X], states[j, Y], course(states[j]), speed(states[j])) for j in range(len(ids))]
    out = []
    for i in range(len(ids)):
        near = np.flatnonzero(np.hypot(states[:, X] - states[i, X], states[:, Y] - states[i, Y]) <= d_a)
        js = [int(j) for j in near if j != i]
        out.append(([ids[j] for j in js], np.array([kinematics[j] for j in js]).reshape(-1, 4)))
    return out


def metrics_of(sim: Simulator, wall: float, reason: str | None) -> dict:
    """metrics.json of a simulator's run so far (`reason`: why it ended early, or None)."""
    stats = sorted(sim.stats.values(), key=lambda s: s.name)
    nodes = [{"name": NAME, "pid": os.getpid(), "host": socket.gethostname()}]
    nodes += [{"name": s.name, "pid": s.pid, "host": s.host} for s in stats]
    return rundir.summarise(
        sim.scenario,
        sim.world,
        sim.timing,
        wall_time=wall,
        nodes=nodes,
        comms=rundir.comms_of(stats, sum(sim.bus.rejected.values())),
        rejected=rundir.rejections({NAME: sim.bus.rejection_counts()} | {s.name: s.counters.get("rejections", {}) for s in stats}, {NAME: sim.admission.rejected}),
        node_counters={NAME: sim_counters(sim)} | {s.name: {k: v for k, v in s.counters.items() if k not in ("links", "rejections")} for s in stats},
        meta=sim.meta,
        reason=reason,
    )


def sim_counters(sim: Simulator) -> dict[str, float]:
    """The simulator's own loop counters: CPU, publishing ticks and states, waiting at the barrier (and its resends), its bus."""
    return {k: round(v, 4) for k, v in sim.phases.items()} | sim.bus.timers() | {"ticks": sim.world.k + 1, "resends": sim.barrier.resends}


def run(bus: Bus, scenario: Scenario, run_name: str, out_dir: Path | None, **kw: Any) -> dict:
    """Run the simulator node to the end of the scenario."""
    return Simulator(bus, scenario, run_name, out_dir, **kw).run()


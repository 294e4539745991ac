"""The vessel agent's shell: gather a snapshot for each tick, decide, publish report and command.

Lockstep (docs/architecture.md, "A tick in lockstep"): deciding tick k, the agent waits for its own state of tick k,
the obstacle report of tick k and the tick-(k-1) report of every peer that the simulator
listed as alive at both k-1 and k; the fault layer (`fleet.wire.faults`) then decides which of
those reports were lost and when the others became visible, and the pilot uses the newest
visible report of each peer no newer than k-1. What arrives first never changes a
decision, so a run is a pure function of its scenario and seed, faults included.

Who leads is elected from the simulator's list of live agents (`formation.elect_leader`,
over the agent's own formation only: `fleet.core.groups`), so every agent agrees on it
without a message of its own, and a follower never takes another formation's leader.

An agent that missed ticks (paused, restarted) rejoins without waiting for peers and
without the reports it held from before: the reports it missed are gone, as they would be
on a real link. In realtime mode it decides as soon as its state and the obstacles are in.

A report owed is waited for as long as it takes, whatever this agent's own view of its
peers' tokens (`Agent.ready`): only a peer whose token has been gone for `peer_wait` s is
taken for dead and decided without. A message lost on a link that dropped and came back
(a starved process's lease) is sent again: hearing its tick a second time after deciding
it (the simulator resends a tick some agent is late on), or a second time while it still waits
on it (two agents may each wait on the other's lost report), an agent republishes its last two
reports and its command, the same bytes, which receivers that hold them drop as duplicates.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from fleet.core import groups
from fleet.core.model import course, speed
from fleet.core.params import Scenario
from fleet.wire import messages
from fleet.wire.bus import Bus
from fleet.wire.faults import Fate, FaultLayer
from fleet.wire.inbox import Inbox, Liveliness, sign_off
from fleet.wire.validate import Validator
from vessel_agent import drift as drift_estimate
from vessel_agent import formation, pilot

log = logging.getLogger(__name__)
SIM_GRACE = 60.0  # s without the simulator's token before an agent gives up (a cut link may heal)
# s: an agent that has decided nothing for this long (starting, rejoining, the clock held for
# a fault) says again what it hears. Over Zenoh an announcement published before the link to
# the simulator carries it is lost, and the simulator holds a rejoin until it knows the links
# are up (`world_sim.sim_node.linked`). The same content each time: idempotent.
ANNOUNCE_EVERY = 1.0
# s of wall clock without a decision after which a gap in the ticks is a rejoin (the agent was
# away: paused, its process stopped, cut off), not ticks skipped under load at realtime pace.
# Three of the bus's 1 s leases: by then every peer has dropped its token.
AWAY_AFTER = 3.0
# who alone may send the clock and the obstacle reports (world_sim.sim_node.NAME, world_sim.obstacle_node.NAME)
CONTROL: dict[type, str] = {messages.Tick: "world-sim", messages.Obstacles: "obstacle-gen"}


@dataclass(frozen=True)
class Control:
    """A process fault played on the in-memory bus: kill, pause or resume (Zenoh uses real signals)."""

    what: str


class Agent:
    """One vessel's agent process (or thread, on the in-memory bus)."""

    def __init__(self, bus: Bus, scenario: Scenario, vessel_id: str, run_name: str, realtime: bool = False, peer_wait: float = 10.0) -> None:
        self.bus, self.scenario, self.id, self.realtime, self.peer_wait = bus, scenario, vessel_id, realtime, peer_wait
        self.keys = messages.Keys(run_name)
        self.pilot = pilot.Pilot.from_scenario(scenario, vessel_id)
        self.memory = pilot.Memory()
        self.faults = FaultLayer(scenario.comms, scenario.run.seed, vessel_id, tuple(v.id for v in scenario.vessels))
        self.inbox = Inbox()
        self.ticks: dict[int, messages.Tick] = {}
        self.states: dict[int, messages.State] = {}
        self.obstacles: dict[int, messages.Obstacles] = {}
        self.peers = PeerReports()
        self.alive_peers: set[str] = set()
        self.counters: Counter[str] = Counter()
        self.waiting_since: float | None = None
        self.last_decided: int | None = None
        self.last_alive: tuple[str, ...] = ()
        self.paused = False
        self.leader: str | None = None
        self.sim_lost_at: float | None = None
        self.heard_nodes: set[str] = set()  # other nodes whose tokens reach this one (obstacle-gen)
        self.sent: dict[str, tuple[str, bytes]] = {}  # report, report-1, command: key and payload, for a resend
        self.announced = self.active = time.monotonic()  # its last announcement, its last decision (wall s)
        self.ended = False  # the simulator's final tick came (then it lingers: `fleet.wire.inbox.linger`)

    def start(self) -> None:
        k, put = self.keys, self.inbox.put
        self.bus.use(Validator(self.scenario))  # nothing out of shape, range or window reaches the pilot
        self.bus.subscribe(k.clock, messages.Tick, put)
        self.bus.subscribe(k.state(self.id), messages.State, put)
        self.bus.subscribe(k.obstacles, messages.Obstacles, put)
        self.bus.subscribe(k.all_reports, messages.Report, put, remote=True)  # not its own back
        for role in ("agent", "world-sim", "obstacle-gen"):
            self.bus.watch(k.alive_any(role), self.inbox.watcher())
        self.warm_up()
        self.bus.token(k.alive("agent", self.id))
        self.announce()

    def warm_up(self) -> None:
        """Throwaway decisions before the token goes up (`warm_up`); the cost is the `warmup_ms` counter."""
        started = time.perf_counter()
        warm_up(self.pilot, self.scenario, self.id)
        self.counters["warmup_ms"] = round(1e3 * (time.perf_counter() - started))

    def run(self, idle_timeout: float = 120.0) -> None:
        """Serve ticks until the run is done, the simulator is gone, or a `kill` control."""
        self.start()
        last_seen, cpu = time.monotonic(), time.process_time()
        while True:
            items = self.inbox.get_all(0.2)  # a batch, then one look at what is ready
            if items:
                last_seen = time.monotonic()
                if not all(self.take(item) for item in items):
                    break
            elif time.monotonic() - last_seen > idle_timeout:
                log.warning("%s: nothing heard for %.0f s, stopping", self.id, idle_timeout)
                break
            if self.sim_lost_at is not None and time.monotonic() - self.sim_lost_at > SIM_GRACE:
                log.warning("%s: the simulator is gone, stopping", self.id)
                break
            if self.paused:
                continue
            if time.monotonic() - max(self.active, self.announced) > ANNOUNCE_EVERY:
                self.announce()  # deciding nothing for a while: see ANNOUNCE_EVERY
            next_k = 0 if self.last_decided is None else self.last_decided + 1
            ready = [k for k in self.states if k >= next_k and self.ready(k)]
            if ready:
                k = max(ready)
                self.decide(k)
                self.forget(k)
        self.counters["cpu_s"] = round(time.process_time() - cpu, 3)  # every thread of the process, serving
        self.publish_stats()

    def take(self, item: object) -> bool:
        """File one inbox item; False when the agent should stop."""
        match item:
            case Control(what=what):
                return self.control(what)
            case _ if self.paused:
                pass  # a paused process hears nothing
            case messages.Tick() | messages.Obstacles() if item.sender != CONTROL[type(item)]:
                self.counters[f"forged_{messages.KINDS[type(item)]}"] += 1  # the clock is the simulator's alone
            case messages.Tick(done=True):
                self.ended = True
                return False
            case messages.Tick() if item.k == self.last_decided:
                self.resend()  # the simulator is still waiting on this tick: someone missed something
            case messages.Tick():
                if item.k in self.ticks and item.k - 1 == self.last_decided:
                    self.resend()  # maybe its report of k-1, lost to a peer it waits on in turn
                self.ticks[item.k] = item
            case messages.State():
                self.states[item.k] = item
            case messages.Obstacles():
                self.obstacles[item.k] = item
            case messages.Report() if item.sender != self.id:
                self.hear(item)
            case Liveliness(role="agent", name=peer, alive=up):
                (self.alive_peers.add if up else self.alive_peers.discard)(peer)
                self.announce()
            case Liveliness(role="obstacle-gen", alive=up):
                (self.heard_nodes.add if up else self.heard_nodes.discard)("obstacle-gen")
                self.announce()
            case Liveliness(role="world-sim", alive=up):
                # A node that was frozen sees every token vanish when it thaws, the simulator's
                # too, until its links are back: only a simulator gone for a while ends the agent.
                self.sim_lost_at = None if up else time.monotonic()
                if up:
                    self.announce()  # the simulator subscribes before it declares its token
        return True

    def hear(self, report: messages.Report) -> None:
        """A peer's report reached this agent: the fault layer says whether and when it lands."""
        self.peers.hear(report, self.faults.fate(report.sender, report.k, report.t))

    def resend(self) -> None:
        """Republish the last two reports and the last command, byte for byte (see the module docstring)."""
        self.counters["resends"] += 1  # heard a tick again that it had decided
        for key, payload in self.sent.values():
            self.bus.publish_raw(key, payload)

    def publish(self, key: str, msg: messages.Report | messages.Command, kept: str) -> None:
        """Publish a message and keep its payload under `kept` for `resend`."""
        self.sent[kept] = (key, self.bus.seal(key, msg))
        self.bus.publish_raw(*self.sent[kept])

    def announce(self) -> None:
        """Tell the simulator which nodes this one can hear (see `messages.Links`)."""
        self.announced = time.monotonic()
        links = messages.Links(vessel=self.id, hears=frozenset(self.alive_peers | self.heard_nodes))
        self.bus.publish(self.keys.links_of(self.id), links.event())

    def control(self, what: str) -> bool:
        """Process faults on the in-memory bus: kill, pause, resume (Zenoh uses real signals)."""
        token = self.keys.alive("agent", self.id)
        if what == "kill":
            return False
        if what == "pause":
            self.paused = True
            self.bus.drop_token(token)
        elif what == "resume":
            self.paused = False
            self.ticks.clear(), self.states.clear(), self.obstacles.clear(), self.bus.token(token), self.announce()
        return True

    def ready(self, k: int) -> bool:
        """Whether tick k's inputs are all in (lockstep), or enough of them (realtime)."""
        if k not in self.states or k not in self.obstacles or k not in self.ticks:
            return False
        if self.realtime or self.last_decided != k - 1:
            return True  # the first tick, or rejoining: no report of k-1 is owed to us
        # owed: the report of k-1 of every peer the simulator lists as alive at k-1 and k (it
        # answered tick k-1, so it published that report first), whatever its token here says
        missing = [p for p in self.ticks[k].alive if p != self.id and p in self.last_alive and not self.peers.heard_from(p, k - 1)]
        if not missing:
            self.waiting_since = None
            return True
        now = time.monotonic()
        if self.waiting_since is None:
            self.waiting_since = now
        if any(p in self.alive_peers for p in missing) or now - self.waiting_since <= self.peer_wait:
            return False  # on its way (or resent: `resend`)
        log.warning("%s: tick %d: %s gone for %.0f s without its report, deciding without", self.id, k, sorted(missing), self.peer_wait)
        self.counters["late_peers"] += 1
        self.waiting_since = None
        return True

    def snapshot(self, k: int) -> pilot.Snapshot:
        state, tick = self.states[k], self.ticks[k]
        reports = self.peers.visible(k - 1, state.t)
        contacts = {cid: pilot.Contact(cid, *map(float, row)) for cid, row in zip(state.contact_ids, state.contacts)}
        leader = formation.elect_leader(self.pilot.fleet, set(tick.alive) | {self.id})  # its own formation; see Snapshot.live
        role = "leader" if leader == self.id else "follower"
        live = frozenset(tick.alive) | {self.id}
        return pilot.Snapshot(
            t=state.t,
            state=state.x,
            obstacles=self.obstacles[k].circles,
            contacts=contacts,
            reports=reports,
            role=role,
            leader_id=leader or self.id,
            live=live,
        )

    def decide(self, k: int) -> None:
        if self.last_decided is not None and k > self.last_decided + 1:
            # A gap: what it held from before is dropped, but not the reports of tick k or
            # later that faster peers may have sent already (they are owed to the next
            # decision, whatever the order of arrival). In lockstep a gap is always a rejoin
            # (`ready`); at realtime pace only after AWAY_AFTER without a decision.
            away = not self.realtime or time.monotonic() - self.active > AWAY_AFTER
            self.counters["rejoins"] += int(away)
            self.peers.drop_before(k)
        self.counters["skipped_ticks"] += k - (0 if self.last_decided is None else self.last_decided + 1)
        snap = self.snapshot(k)
        if snap.leader_id != self.leader and self.leader is not None:
            log.warning("%s: t=%.0f: %s leads now", self.id, snap.t, snap.leader_id)
        self.leader = snap.leader_id
        started, cpu = time.perf_counter(), time.thread_time()
        out, self.memory = pilot.step(self.pilot, snap, self.memory)
        elapsed = time.perf_counter() - started
        self.counters["decide_s"] += time.thread_time() - cpu  # CPU; T is the wall time
        for mode in out.peer_modes.values():
            self.counters[f"peer_{mode}"] += 1
        self.counters["fallback"] += int(out.fallback)
        self.counters["backing"] += int(out.backing)  # ticks backing out of a wedge (`escape`)
        x = snap.state
        # over ground when the vessel estimates its drift; else through the water, as the paper
        crs, spd = (course(x), speed(x)) if out.drift is None else drift_estimate.over_ground(x, out.drift)
        report = messages.Report(
            sender=self.id, k=k, t=snap.t, role=snap.role, x=float(x[0]), y=float(x[1]), course=crs, speed=spd,
            n=float(x[8]), arrived=out.arrived, plan=out.plan, plan_step=out.plan_step,
        )
        command = messages.Command(
            sender=self.id, k=k, t=snap.t, delta=out.command[0], n=out.command[1], target=np.asarray(out.target),
            T=elapsed, arrived=out.arrived, fallback=out.fallback, peer_modes=out.peer_modes,
        )
        self.sent.pop("report-1", None)
        if "report" in self.sent:
            self.sent["report-1"] = self.sent.pop("report")  # the report of k-1 stays owed during tick k
        self.publish(self.keys.report(self.id), report, "report")
        self.publish(self.keys.command(self.id), command, "command")
        self.counters["decisions"] += 1
        self.last_decided, self.last_alive = k, self.ticks[k].alive
        self.active = time.monotonic()

    def forget(self, k: int) -> None:
        """Drop inputs no later decision can use (keep reports as old as the horizon)."""
        for store in (self.ticks, self.states, self.obstacles):
            for j in [j for j in store if j <= k]:
                del store[j]
        self.peers.forget(k, k - int(self.scenario.controller.horizon / self.scenario.run.control_interval) - 2)

    def publish_stats(self) -> None:
        """Publish the end-of-run counters (and after the final tick stay to answer its repeats)."""
        counters = dict(self.counters) | self.bus.timers() | {
            "rejected": sum(self.bus.rejected.values()),
            "rejections": self.bus.rejection_counts(),
            "links": self.faults.summary(),
        }
        stats = messages.Stats(sender=self.id, name=f"vessel-agent:{self.id}", pid=os.getpid(), host=socket.gethostname(), counters=counters)
        sign_off(self.bus, self.inbox, self.keys.stats_of(self.id), stats, CONTROL[messages.Tick], self.ended)


class PeerReports:
    """The peers' reports an agent holds: which ticks' reports reached its fault layer
    (`heard`, what lockstep waits on) and those the layer delivered, with their fate."""

    def __init__(self) -> None:
        self.heard: dict[str, set[int]] = {}
        self.reports: dict[str, dict[int, tuple[messages.Report, Fate]]] = {}
        self.floor: int | None = None  # no report older than this is held (None: not known)

    def hear(self, report: messages.Report, fate: Fate) -> None:
        self.heard.setdefault(report.sender, set()).add(report.k)
        if fate.delivered:
            self.reports.setdefault(report.sender, {})[report.k] = (report, fate)
            if self.floor is not None and report.k < self.floor:
                self.floor = report.k  # a straggler: the next `forget` looks that far back

    def heard_from(self, peer: str, k: int) -> bool:
        return k in self.heard.get(peer, ())

    def visible(self, newest: int, t: float) -> dict[str, messages.Report]:
        """Each peer's newest report no newer than tick `newest` that is visible at time t."""
        out = {}
        for peer, by_tick in self.reports.items():
            for j in range(newest, min(by_tick, default=newest + 1) - 1, -1):  # newest first
                entry = by_tick.get(j)
                if entry is not None and entry[1].arrival <= t + 1e-9:
                    out[peer] = entry[0]
                    break
        return out

    def drop_before(self, k: int) -> None:
        for by_tick in self.reports.values():
            for j in [j for j in by_tick if j < k]:
                del by_tick[j]

    def forget(self, k: int, keep_from: int) -> None:
        """After deciding tick k: drop reports older than keep_from, and what was heard before k-1.

        Only the ticks that aged out since the last call are visited (one, in a steady run)."""
        if self.floor is None or self.floor > keep_from:
            self.floor = min([keep_from, *(j for by_tick in self.reports.values() for j in by_tick)])
        for by_tick in self.reports.values():
            for j in range(self.floor, keep_from):
                by_tick.pop(j, None)
        for heard in self.heard.values():
            heard.difference_update([j for j in heard if j < k - 1])
        self.floor = keep_from


def warm_up(pilot_: pilot.Pilot, scenario: Scenario, vessel_id: str) -> None:
    """Throwaway decisions, so that no kernel compiles on the clock.

    Every numba kernel a run can call is called here with the argument types the run
    will use: the rollout (every decision), and the safety distances, which a decision
    only computes when something is in range (`cost.safety` returns early with no
    tracks). With one decision in open water the first obstacle in range compiled
    `min_edge` mid-run: 0.87-3.3 s for that tick on a cold cache. So: once in open water,
    once with a fixed obstacle and a moving one just ahead (seconds on a cold cache, about
    0.3 s on a warm one; metrics.json reports it under node_counters, apart from the T column).
    """
    v = scenario.vessel(vessel_id)
    state = np.zeros(9)
    state[:3] = (v.start[0], v.start[1], v.heading)
    ahead = np.array([np.cos(v.heading), np.sin(v.heading)])
    fixed = (*(np.asarray(v.start[:2]) + 60.0 * ahead), 10.0, 0.0, 0.0)
    moving = (*(np.asarray(v.start[:2]) + 90.0 * ahead), 5.0, -ahead[0], -ahead[1])
    for obstacles in (np.zeros((0, 5)), np.array([fixed, moving], dtype=float)):
        snap = pilot.Snapshot(
            t=0.0, state=state, obstacles=obstacles, contacts={}, reports={}, role=v.role, leader_id=groups.leader_of(scenario.vessels, v.formation).id
        )
        pilot.step(pilot_, snap, pilot.Memory())


def run(bus: Bus, scenario: Scenario, vessel_id: str, run_name: str, realtime: bool = False) -> None:
    """Run one vessel's agent on a bus until the run ends."""
    Agent(bus, scenario, vessel_id, run_name, realtime).run()

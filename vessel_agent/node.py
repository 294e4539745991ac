"""The vessel agent's shell: gather a snapshot for each tick, decide, publish report and command.

Lockstep (ARCHITECTURE.md): deciding tick k, the agent waits for its own state of tick k,
the obstacle report of tick k and the tick-(k-1) report of every peer the simulator lists
as alive, then uses the newest report of each peer no newer than k-1. What arrives first
never changes a decision, so a run is a pure function of its scenario and seed.
In realtime mode it decides as soon as its state and the obstacles are in.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections import Counter

import numpy as np

from fleet import messages
from fleet.bus import Bus, Inbox
from fleet.model import course, speed
from fleet.params import Scenario
from vessel_agent import pilot

log = logging.getLogger(__name__)


def report_of(msg: messages.Report) -> pilot.PeerReport:
    """A received report as the pilot reads it."""
    return pilot.PeerReport(msg.sender, msg.t, msg.role, msg.x, msg.y, msg.course, msg.speed, msg.n, msg.arrived, msg.plan, msg.plan_step)


class Agent:
    """One vessel's agent process (or thread, on the in-memory bus)."""

    def __init__(self, bus: Bus, scenario: Scenario, vessel_id: str, run_name: str, realtime: bool = False, peer_wait: float = 10.0) -> None:
        self.bus, self.scenario, self.id, self.realtime, self.peer_wait = bus, scenario, vessel_id, realtime, peer_wait
        self.keys = messages.Keys(run_name)
        self.pilot = pilot.Pilot.from_scenario(scenario, vessel_id)
        self.memory = pilot.Memory()
        self.role = scenario.vessel(vessel_id).role
        self.inbox = Inbox()
        self.ticks: dict[int, messages.Tick] = {}
        self.states: dict[int, messages.State] = {}
        self.obstacles: dict[int, messages.Obstacles] = {}
        self.reports: dict[str, dict[int, messages.Report]] = {}
        self.alive_peers: set[str] = set()
        self.sim_alive = False
        self.counters: Counter[str] = Counter()
        self.waiting_since: float | None = None

    def start(self) -> None:
        k = self.keys
        self.bus.subscribe(k.clock, messages.Tick, self.inbox.handler("tick"))
        self.bus.subscribe(k.state(self.id), messages.State, self.inbox.handler("state"))
        self.bus.subscribe(k.obstacles, messages.Obstacles, self.inbox.handler("obstacles"))
        self.bus.subscribe(f"{k.root}/vessel/*/report", messages.Report, self.inbox.handler("report"))
        self.bus.watch(k.alive("agent", "*"), lambda key, alive: self.inbox.put("peer", (key.rsplit("/", 1)[-1], alive)))
        self.bus.watch(k.alive("world-sim", "*"), lambda key, alive: self.inbox.put("sim", alive))
        self.bus.token(k.alive("agent", self.id))

    def run(self, idle_timeout: float = 120.0) -> None:
        """Serve ticks until the run is done or the simulator is gone."""
        self.start()
        next_k = 0
        last_seen = time.monotonic()
        while True:
            item = self.inbox.get(0.2)
            if item is not None:
                last_seen = time.monotonic()
                tag, msg = item
                if tag == "tick":
                    if msg.done:
                        break
                    self.ticks[msg.k] = msg
                elif tag == "state":
                    self.states[msg.k] = msg
                elif tag == "obstacles":
                    self.obstacles[msg.k] = msg
                elif tag == "report":
                    if msg.sender != self.id:
                        self.reports.setdefault(msg.sender, {})[msg.k] = msg
                elif tag == "peer":
                    peer, alive = msg
                    (self.alive_peers.add if alive else self.alive_peers.discard)(peer)
                elif tag == "sim":
                    self.sim_alive = msg
                    if not msg:
                        break
            elif time.monotonic() - last_seen > idle_timeout:
                log.warning("%s: nothing heard for %.0f s, stopping", self.id, idle_timeout)
                break
            # Catch up to the newest tick whose inputs are complete (older ones are skipped).
            ready = [k for k in self.states if k >= next_k and self.ready(k)]
            if ready:
                k = max(ready)
                self.counters["skipped_ticks"] += k - next_k
                self.decide(k)
                next_k = k + 1
                self.forget(k)
        self.publish_stats()

    def ready(self, k: int) -> bool:
        """Whether tick k's inputs are all in (lockstep), or enough of them (realtime)."""
        if k not in self.states or k not in self.obstacles or k not in self.ticks:
            return False
        if self.realtime or k == 0:
            return True
        missing = [p for p in self.ticks[k].alive if p != self.id and p in self.alive_peers and (k - 1) not in self.reports.get(p, {})]
        if not missing:
            self.waiting_since = None
            return True
        now = time.monotonic()
        if self.waiting_since is None:
            self.waiting_since = now
        if now - self.waiting_since > self.peer_wait:
            log.warning("%s: tick %d: no report from %s after %.0f s, deciding without", self.id, k, missing, self.peer_wait)
            self.counters["peer_wait_timeouts"] += 1
            self.waiting_since = None
            return True
        return False

    def snapshot(self, k: int) -> pilot.Snapshot:
        state = self.states[k]
        reports = {}
        for peer, by_tick in self.reports.items():
            usable = [j for j in by_tick if j <= k - 1]
            if usable:
                reports[peer] = report_of(by_tick[max(usable)])
        contacts = {
            cid: pilot.Contact(cid, *map(float, row)) for cid, row in zip(state.contact_ids, state.contacts)
        }
        return pilot.Snapshot(state.t, state.x, self.obstacles[k].circles, contacts, reports, self.role, self.scenario.leader.id)

    def decide(self, k: int) -> None:
        snap = self.snapshot(k)
        started = time.perf_counter()
        out, self.memory = pilot.step(self.pilot, snap, self.memory)
        elapsed = time.perf_counter() - started
        for mode in out.peer_modes.values():
            self.counters[f"peer_{mode}"] += 1
        self.counters["fallback"] += int(out.fallback)
        x = snap.state
        self.bus.publish(
            self.keys.report(self.id),
            messages.Report(self.id, k, snap.t, self.role, float(x[0]), float(x[1]), course(x), speed(x), float(x[8]), out.arrived, out.plan, out.plan_step),
        )
        self.bus.publish(
            self.keys.command(self.id),
            messages.Command(self.id, k, snap.t, out.command[0], out.command[1], np.asarray(out.target), elapsed, out.arrived, out.fallback, out.peer_modes),
        )
        self.counters["decisions"] += 1

    def forget(self, k: int) -> None:
        """Drop inputs no later decision can use (keep reports as old as the horizon)."""
        for store in (self.ticks, self.states, self.obstacles):
            for j in [j for j in store if j <= k]:
                del store[j]
        keep_from = k - int(self.scenario.controller.horizon / self.scenario.run.control_interval) - 2
        for by_tick in self.reports.values():
            for j in [j for j in by_tick if j < keep_from]:
                del by_tick[j]

    def publish_stats(self) -> None:
        counters = dict(self.counters) | {"rejected": sum(self.bus.rejected.values())}
        name = f"vessel-agent:{self.id}"
        self.bus.publish(self.keys.stats, messages.Stats(self.id, name, os.getpid(), socket.gethostname(), counters))


def run(bus: Bus, scenario: Scenario, vessel_id: str, run_name: str, realtime: bool = False) -> None:
    """Run one vessel's agent on a bus until the run ends."""
    Agent(bus, scenario, vessel_id, run_name, realtime).run()

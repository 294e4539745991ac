"""The obstacle generator's shell: on every tick, publish every obstacle where it is now."""

from __future__ import annotations

import os
import socket
import time

from fleet.core.params import Scenario
from fleet.wire import messages
from fleet.wire.bus import Bus
from fleet.wire.inbox import Inbox, Liveliness, sign_off
from fleet.wire.validate import Validator
from world_sim import obstacles

NAME = "obstacle-gen"
SIMULATOR = "world-sim"  # world_sim.sim_node.NAME: the only sender of the clock
SIM_GRACE = 60.0  # s without the simulator's token before giving up (a cut link may heal)


def run(bus: Bus, scenario: Scenario, run_name: str, idle_timeout: float = 120.0) -> None:
    """Serve obstacle reports until the simulator says the run is done (or is gone)."""
    keys = messages.Keys(run_name)
    field = obstacles.build(scenario)
    inbox = Inbox()
    bus.use(Validator(scenario))
    bus.subscribe(keys.clock, messages.Tick, inbox.put)
    bus.watch(keys.alive_any("world-sim"), inbox.watcher())
    bus.token(keys.alive("obstacle-gen", NAME))
    sent = forged = 0
    ended = False
    sim_lost_at: float | None = None
    cpu = time.process_time()
    last_seen = time.monotonic()
    while True:
        item = inbox.get(0.2)
        if sim_lost_at is not None and time.monotonic() - sim_lost_at > SIM_GRACE:
            break  # the simulator is gone (a thawed node sees it vanish briefly: wait a little)
        if item is None:
            if time.monotonic() - last_seen > idle_timeout:
                break
            continue
        last_seen = time.monotonic()
        match item:
            case Liveliness(alive=up):
                sim_lost_at = None if up else time.monotonic()
            case messages.Tick() if item.sender != SIMULATOR:
                forged += 1  # the clock is the simulator's alone
            case messages.Tick(done=True):
                ended = True
                break
            case messages.Tick(k=k, t=t):
                bus.publish(keys.obstacles, messages.Obstacles(sender=NAME, k=k, t=t, ids=field.ids, circles=field.at(t)))
                sent += 1
    counters = {"sent": sent, "forged_tick": forged, "cpu_s": round(time.process_time() - cpu, 3)} | bus.timers()
    counters |= {"rejected": sum(bus.rejected.values()), "rejections": bus.rejection_counts()}
    stats = messages.Stats(sender=NAME, name=NAME, pid=os.getpid(), host=socket.gethostname(), counters=counters)
    sign_off(bus, inbox, keys.stats_of(NAME), stats, SIMULATOR, ended)

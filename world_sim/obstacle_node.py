"""The obstacle generator's shell: on every tick, publish every obstacle where it is now."""

from __future__ import annotations

import os
import socket

from fleet import messages
from fleet.bus import Bus, Inbox
from fleet.params import Scenario
from world_sim import obstacles

NAME = "obstacle-gen"


def run(bus: Bus, scenario: Scenario, run_name: str, idle_timeout: float = 120.0) -> None:
    """Serve obstacle reports until the simulator says the run is done (or is gone)."""
    keys = messages.Keys(run_name)
    field = obstacles.build(scenario)
    inbox = Inbox()
    bus.subscribe(keys.clock, messages.Tick, inbox.handler("tick"))
    bus.watch(keys.alive("world-sim", "*"), lambda key, alive: inbox.put("sim", alive))
    bus.token(keys.alive("obstacle-gen", NAME))
    sent = 0
    while True:
        item = inbox.get(idle_timeout)
        if item is None:
            break
        tag, msg = item
        if tag == "sim":
            if not msg:
                break
            continue
        if msg.done:
            break
        bus.publish(keys.obstacles, messages.Obstacles(NAME, msg.k, msg.t, field.ids, field.at(msg.t)))
        sent += 1
    counters = {"sent": sent, "rejected": sum(bus.rejected.values())}
    bus.publish(keys.stats, messages.Stats(NAME, NAME, os.getpid(), socket.gethostname(), counters))

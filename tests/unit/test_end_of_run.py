"""The end of a run: the simulator gets every live node's counters even when the first copy
is lost (`world_sim.sim_node.collect_stats` asks again; `fleet.wire.inbox.linger` answers)."""

import threading
import time

from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus
from fleet.wire.inbox import Inbox, linger
from tests.unit.test_lockstep_wait import SCENARIO
from world_sim.sim_node import Simulator, collect_stats


def test_counters_lost_with_the_first_final_tick_are_asked_for_again():
    hub = Hub()
    sim_bus = MemoryBus(hub, "world-sim")
    sim = Simulator(sim_bus, SCENARIO, "test", None)
    sim.start()
    sim.barrier.alive = {"L"}
    keys, asked, left = messages.Keys("test"), [], threading.Event()

    def node() -> None:
        bus, inbox = MemoryBus(hub, "vessel-agent:L"), Inbox()
        bus.subscribe(keys.clock, messages.Tick, inbox.put)
        bus.watch(keys.alive_any("world-sim"), inbox.watcher())
        ready.set()
        while not isinstance(inbox.get(5.0), messages.Tick):
            pass  # the first final tick: what the node sends back now is lost
        stats = messages.Stats(sender="L", name="vessel-agent:L", pid=1, host="h", counters={"decisions": 3})
        linger(inbox, lambda: (asked.append(time.monotonic()), bus.publish(keys.stats_of("L"), stats)), "world-sim", timeout=10.0)
        left.set()

    ready = threading.Event()
    th = threading.Thread(target=node, daemon=True)
    th.start()
    ready.wait(5.0)
    started = time.monotonic()
    collect_stats(sim, messages.Tick(sender="world-sim", k=4, t=2.0, alive=(), done=True), timeout=5.0)
    assert sim.stats["vessel-agent:L"].counters == {"decisions": 3}
    assert len(asked) == 1 and asked[0] - started < 2.0  # asked again after STATS_ASK, not at the timeout
    assert not left.is_set()  # the node stays while the simulator is there...
    sim_bus.close()
    assert left.wait(2.0)  # ...and leaves as soon as it has gone
    th.join(2.0)


def test_a_node_that_never_answers_costs_the_wait_and_is_named(caplog):
    sim = Simulator(MemoryBus(Hub(), "world-sim"), SCENARIO, "test", None)
    sim.start()
    sim.barrier.alive = {"L", "F"}
    started = time.monotonic()
    collect_stats(sim, messages.Tick(sender="world-sim", k=4, t=2.0, alive=(), done=True), timeout=0.5)
    assert 0.5 <= time.monotonic() - started < 3.0
    assert "vessel-agent:F, vessel-agent:L" in caplog.text

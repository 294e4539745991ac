"""A node's queue of what it heard, as typed items: messages, liveliness changes, controls.

Bus callbacks put items in; the node's loop takes them out and dispatches with `match` on
their classes, so no tags and no casts. Liveliness changes become `Liveliness` items, named
by the role and name their key carries.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from dataclasses import dataclass

from fleet.wire.bus import Bus, Watcher
from fleet.wire.messages import Keys, Stats, Tick

# s an ended node stays to answer the simulator's repeated final tick (`linger`); longer than
# the simulator asks for (`world_sim.sim_node.STATS_WAIT`), so it is never the node that gives up first
LINGER = 20.0


@dataclass(frozen=True, kw_only=True)
class Liveliness:
    """A liveliness token of `role`/`name` appeared (alive) or went away."""

    role: str
    name: str
    alive: bool


class Inbox:
    """Items received on the bus's threads, drained by the node's loop in arrival order."""

    def __init__(self) -> None:
        self._queue: queue.Queue[object] = queue.Queue()

    def put(self, item: object) -> None:
        """Queue one item (a bus handler: messages go in as they are)."""
        self._queue.put(item)

    def watcher(self) -> Watcher:
        """A liveliness watcher that queues each change as a `Liveliness` item."""

        def on_change(key: str, alive: bool) -> None:
            role, name = Keys.token_of(key)
            self._queue.put(Liveliness(role=role, name=name, alive=alive))

        return on_change

    def get_all(self, timeout: float) -> list[object]:
        """Every item queued now, waiting up to `timeout` s for the first (empty: nothing came).

        A node takes a whole batch before it looks at what it can do, instead of waking
        and checking once per message."""
        first = self.get(timeout)
        if first is None:
            return []
        items = [first]
        try:
            while True:
                items.append(self._queue.get_nowait())
        except queue.Empty:
            return items

    def get(self, timeout: float) -> object | None:
        """The next item, or None after `timeout` s of nothing."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None


def linger(inbox: Inbox, answer: Callable[[], None], simulator: str, timeout: float = LINGER) -> None:
    """After the run's final tick: `answer` (republish the node's end-of-run counters) each
    time the simulator sends that tick again, until its liveliness token goes or `timeout` s.

    A node's counters, published just before it closes its session, may never reach the
    simulator (the close can drop what is still queued; on a loaded machine the final tick
    itself can come late), and metrics.json would lack the node. The simulator repeats the
    final tick until it holds every live node's counters, then leaves: that is the node's
    cue to go."""
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        match inbox.get(min(left, 0.2)):
            case Liveliness(role="world-sim", alive=False):
                return
            case Tick(done=True, sender=sender) if sender == simulator:
                answer()


def sign_off(bus: Bus, inbox: Inbox, key: str, stats: Stats, simulator: str, ended: bool) -> None:
    """Publish a node's end-of-run counters on `key`; after the run's final tick (`ended`),
    `linger` to publish the same bytes again at each repeat of it."""
    payload = bus.seal(key, stats)
    bus.publish_raw(key, payload)
    if ended:
        linger(inbox, lambda: bus.publish_raw(key, payload), simulator)

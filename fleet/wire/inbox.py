"""A node's queue of what it heard, as typed items: messages, liveliness changes, controls.

Bus callbacks put items in; the node's loop takes them out and dispatches with `match` on
their classes, so no tags and no casts. Liveliness changes become `Liveliness` items, named
by the role and name their key carries.
"""

from __future__ import annotations

import queue
from dataclasses import dataclass

from fleet.wire.bus import Watcher
from fleet.wire.messages import Keys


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

"""The bus interface, the in-memory bus, and key matching.

A bus moves messages between nodes: `publish`, `subscribe`, liveliness tokens and their
watchers, and a queryable for the scenario. Two implementations share this interface: the
in-memory one here (every node of a run in one process, for fast deterministic tests) and
the Zenoh one in `fleet.wire.zenoh_bus`. Both encode and decode every message with the real
codec, so the in-memory bus tests the wire format too.

With a run key the bus seals what it publishes and drops what does not verify
(`messages.seal`); with a validator (`use`) it also drops what the receiving node would not
accept (`fleet.wire.validate`). Every drop is counted by key kind and reason (`rejections`).

Callbacks run on the bus's own thread (Zenoh's, or the publisher's here): they must be
short and must not call back into the bus; nodes hand messages to a queue.
"""

from __future__ import annotations

import fnmatch
import logging
import threading
import time
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable
from typing import Any, Protocol

from fleet.wire import messages

log = logging.getLogger(__name__)

Handler = Callable[[Any], None]
Watcher = Callable[[str, bool], None]


class Check(Protocol):
    """What a bus asks of a validator: why a decoded message is refused, or None."""

    def check(self, key: str, msg: Any, body: bytes = b"", digest: bytes | None = None) -> str | None: ...


def matches(pattern: str, key: str) -> bool:
    """Zenoh-style key matching: `*` is one chunk, `**` any number of chunks."""
    if "**" in pattern:
        prefix = pattern.split("**")[0].rstrip("/")
        return key == prefix or key.startswith(prefix + "/")
    pp, kp = pattern.split("/"), key.split("/")
    return len(pp) == len(kp) and all(a == "*" or fnmatch.fnmatchcase(b, a) and "*" not in b for a, b in zip(pp, kp))


class CpuMeter:
    """CPU seconds spent on a hot path (the codec, handing payloads over), sampled.

    A thread's CPU clock is a system call (3.6-4 us on these VMs, against 0.2-0.4 us for
    `time.perf_counter`), and a wall clock would count preemption on a loaded machine; so
    one call in `EVERY` is timed by its thread's clock and counts `EVERY` times, the first
    call among them. `EVERY` is prime, so that it does not beat with the messages of a
    tick (3 + the peers' reports) and time the same kinds every tick. Updated without a
    lock: a statistic, where a rare lost update is harmless.
    """

    EVERY = 7

    def __init__(self) -> None:
        self.calls = 0
        self.seconds = 0.0

    def start(self) -> float | None:
        """The thread's CPU clock now, when this call is one that is timed; else None."""
        self.calls += 1
        return time.thread_time() if self.calls % self.EVERY == 1 else None

    def stop(self, started: float | None) -> None:
        if started is not None:
            self.seconds += self.EVERY * (time.thread_time() - started)


class Bus(ABC):
    """What a node needs from the middleware."""

    def __init__(self, name: str, key: bytes | None = None) -> None:
        """key: the run key that seals and checks every payload (None: unauthenticated)."""
        self.name = name
        self.key = key
        self.validator: Check | None = None
        self.rejected: Counter[str] = Counter()  # by claimed sender or key
        self.rejections: Counter[tuple[str, str]] = Counter()  # by (key kind, reason)
        self._logged: set[tuple[str, str]] = set()
        self._lock = threading.Lock()
        # CPU seconds spent in the codec (encode + seal; unseal + decode + validate) and in
        # handing payloads to the transport (`CpuMeter`); the nodes report them in their
        # end-of-run counters.
        self.codec = CpuMeter()
        self.publishing = CpuMeter()
        self.delivered = 0

    def use(self, validator: Check) -> None:
        """Judge every decoded message with `validator` before it reaches a handler."""
        self.validator = validator

    def reject(self, key: str, reason: str, detail: str = "") -> None:
        """Count a dropped message and log it once per source and reason."""
        source = messages.Keys.vessel_of(key) or key
        with self._lock:
            self.rejected[source] += 1
            self.rejections[(messages.Keys.kind_of(key), reason)] += 1
            first = (source, reason) not in self._logged
            self._logged.add((source, reason))
        if first:
            # the same bytes again are harmless whoever sent them (a resend under load, or a
            # replay): counted like every drop, but not logged as a warning a user may take
            # for an attack
            level = logging.INFO if reason == "duplicate" else logging.WARNING
            log.log(level, "%s: dropped a message on %s (%s): %s", self.name, key, reason, detail or reason)

    def rejection_counts(self) -> dict[str, dict[str, int]]:
        """The drops so far, by key kind then reason (metrics.json's ``rejected``)."""
        with self._lock:
            items = sorted(self.rejections.items())
        out: dict[str, dict[str, int]] = {}
        for (kind, reason), n in items:
            out.setdefault(kind, {})[reason] = n
        return out

    def seal(self, key: str, msg: Any) -> bytes:
        """A message as the payload to publish on key: encoded, and sealed with the run key."""
        started = self.codec.start()
        payload = messages.seal(messages.encode(msg), key, self.key)
        self.codec.stop(started)
        return payload

    def publish(self, key: str, msg: Any) -> None:
        """Encode, seal and put a message on key."""
        self.publish_raw(key, self.seal(key, msg))

    def deliver(self, key: str, payload: bytes, expect: type | None, handler: Handler) -> None:
        """Check, decode and validate a payload for a subscriber, or count and drop it; never raise.

        The payload's signature doubles as its digest for the validator's duplicate check (a
        sealed payload is not hashed twice)."""
        started = self.codec.start()
        try:
            body = messages.unseal(payload, key, self.key)
            msg = messages.decode(body, expect, messages.Keys.vessel_of(key) if expect in _VESSEL_KINDS else None)
        except messages.Rejected as exc:
            self.codec.stop(started)
            self.reject(key, exc.reason, str(exc))
            return
        digest = payload[len(body) :] if len(payload) > len(body) else None
        reason = self.validator.check(key, msg, body, digest) if self.validator is not None else None
        self.codec.stop(started)
        if reason is not None:
            self.reject(key, reason)
            return
        self.delivered += 1
        handler(msg)

    def timers(self) -> dict[str, float]:
        """What the bus spent, for a node's end-of-run counters: codec and publish seconds, messages delivered."""
        return {"codec_s": round(self.codec.seconds, 4), "publish_s": round(self.publishing.seconds, 4), "delivered": self.delivered}

    @abstractmethod
    def publish_raw(self, key: str, payload: bytes) -> None:
        """Put bytes on a key as they are (for tests that feed the bus garbage)."""

    @abstractmethod
    def subscribe(self, pattern: str, expect: type | None, handler: Handler, remote: bool = False) -> None:
        """Hand every message on pattern to handler; remote: not the ones this bus publishes itself."""

    @abstractmethod
    def token(self, key: str) -> None:
        """Declare a liveliness token, held until the bus closes."""

    @abstractmethod
    def drop_token(self, key: str) -> None:
        """Withdraw a liveliness token declared earlier (watchers see it go)."""

    @abstractmethod
    def watch(self, pattern: str, watcher: Watcher) -> None:
        """Call watcher(key, alive) for every token matching, present ones included."""

    @abstractmethod
    def serve(self, key: str, payload: bytes) -> None:
        """Answer queries on key with payload."""

    @abstractmethod
    def query(self, key: str, timeout: float) -> bytes | None: ...

    @abstractmethod
    def close(self) -> None: ...

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_VESSEL_KINDS = (messages.Command, messages.Report)


class Hub:
    """The shared medium of in-memory buses in one process."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.subs: list[tuple[str, Callable[[str, bytes], None], MemoryBus, bool]] = []  # pattern, callback, owner, remote only
        self.routes: dict[str, list[tuple[Callable[[str, bytes], None], MemoryBus, bool]]] = {}  # key -> matching subs, in order
        self.tokens: dict[str, MemoryBus] = {}
        self.watchers: list[tuple[str, Watcher, MemoryBus]] = []
        self.served: dict[str, bytes] = {}


class MemoryBus(Bus):
    """One node's handle on a `Hub`: delivery is synchronous, in the publisher's thread."""

    def __init__(self, hub: Hub, name: str, key: bytes | None = None) -> None:
        super().__init__(name, key)
        self.hub = hub
        self.closed = False

    def publish_raw(self, key: str, payload: bytes) -> None:
        with self.hub.lock:
            route = self.hub.routes.get(key)
            if route is None:  # the keys of a run are few; match each against the patterns once
                route = self.hub.routes[key] = [(cb, owner, remote) for pat, cb, owner, remote in self.hub.subs if matches(pat, key)]
            targets = [cb for cb, owner, remote in route if not owner.closed and not (remote and owner is self)]
        for cb in targets:
            cb(key, payload)

    def subscribe(self, pattern: str, expect: type | None, handler: Handler, remote: bool = False) -> None:
        def on_sample(key: str, payload: bytes) -> None:
            self.deliver(key, payload, expect, handler)

        with self.hub.lock:
            self.hub.subs.append((pattern, on_sample, self, remote))
            self.hub.routes.clear()

    def token(self, key: str) -> None:
        with self.hub.lock:
            self.hub.tokens[key] = self
            watchers = [w for pat, w, owner in self.hub.watchers if not owner.closed and matches(pat, key)]
        for w in watchers:
            w(key, True)

    def drop_token(self, key: str) -> None:
        with self.hub.lock:
            if self.hub.tokens.get(key) is not self:
                return
            del self.hub.tokens[key]
            watchers = [w for pat, w, owner in self.hub.watchers if not owner.closed and matches(pat, key)]
        for w in watchers:
            w(key, False)

    def watch(self, pattern: str, watcher: Watcher) -> None:
        with self.hub.lock:
            self.hub.watchers.append((pattern, watcher, self))
            present = [k for k in self.hub.tokens if matches(pattern, k)]
        for k in present:
            watcher(k, True)

    def serve(self, key: str, payload: bytes) -> None:
        with self.hub.lock:
            self.hub.served[key] = payload

    def query(self, key: str, timeout: float) -> bytes | None:
        with self.hub.lock:
            return self.hub.served.get(key)

    def close(self) -> None:
        with self.hub.lock:
            if self.closed:
                return
            self.closed = True
            gone = [k for k, owner in self.hub.tokens.items() if owner is self]
            for k in gone:
                del self.hub.tokens[k]
            watchers = [(pat, w) for pat, w, owner in self.hub.watchers if not owner.closed]
        for k in gone:
            for pat, w in watchers:
                if matches(pat, k):
                    w(k, False)

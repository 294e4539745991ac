"""The Zenoh bus: `Bus` over eclipse-zenoh 1.10, its session config, and the router.

This is the only module besides the process shells that imports zenoh. It behaves like
`fleet.wire.bus.MemoryBus`: the same keys, the same codec, the same `rejected` counter; only
delivery is asynchronous (on a Zenoh callback thread) and crosses processes.

Topology (loopback, N processes, multicast scouting off). One process listens on a free
port, ``tcp/127.0.0.1:PORT`` (the simulator, started first, or a `fleet router`); every
other process is a peer that connects to it with ``--connect tcp/127.0.0.1:PORT``. Gossip
(on, one hop) tells each peer about the others through that common neighbour, and peers
then open direct links to each other: peer-to-peer data never goes through the hub once
the links are up. Zenoh peers do not forward for each other, so a message between two
peers only flows over their direct link: a node must wait until it sees the other's
liveliness token (which also arrives over that link) before it counts on delivery. Every
peer listens too, on a random port, which gossip advertises: ``tcp/127.0.0.1:0`` when all
its connect endpoints are loopback, else Zenoh's default ``tcp/[::]:0`` (every interface;
on loopback that made peers link over eth0, hence the narrower default). Across
hosts or containers the same works with the hub's reachable address; where peers cannot
reach each other directly, run `fleet router` and start every node with ``--mode client``
(data then goes through the router, about twice the latency).

QoS: every publisher uses congestion control BLOCK (lockstep must never lose a message);
the lockstep keys (``.../state``, ``.../command``, ``.../clock``) get priority REAL_TIME
and ``express`` (sent at once, not held for batching: see ``benchmarks/bus_latency.py``).
A short lease (1 s by default) makes a frozen or cut-off process's liveliness tokens
disappear within about a second; a killed one's disappear at once (its socket closes).

Start-up: a peer's `zenoh.open` returns once its connect endpoints and the peers gossip
names are linked (a few ms on loopback); if the hub is not up yet it returns after about
0.5 s and keeps retrying in the background. A client (``connect/timeout_ms`` -1 unless
given) blocks until its router answers: `open_session` waits for it in a worker thread so
that signals are honoured meanwhile, and gives up after its timeout (`ConnectTimeout`).
A query that meets no queryable returns None at once, and a
fresh declaration reaches the other processes asynchronously: poll (as
`fleet.runtime.shell.fetch_scenario` does), or wait for a liveliness token first.

Pitfalls (docs/deploy.md, "What Zenoh does here"): a process that declared callback subscribers
and never closed its session hangs at exit. Always `close` (idempotent, never raises;
``with ZenohBus(...) as bus:`` or ``finally: bus.close()``); as a safety net every bus
also closes itself when the interpreter begins to shut down, before Python joins threads
(measured: an unclosed bus then exits 0 instead of hanging). Never fork after
`zenoh.open`: start nodes as fresh interpreters. Callbacks (subscriber, watcher,
queryable) run on a Python thread that Zenoh feeds; they never let an exception out
(counted in `ZenohBus.callback_errors`, logged once) and must not call back into the bus.
"""

from __future__ import annotations

import json
import logging
import re
import socket
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import zenoh

from fleet.wire.bus import Bus, Handler, Watcher

log = logging.getLogger(__name__)

MODES = ("peer", "client", "router")
_LOCKSTEP_SUFFIXES = ("/state", "/command", "/clock")
# True: subscribers' callbacks on Zenoh's own receiving thread (see `ZenohBus.subscribe`).
# Off: with it on, a full CI run's process-fault tests over Zenoh (pause, restart) failed
# once: the launcher played the fault too late for the simulator's 15 s wait, as if its
# view of the clock had stalled; with a Python thread per subscriber (as before) they pass.
DIRECT_CALLBACKS = False


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _is_loopback(endpoint: str) -> bool:
    """Whether a locator such as tcp/127.0.0.1:7447 names this host's loopback."""
    address = endpoint.split("/", 1)[-1].split("#", 1)[0].split("?", 1)[0]
    host = address.rsplit(":", 1)[0].strip("[]")
    return host in ("localhost", "::1") or host.startswith("127.")


class ConfigError(ValueError):
    """Session options Zenoh will not take: a missing or unreadable config file, bad JSON5, a value it rejects.

    One line naming the source (the config file, or the option), what was expected and what
    Zenoh said; the shells print it and exit 2.
    """

    def __init__(self, source: str, expected: str, got: str) -> None:
        super().__init__(source, expected, got)
        self.source, self.expected, self.got = source, expected, got

    def __str__(self) -> str:
        return " ".join(f"{self.source}: expected {self.expected}, got {self.got}".split())


class ConnectTimeout(RuntimeError):
    """`zenoh.open` did not reach its connect endpoints in time (a client whose router is absent)."""


def _said(exc: BaseException) -> str:
    """Zenoh's error text on one line, without the Rust source location it appends."""
    text = " ".join(str(exc).split())
    inner = re.search(r'msg: "(.*?)", location', text)  # a JSON5 error wraps the message in its Debug form
    text = inner.group(1) if inner else text
    return re.sub(r" at /\S+\.rs:\d+\.?", "", text) or type(exc).__name__


def _set(conf: zenoh.Config, path: str, value: Any, option: str | None = None) -> None:
    try:
        conf.insert_json5(path, json.dumps(value))
    except zenoh.ZError as exc:
        raise ConfigError(option or path, f"a value Zenoh accepts for {path}", _said(exc)) from None


def _read_config(config_file: str) -> zenoh.Config:
    source = f"{config_file}: --zenoh-config"
    try:
        text = Path(config_file).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(source, "an existing Zenoh JSON5 config file", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(source, "a readable UTF-8 Zenoh JSON5 config file", getattr(exc, "strerror", None) or str(exc)) from None
    try:
        return zenoh.Config.from_json5(text)
    except zenoh.ZError as exc:
        raise ConfigError(source, "a Zenoh 1.10 JSON5 config", _said(exc)) from None


def open_session(conf: zenoh.Config, timeout: float | None = None, source: str = "the session options") -> zenoh.Session:
    """`zenoh.open(conf)` in a worker thread, waited for in short slices from the calling thread.

    `zenoh.open` blocks in native code, where no Python signal handler runs; waiting on an
    Event in 0.1 s slices lets a handler that raises (`fleet.runtime.shell.Stop`) interrupt
    the wait. A session that opens after its caller gave up is closed by the worker.
    timeout: s before `ConnectTimeout` (None: wait as long as `zenoh.open` does; give
    ``connect/timeout_ms`` the same value so Zenoh stops retrying too). Zenoh refusing
    the config (a listener it cannot bind, say) is a `ConfigError` naming `source`.
    """
    done = threading.Event()
    abandoned = threading.Event()
    box: dict[str, Any] = {}

    def work() -> None:
        try:
            session = zenoh.open(conf)
        except BaseException as exc:  # handed to the caller
            box["error"] = exc
        else:
            box["session"] = session
            if abandoned.is_set():
                session.close()
        done.set()

    threading.Thread(target=work, name="zenoh-open", daemon=True).start()
    deadline = None if timeout is None else time.monotonic() + timeout + 1.0  # Zenoh's own timer first
    try:
        while not done.wait(0.1):
            if deadline is not None and time.monotonic() > deadline:
                raise ConnectTimeout(f"no Zenoh endpoint answered within {timeout:g} s")
    except BaseException:
        abandoned.set()
        if done.is_set() and "session" in box:
            box["session"].close()
        raise
    error = box.get("error")
    if error is None:
        return box["session"]
    text = _said(error)
    if "Timeout" in text or "Unable to connect" in text:
        raise ConnectTimeout(f"no Zenoh endpoint answered within {timeout:g} s ({text})" if timeout else text)
    raise ConfigError(source, "options Zenoh can open a session with", text)


def config(
    mode: str = "peer",
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    config_file: str | None = None,
    lease_ms: int = 1000,
    connect_timeout_ms: int | None = None,
    extra: Mapping[str, Any] | None = None,
) -> zenoh.Config:
    """A session config: `config_file` (JSON5) if given, then these overrides.

    mode: "peer", "client" or "router". connect / listen: Zenoh endpoints such as
    ``tcp/127.0.0.1:7447``; empty keeps the file's, or Zenoh's default (a router listens
    on ``tcp/[::]:7447``, a peer on ``tcp/[::]:0``), except that a peer whose connect
    endpoints are all loopback listens on ``tcp/127.0.0.1:0``, which gossip advertises.
    Multicast scouting is always off; gossip is on, so peers connected to a common peer
    or router find each other and link directly. lease_ms: the transport lease, after which a silent (frozen, cut-off)
    process's liveliness tokens drop. connect_timeout_ms: how long `zenoh.open` waits for
    the connect endpoints; default -1 (forever) for a client, which cannot work without
    its router, and Zenoh's own for a peer (its open returns at once and connects later).
    extra: more entries, path -> value (TLS and the ACL of a secure run: `fleet.wire.secure`).
    """
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    if lease_ms <= 0:
        raise ValueError(f"lease_ms {lease_ms}: expected a positive number of milliseconds")
    if config_file is not None:
        conf = _read_config(config_file)
    else:
        conf = zenoh.Config()
    _set(conf, "mode", mode)
    if connect:
        _set(conf, "connect/endpoints", list(connect), "--connect")
    if listen:
        _set(conf, "listen/endpoints", list(listen), "--listen")
    elif mode == "peer" and config_file is None and connect and all(_is_loopback(e) for e in connect):
        # Zenoh's default peer listener is tcp/[::]:0 on every interface, and gossip then
        # has peers on one host link over eth0: keep a loopback run on loopback.
        _set(conf, "listen/endpoints", ["tcp/127.0.0.1:0"])
    _set(conf, "scouting/multicast/enabled", False)
    _set(conf, "scouting/gossip/enabled", True)
    _set(conf, "transport/link/tx/lease", int(lease_ms))
    if connect_timeout_ms is None and mode == "client":
        connect_timeout_ms = -1
    if connect_timeout_ms is not None:
        _set(conf, "connect/timeout_ms", int(connect_timeout_ms))
    for path, value in (extra or {}).items():
        _set(conf, path, value)
    return conf


def _close_before_thread_join(bus: ZenohBus) -> None:
    """A safety net for the exit hang: close the bus when the interpreter starts to shut down.

    A session with callback subscribers left open makes Python wait forever at exit for
    Zenoh's callback threads, before `atexit` handlers run. `threading._register_atexit`
    (private, CPython 3.9+) runs before those threads are joined; measured: without it the
    process hangs, with it it exits 0. Shells must still close in `finally`.
    """
    register = getattr(threading, "_register_atexit", None)
    if register is None:
        return
    try:
        register(bus.close)
    except RuntimeError:  # already shutting down
        pass


def default_qos(key: str) -> dict[str, Any]:
    """Publisher QoS for key: BLOCK everywhere; REAL_TIME and express for the lockstep keys."""
    lockstep = key.endswith(_LOCKSTEP_SUFFIXES)
    return {
        "congestion_control": zenoh.CongestionControl.BLOCK,
        "priority": zenoh.Priority.REAL_TIME if lockstep else zenoh.Priority.DATA,
        "express": lockstep,
    }


class ZenohBus(Bus):
    """One node's Zenoh session as a `Bus`. Close it (idempotent), or the process hangs at exit."""

    def __init__(
        self,
        name: str,
        conf: zenoh.Config,
        qos: Callable[[str], dict[str, Any]] = default_qos,
        open_timeout: float | None = None,
        source: str = "the session options",
        key: bytes | None = None,
    ) -> None:
        """Open the session (`open_session`). qos(key) gives `declare_publisher`'s keyword arguments (benchmarks vary it);
        key: the run key that signs and checks every payload (`fleet.wire.bus.Bus`)."""
        super().__init__(name, key)
        self.qos = qos
        self.session = open_session(conf, open_timeout, source)
        self._entities: list[Any] = []  # subscribers, queryables: undeclared on close
        self._tokens: dict[str, Any] = {}  # liveliness tokens by key
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._served: dict[str, bytes] = {}
        self._state = threading.Lock()
        self._closed = False
        self.callback_errors = 0  # handler, watcher or queryable exceptions caught on Zenoh's threads
        _close_before_thread_join(self)

    # -- publishing ---------------------------------------------------------

    def _publisher(self, key: str) -> zenoh.Publisher | None:
        with self._state:
            if self._closed:
                return None
            pub = self._publishers.get(key)
            if pub is None:
                pub = self.session.declare_publisher(key, **self.qos(key))
                self._publishers[key] = pub
            return pub

    def publish_raw(self, key: str, payload: bytes) -> None:
        """Put bytes on key; after `close` a no-op (as a closed `MemoryBus` reaches no one)."""
        started = self.publishing.start()
        pub = self._publisher(key)
        if pub is None:
            return
        try:
            pub.put(payload)
        except zenoh.ZError:
            if not self._closed:  # closed meanwhile, by another thread: as above
                raise
        self.publishing.stop(started)

    # -- subscribing --------------------------------------------------------

    def _guard_failed(self, what: str) -> None:
        with self._lock:
            self.callback_errors += 1
            first = self.callback_errors == 1
        if first:
            log.exception("%s: a %s callback raised (logged once; counted in callback_errors)", self.name, what)

    def _declare(self, make: Any) -> None:
        with self._state:
            if self._closed:
                raise RuntimeError(f"{self.name}: bus is closed")
            self._entities.append(make())

    def subscribe(self, pattern: str, expect: type | None, handler: Handler, remote: bool = False) -> None:
        """Deliver on a Python thread of the subscriber's own, or with `DIRECT_CALLBACKS` on
        Zenoh's receiving thread itself (`zenoh.handlers.Callback` with ``indirect=False``).
        remote: only samples from other sessions (Locality.REMOTE)."""

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                if sample.kind == zenoh.SampleKind.PUT:
                    self.deliver(str(sample.key_expr), sample.payload.to_bytes(), expect, handler)
            except BaseException:  # nothing may escape into Zenoh's thread
                self._guard_failed("subscriber")

        origin = zenoh.Locality.REMOTE if remote else zenoh.Locality.ANY
        callback = zenoh.handlers.Callback(on_sample, indirect=not DIRECT_CALLBACKS)
        self._declare(lambda: self.session.declare_subscriber(pattern, callback, allowed_origin=origin))

    def token(self, key: str) -> None:
        with self._state:
            if self._closed:
                raise RuntimeError(f"{self.name}: bus is closed")
            self._tokens[key] = self.session.liveliness().declare_token(key)

    def drop_token(self, key: str) -> None:
        with self._state:
            token = self._tokens.pop(key, None)
        if token is not None:
            token.undeclare()

    def watch(self, pattern: str, watcher: Watcher) -> None:
        def on_change(sample: zenoh.Sample) -> None:
            try:
                watcher(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
            except BaseException:
                self._guard_failed("liveliness watcher")

        self._declare(lambda: self.session.liveliness().declare_subscriber(pattern, on_change, history=True))

    # -- the scenario queryable ---------------------------------------------

    def serve(self, key: str, payload: bytes) -> None:
        """Answer queries on key with payload; serving the same key again replaces it."""
        with self._state:
            known = key in self._served
            self._served[key] = bytes(payload)
        if known:
            return

        def on_query(query: zenoh.Query) -> None:
            try:
                with query:
                    query.reply(key, self._served[key])
            except BaseException:
                self._guard_failed("queryable")

        self._declare(lambda: self.session.declare_queryable(key, on_query))

    def query(self, key: str, timeout: float) -> bytes | None:
        """The first successful reply's bytes within timeout seconds, or None."""
        with self._state:
            if self._closed:
                return None
        try:
            replies = self.session.get(key, timeout=float(timeout))
            for reply in replies:
                sample = reply.ok
                if sample is not None:
                    return sample.payload.to_bytes()
        except zenoh.ZError as exc:
            log.debug("%s: query %s failed: %s", self.name, key, exc)
        return None

    # -- closing --------------------------------------------------------------

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Undeclare everything and close the session; idempotent, never raises."""
        with self._state:
            if self._closed:
                return
            self._closed = True
            entities = list(self._tokens.values()) + self._entities[::-1] + list(self._publishers.values())
            self._entities, self._publishers, self._tokens = [], {}, {}
        for entity in entities:
            try:
                entity.undeclare()
            except Exception as exc:  # closing must go on
                log.debug("%s: undeclare failed: %s", self.name, exc)
        try:
            self.session.close()
        except Exception as exc:
            log.warning("%s: closing the Zenoh session failed: %s", self.name, exc)

    def __exit__(self, *exc: object) -> None:
        self.close()


def router(
    listen: Sequence[str], config_file: str | None = None, lease_ms: int = 1000, extra: Mapping[str, Any] | None = None, connect: Sequence[str] = ()
) -> zenoh.Session:
    """An open router-mode session listening on `listen` (extra: as in `config`); the caller closes it.

    connect: other routers to link with (a mesh: `fleet.tools.topology`). Routers connected
    so route for each other's clients; `zenoh.open` does not wait for them (a router's
    connect retries in the background), so routers may start in any order.
    """
    if not listen and config_file is None:
        raise ValueError("a router needs at least one listen endpoint")
    conf = config("router", connect=connect, listen=listen, config_file=config_file, lease_ms=lease_ms, extra=extra)
    return open_session(conf, source=config_file or "--listen")


def run_router(
    listen: Sequence[str],
    stop_event: threading.Event,
    config_file: str | None = None,
    lease_ms: int = 1000,
    poll: float = 0.2,
    until_gone: str | None = None,
    ready: Callable[[], None] | None = None,
    extra: Mapping[str, Any] | None = None,
    gone_grace: float = 3.0,
    connect: Sequence[str] = (),
) -> None:
    """Run a router until stop_event is set (`fleet router`); always closes the session (a
    close that fails, as a router cut off from the network may, is logged, not raised).

    until_gone: a liveliness key expression; the router also stops once a token matching
    it has appeared and stayed gone for `gone_grace` s (`fleet router --until-done RUN`: when
    the run's simulator ends). The grace is for a simulator starved past its lease on a
    loaded machine: its session is dropped and its token goes, then it reconnects and the
    token comes back; a router that left at once took every node's only link with it.

    ready: called once the session is open (`fleet router` then says it is listening).
    connect: the other routers of a mesh (`router`).
    Waits in short slices so that a signal handler raising in the main thread is honoured.
    """
    session = router(listen, config_file, lease_ms, extra, connect)
    if ready is not None:
        ready()
    watcher = None
    try:
        seen, gone_at = threading.Event(), [float("inf")]  # monotonic time the watched token went; inf: it is there
        if until_gone:

            def on_change(sample: zenoh.Sample) -> None:
                if sample.kind == zenoh.SampleKind.PUT:
                    seen.set()
                    gone_at[0] = float("inf")
                elif seen.is_set():
                    gone_at[0] = time.monotonic()

            watcher = session.liveliness().declare_subscriber(until_gone, on_change, history=True)
        while not stop_event.wait(poll):
            if time.monotonic() - gone_at[0] >= gone_grace:
                stop_event.set()  # the node it was waiting for has come and gone
    finally:
        # A router cut off from the network may not close in time (Zenoh raises "close
        # operation timed out"): it is leaving anyway, and its exit must not read as a crash.
        try:
            if watcher is not None:
                watcher.undeclare()
            session.close()
        except Exception as exc:
            log.warning("router: closing the Zenoh session failed: %s", exc)

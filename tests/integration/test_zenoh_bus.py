"""`fleet.wire.zenoh_bus.ZenohBus` across real OS processes on loopback.

Every remote end is a fresh interpreter running this file as a script (``python
test_zenoh_bus.py child NAME CONFIG_JSON``; never a fork after `zenoh.open`). The child
reads one JSON command a line on stdin and answers with JSON lines on stdout, so each test
drives its processes step by step. Each test uses its own free port, multicast scouting
is off, and every wait is a bounded poll on a condition (liveliness, a message arriving).
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")

from fleet.wire import messages  # noqa: E402
from fleet.wire.messages import Keys  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve()
TIMEOUT = 10.0  # the bound of every wait: a healthy run takes milliseconds


# -- messages ---------------------------------------------------------------------


def sample_report(sender: str = "a", k: int = 3) -> messages.Report:
    return messages.Report(
        sender=sender,
        k=k,
        t=k * 0.5,
        role="leader",
        x=12.5,
        y=-3.25,
        course=0.7853981633974483,
        speed=2.1,
        n=850.0,
        arrived=False,
        plan=np.linspace(0.0, 1.0, 60).reshape(30, 2) * np.pi,
        plan_step=0.5,
    )


def sample_tick(k: int = 4) -> messages.Tick:
    return messages.Tick(sender="world-sim", k=k, t=k * 0.5, alive=("a", "b"), done=False)


EXPECT = {"report": messages.Report, "tick": messages.Tick, "none": None}


# -- the child process ------------------------------------------------------------


def child_main(name: str, conf_json: str) -> None:
    """A ZenohBus driven by JSON lines on stdin; events as JSON lines on stdout."""
    from fleet.wire import zenoh_bus

    out_lock = threading.Lock()

    def emit(**event: Any) -> None:
        with out_lock:
            sys.stdout.write(json.dumps(event) + "\n")
            sys.stdout.flush()

    bus = zenoh_bus.ZenohBus(name, zenoh_bus.config(**json.loads(conf_json)))
    try:
        emit(ev="ready", pid=os.getpid())
        for line in sys.stdin:
            cmd = json.loads(line)
            op = cmd["op"]
            if op == "exit":
                break
            if op == "token":
                bus.token(cmd["key"])
            elif op == "watch":
                bus.watch(cmd["pattern"], lambda key, alive: emit(ev="alive", key=key, alive=alive))
            elif op == "subscribe":

                def on_msg(msg: Any, tag: str = cmd.get("tag", "")) -> None:
                    emit(ev="msg", tag=tag, hex=messages.encode(msg).hex())

                bus.subscribe(cmd["pattern"], EXPECT[cmd.get("expect", "none")], on_msg)
            elif op == "publish":
                bus.publish(cmd["key"], messages.decode(bytes.fromhex(cmd["hex"])))
            elif op == "publish_raw":
                bus.publish_raw(cmd["key"], bytes.fromhex(cmd["hex"]))
            elif op == "serve":
                bus.serve(cmd["key"], bytes.fromhex(cmd["hex"]))
            elif op == "query":
                got = bus.query(cmd["key"], timeout=cmd.get("timeout", 1.0))
                emit(ev="reply", hex=None if got is None else got.hex())
            elif op == "rejected":
                emit(ev="rejected", counts=dict(bus.rejected))
            else:
                raise ValueError(f"unknown op {op!r}")
            emit(ev="ok", op=op)
    finally:
        bus.close()
        emit(ev="closed")


class Child:
    """A child process running `child_main`, with its events on a queue."""

    def __init__(self, name: str, **conf: Any) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.name = name
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE), "child", name, json.dumps(conf)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            cwd=str(ROOT),
        )
        self.events: queue.Queue[dict[str, Any]] = queue.Queue()
        self.backlog: list[dict[str, Any]] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.expect(lambda e: e["ev"] == "ready")

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.events.put(json.loads(line))
        self.events.put({"ev": "eof"})

    def send(self, op: str, **args: Any) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps({"op": op, **args}) + "\n")
        self.proc.stdin.flush()

    def do(self, op: str, **args: Any) -> dict[str, Any]:
        """Send a command and wait for its acknowledgement (an answer event comes before it)."""
        self.send(op, **args)
        return self.expect(lambda e: e["ev"] == "ok" and e["op"] == op)

    def expect(self, pred: Callable[[dict[str, Any]], bool], timeout: float = TIMEOUT) -> dict[str, Any]:
        """The first event (kept ones first) that satisfies pred; the others are kept."""
        for i, e in enumerate(self.backlog):
            if pred(e):
                return self.backlog.pop(i)
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"{self.name}: no matching event within {timeout} s; kept {self.backlog}")
            try:
                e = self.events.get(timeout=left)
            except queue.Empty:
                continue
            if e["ev"] == "eof":
                raise AssertionError(f"{self.name}: exited (rc {self.proc.poll()}) while waiting; kept {self.backlog}")
            if pred(e):
                return e
            self.backlog.append(e)

    def stop(self) -> None:
        """Ask the child to close its bus and exit; kill it if it does not."""
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, signal.SIGCONT)
                self.send("exit")
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired, ValueError):
                self.proc.kill()
                self.proc.wait(timeout=5)
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                if f is not None:
                    f.close()
            except OSError:
                pass


@pytest.fixture
def spawn():
    """Start children; stop every one at the end of the test, whatever happened."""
    children: list[Child] = []

    def start(name: str, **conf: Any) -> Child:
        child = Child(name, **conf)
        children.append(child)
        return child

    yield start
    for child in children:
        child.stop()


@pytest.fixture
def endpoint() -> str:
    from fleet.wire.zenoh_bus import free_port

    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def bus_at(endpoint):
    """This process's ZenohBus listening on `endpoint` (the hub), closed after the test."""
    from fleet.wire import zenoh_bus

    buses = []

    def make(name: str = "parent", **conf: Any):
        conf.setdefault("listen", [endpoint])
        b = zenoh_bus.ZenohBus(name, zenoh_bus.config(**conf))
        buses.append(b)
        return b

    yield make
    for b in buses:
        b.close()


class Collector:
    """Thread-safe record of what callbacks received, with bounded waits on it."""

    def __init__(self) -> None:
        self.items: list[Any] = []
        self.cond = threading.Condition()

    def __call__(self, *item: Any) -> None:
        with self.cond:
            self.items.append(item[0] if len(item) == 1 else item)
            self.cond.notify_all()

    def wait_for(self, pred: Callable[[list[Any]], bool], timeout: float = TIMEOUT) -> list[Any]:
        deadline = time.monotonic() + timeout
        with self.cond:
            while not pred(self.items):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"condition not met within {timeout} s; got {self.items}")
                self.cond.wait(left)
            return list(self.items)


def alive_state(events: list[tuple[str, bool]], key: str) -> bool | None:
    """The last liveliness state seen for key."""
    last = None
    for k, alive in events:
        if k == key:
            last = alive
    return last


# -- the tests --------------------------------------------------------------------


def test_config_overrides_and_file(tmp_path):
    from fleet.wire import zenoh_bus

    conf = zenoh_bus.config("peer", connect=["tcp/127.0.0.1:7447"], lease_ms=750)
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is True
    assert json.loads(conf.get_json("transport/link/tx/lease")) == 750
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]  # loopback run stays on lo
    client = zenoh_bus.config("client", connect=["tcp/127.0.0.1:7447"])
    assert json.loads(client.get_json("connect/timeout_ms")) == -1
    f = tmp_path / "z.json5"
    f.write_text('{ mode: "client", scouting: { multicast: { enabled: true } }, listen: { endpoints: ["tcp/127.0.0.1:9"] } }')
    conf = zenoh_bus.config("peer", config_file=str(f))
    assert json.loads(conf.get_json("mode")) == "peer"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:9"]
    with pytest.raises(ValueError):
        zenoh_bus.config("broker")


def test_report_and_tick_both_ways(spawn, bus_at, endpoint):
    keys = Keys("t1")
    parent = bus_at()
    got = Collector()
    parent.subscribe(keys.report("b"), messages.Report, got)
    parent.subscribe(keys.clock, messages.Tick, got)
    peers = Collector()
    parent.watch(keys.alive("agent", "*"), peers)

    child = spawn("b", connect=[endpoint])
    child.do("subscribe", pattern=keys.report("a"), expect="report", tag="report")
    child.do("subscribe", pattern=keys.clock, expect="tick", tag="tick")
    child.do("watch", pattern=keys.alive("world-sim", "*"))
    child.do("token", key=keys.alive("agent", "b"))
    parent.token(keys.alive("world-sim", "parent"))
    peers.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "b")) is True)
    child.expect(lambda e: e["ev"] == "alive" and e["alive"])

    report_a, tick = sample_report("a"), sample_tick()
    parent.publish(keys.report("a"), report_a)
    parent.publish(keys.clock, tick)
    e = child.expect(lambda e: e["ev"] == "msg" and e["tag"] == "report")
    assert messages.equal(messages.decode(bytes.fromhex(e["hex"])), report_a)
    e = child.expect(lambda e: e["ev"] == "msg" and e["tag"] == "tick")
    assert messages.equal(messages.decode(bytes.fromhex(e["hex"])), tick)

    report_b, tick_b = sample_report("b", k=9), sample_tick(k=9)
    child.do("publish", key=keys.report("b"), hex=messages.encode(report_b).hex())
    child.do("publish", key=keys.clock, hex=messages.encode(tick_b).hex())
    # The parent's own tick reached its own clock subscriber too (as on the MemoryBus).
    got.wait_for(lambda it: any(messages.equal(m, report_b) for m in it) and any(messages.equal(m, tick_b) for m in it))
    assert any(messages.equal(m, tick) for m in got.items)
    assert not parent.rejected


def test_liveliness_kill_and_freeze(spawn, bus_at, endpoint):
    keys = Keys("t2")
    parent = bus_at()
    seen = Collector()
    parent.watch(keys.alive("agent", "*"), seen)

    doomed = spawn("a", connect=[endpoint])
    doomed.do("token", key=keys.alive("agent", "a"))
    seen.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "a")) is True)
    t0 = time.monotonic()
    doomed.proc.kill()
    seen.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "a")) is False, timeout=2.0)
    print(f"killed: token gone after {1e3 * (time.monotonic() - t0):.0f} ms")

    frozen = spawn("b", connect=[endpoint])
    frozen.do("token", key=keys.alive("agent", "b"))
    seen.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "b")) is True)
    t0 = time.monotonic()
    os.kill(frozen.proc.pid, signal.SIGSTOP)
    try:
        seen.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "b")) is False, timeout=2.5)
        print(f"frozen: token gone after {1e3 * (time.monotonic() - t0):.0f} ms (lease 1000 ms)")
    finally:
        os.kill(frozen.proc.pid, signal.SIGCONT)
    # Thawed, it reconnects (Zenoh retries) and its token is seen again; then it exits cleanly.
    seen.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "b")) is True)
    frozen.stop()
    assert frozen.proc.returncode == 0
    seen.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "b")) is False)


def test_garbage_is_counted_and_dropped(spawn, bus_at, endpoint):
    keys = Keys("t3")
    parent = bus_at()
    got = Collector()
    parent.subscribe(keys.report("a"), messages.Report, got)
    parent.subscribe(keys.clock, messages.Tick, got)
    ready = Collector()
    parent.watch(keys.alive("agent", "*"), ready)

    child = spawn("a", connect=[endpoint])
    child.do("token", key=keys.alive("agent", "a"))
    ready.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "a")) is True)

    import msgpack

    good = messages.encode(sample_report("a"))
    body = msgpack.unpackb(good, raw=False)
    wrong_version = msgpack.packb({**body, "v": messages.SCHEMA + 1}, use_bin_type=True)
    impostor = messages.encode(sample_report("b"))  # claims vessel b on vessel a's key
    garbage = [
        (keys.report("a"), os.urandom(64)),
        (keys.report("a"), wrong_version),
        (keys.report("a"), messages.encode(sample_tick())),  # a tick on a report key
        (keys.clock, good),  # a report on the clock key
        (keys.report("a"), impostor),
        (keys.report("a"), b""),
    ]
    for key, payload in garbage:
        child.do("publish_raw", key=key, hex=payload.hex())
    child.do("publish_raw", key=keys.report("a"), hex=good.hex())
    items = got.wait_for(lambda it: len(it) >= 1)
    assert messages.equal(items[0], sample_report("a"))
    deadline = time.monotonic() + TIMEOUT  # each subscriber has its own callback thread
    while sum(parent.rejected.values()) < len(garbage) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert len(got.items) == 1
    assert parent.rejected["a"] == 5  # the ones on vessel a's key
    assert parent.rejected[keys.clock] == 1
    assert sum(parent.rejected.values()) == len(garbage)


def test_query_and_serve_across_processes(spawn, bus_at, endpoint):
    keys = Keys("t4")
    parent = bus_at()
    text = ("[run]\nname = 't4'\n" + "# padding\n" * 500).encode()
    parent.serve(keys.scenario, text)
    parent.token(keys.alive("world-sim", "parent"))

    child = spawn("agent", connect=[endpoint])
    child.do("watch", pattern=keys.alive("world-sim", "*"))
    child.expect(lambda e: e["ev"] == "alive" and e["alive"])
    child.send("query", key=keys.scenario, timeout=2.0)
    assert bytes.fromhex(child.expect(lambda e: e["ev"] == "reply")["hex"]) == text
    child.send("query", key=keys.root + "/nothing-here", timeout=0.3)
    assert child.expect(lambda e: e["ev"] == "reply")["hex"] is None

    # The other way round, and serving a key again replaces its payload. A queryable's
    # declaration reaches the other process asynchronously, and a query that meets no
    # queryable returns None at once: poll, as `fleet.runtime.shell.fetch_scenario` does.
    child.do("serve", key=keys.root + "/child", hex=b"one".hex())
    child.do("serve", key=keys.root + "/child", hex=b"two".hex())
    deadline = time.monotonic() + TIMEOUT
    got = None
    while got is None and time.monotonic() < deadline:
        got = parent.query(keys.root + "/child", timeout=1.0)
        if got is None:
            time.sleep(0.02)
    assert got == b"two"


def test_three_processes_peers_reach_each_other(spawn, endpoint):
    """One listens; two connect to it and then talk directly (gossip)."""
    keys = Keys("t5")
    hub = spawn("hub", listen=[endpoint])
    hub.do("token", key=keys.alive("world-sim", "hub"))
    a = spawn("a", connect=[endpoint])
    b = spawn("b", connect=[endpoint])
    for me, other in ((a, "b"), (b, "a")):
        me.do("subscribe", pattern=keys.report(other), expect="report", tag="report")
        me.do("watch", pattern=keys.alive("agent", "*"))
    a.do("token", key=keys.alive("agent", "a"))
    b.do("token", key=keys.alive("agent", "b"))
    a.expect(lambda e: e["ev"] == "alive" and e["key"] == keys.alive("agent", "b") and e["alive"])
    b.expect(lambda e: e["ev"] == "alive" and e["key"] == keys.alive("agent", "a") and e["alive"])

    ra, rb = sample_report("a", k=1), sample_report("b", k=2)
    a.do("publish", key=keys.report("a"), hex=messages.encode(ra).hex())
    b.do("publish", key=keys.report("b"), hex=messages.encode(rb).hex())
    got_b = b.expect(lambda e: e["ev"] == "msg" and e["tag"] == "report")
    got_a = a.expect(lambda e: e["ev"] == "msg" and e["tag"] == "report")
    assert messages.equal(messages.decode(bytes.fromhex(got_b["hex"])), ra)
    assert messages.equal(messages.decode(bytes.fromhex(got_a["hex"])), rb)

    # Peers talk directly: with the hub gone, a and b still reach each other.
    hub.stop()
    a.do("publish", key=keys.report("a"), hex=messages.encode(sample_report("a", k=5)).hex())
    got = b.expect(lambda e: e["ev"] == "msg" and e["tag"] == "report")
    assert messages.decode(bytes.fromhex(got["hex"])).k == 5


def test_clients_through_a_router(spawn, endpoint):
    """`fleet router`'s topology: clients wait for the router, data goes through it."""
    from fleet.wire import zenoh_bus

    code = (
        "import signal, threading\n"
        "from fleet import zenoh_bus\n"
        "stop = threading.Event()\n"
        "signal.signal(signal.SIGTERM, lambda *_: stop.set())\n"
        f"zenoh_bus.run_router([{endpoint!r}], stop)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    router = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        keys = Keys("t7")
        # No readiness signal from the router: the client's open waits for it (bounded here).
        conf = zenoh_bus.config("client", connect=[endpoint], connect_timeout_ms=int(TIMEOUT * 1000))
        with zenoh_bus.ZenohBus("parent", conf) as parent:
            got = Collector()
            parent.subscribe(keys.state("a"), messages.Report, got)  # any kind may be expected on any key
            seen = Collector()
            parent.watch(keys.alive_all, seen)
            child = spawn("a", mode="client", connect=[endpoint])
            child.do("token", key=keys.alive("agent", "a"))
            seen.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "a")) is True)
            child.do("publish", key=keys.state("a"), hex=messages.encode(sample_report("a")).hex())
            assert messages.equal(got.wait_for(lambda it: len(it) == 1)[0], sample_report("a"))
            child.stop()
            seen.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "a")) is False)
    finally:
        router.terminate()
        assert router.wait(timeout=5) == 0


def test_close_is_idempotent_and_publish_after_close_is_a_no_op(endpoint):
    from fleet.wire import zenoh_bus

    with zenoh_bus.ZenohBus("solo", zenoh_bus.config(listen=[endpoint])) as bus:
        bus.subscribe("fleet/x/**", None, lambda m: None)
        bus.token("fleet/x/alive/solo")
        bus.watch("fleet/x/alive/**", lambda k, a: None)
        bus.serve("fleet/x/scenario", b"s")
        assert bus.query("fleet/x/scenario", timeout=1.0) == b"s"  # a session answers its own queries
        bus.publish(Keys("x").clock, sample_tick())
    bus.close()
    bus.publish(Keys("x").clock, sample_tick())
    assert bus.query("fleet/x/scenario", timeout=0.1) is None
    assert bus.closed


def test_a_forgotten_close_does_not_hang_the_exit(endpoint):
    """Callback subscribers and an open session used to hang the interpreter at exit."""
    code = (
        "from fleet import zenoh_bus\n"
        f"bus = zenoh_bus.ZenohBus('careless', zenoh_bus.config(listen=[{endpoint!r}]))\n"
        "bus.subscribe('fleet/x/**', None, print)\n"
        "bus.watch('fleet/x/**', print)\n"
        "bus.token('fleet/x/alive/careless')\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", code], env=env, timeout=TIMEOUT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_callback_exceptions_never_escape(spawn, bus_at, endpoint):
    keys = Keys("t6")
    parent = bus_at()
    got = Collector()

    def explode(msg: Any) -> None:
        got(msg)
        raise RuntimeError("a handler bug")

    parent.subscribe(keys.clock, messages.Tick, explode)
    ready = Collector()
    parent.watch(keys.alive_all, ready)
    child = spawn("a", connect=[endpoint])
    child.do("token", key=keys.alive("agent", "a"))
    ready.wait_for(lambda ev: alive_state(ev, keys.alive("agent", "a")) is True)
    for k in range(3):
        child.do("publish", key=keys.clock, hex=messages.encode(sample_tick(k)).hex())
    got.wait_for(lambda it: len(it) == 3)
    assert parent.callback_errors == 3


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "child":
        child_main(sys.argv[2], sys.argv[3])
    else:
        sys.exit(pytest.main([str(HERE), "-v", "-s"]))

"""A hostile peer on the live bus (issue 11, item 6): a lockstep `fleet run` of Test one over
Zenoh while a plain Zenoh session of the test's own publishes garbage on every key. Once as
an outsider without the run key (every drop is a `signature` one), once with it (a buggy
insider: every drop is a validation reason). Either way the run's timeseries.csv is the
golden one, byte for byte, and the drops are counted in metrics.json."""

from __future__ import annotations

import hashlib
import json
import random
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")

from fleet.wire import messages, zenoh_bus  # noqa: E402
from fleet.wire.messages import Command, Event, Keys, Obstacles, Report, State, Stats, Tick  # noqa: E402

from .procs import children, wait_for  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TEST_ONE = ROOT / "scenarios" / "paper-test-1.toml"
PINNED = json.loads((ROOT / "tests" / "golden" / "hashes.json").read_text())
VESSELS = ("leader", "follower1", "follower2")
VALIDATION = {"malformed", "sender", "unknown_sender", "shape", "nonfinite", "range", "stale", "ahead", "duplicate"}


def report(sender: str, **kw) -> Report:
    base = dict(
        sender=sender, k=5, t=5.0, role="follower", x=0.0, y=0.0, course=0.0, speed=2.0, n=900.0,
        arrived=False, plan=np.zeros((31, 2)), plan_step=0.5,
    )  # fmt: skip
    return Report(**(base | kw))


def state(vessel: str, **kw) -> State:
    x = np.zeros(9)
    return State(**(dict(sender="world-sim", k=5, t=5.0, vessel=vessel, x=x) | kw))


def command(sender: str, **kw) -> Command:
    return Command(**(dict(sender=sender, k=5, t=5.0, delta=0.0, n=900.0, target=np.zeros(2), T=0.01) | kw))


def hostile(keys: Keys, rng: random.Random) -> list[tuple[str, bytes]]:
    """(key, message bytes): random bytes and wrong-shape msgpack on every key, and
    well-formed messages with bad arrays, unknown senders, out-of-window ticks and
    out-of-limit values, each refused whatever the receiver's clock."""
    nan, far = float("nan"), 10_000
    out: list[tuple[str, Tick | State | Obstacles | Command | Report | Event | Stats]] = [
        (keys.clock, Tick(sender="world-sim", k=far, t=float(far))),
        (keys.clock, Tick(sender="world-sim", k=-1, t=-1.0, done=True)),
        (keys.clock, Tick(sender="world-sim", k=6, t=99.0)),
        (keys.clock, Tick(sender="ghost", k=6, t=6.0)),
        (keys.obstacles, Obstacles(sender="obstacle-gen", k=6, t=6.0, ids=("o",), circles=np.zeros(5))),
        (keys.obstacles, Obstacles(sender="obstacle-gen", k=6, t=6.0, ids=("o",), circles=np.full((1, 5), nan))),
        (keys.obstacles, Obstacles(sender="ghost", k=6, t=6.0, ids=(), circles=np.zeros((0, 5)))),
        (keys.obstacles, Obstacles(sender="obstacle-gen", k=-far, t=-float(far), ids=(), circles=np.zeros((0, 5)))),
        (keys.report("intruder"), report("intruder", plan=np.zeros((0, 2)))),
        (keys.command("intruder"), command("intruder")),
        (keys.events, Event(sender="ghost", t=1.0, kind="goal", data={"vessel": "leader"})),
        (keys.links_of("ghost"), Event(sender="ghost", t=0.0, kind="agent_ready", data={"vessel": "ghost", "hears": []})),
        (keys.links_of("leader"), Event(sender="leader", t=0.0, kind="agent_ready", data={"vessel": "follower1", "hears": []})),
        (keys.stats_of("ghost"), Stats(sender="ghost", name="vessel-agent:ghost", pid=1, host="x")),
        (keys.stats_of("leader"), Stats(sender="leader", name="vessel-agent:leader", pid=1, host="x", counters={"links": 1})),
    ]
    for v in VESSELS:
        out += [
            (keys.report(v), report(v, plan=np.zeros((0, 2)))),
            (keys.report(v), report(v, plan=np.zeros(31))),
            (keys.report(v), report(v, plan=np.full((31, 2), nan))),
            (keys.report(v), report(v, speed=31.6)),
            (keys.report(v), report(v, k=-3, t=-3.0)),
            (keys.state(v), state(v, x=np.zeros(8))),
            (keys.state(v), state(v, x=np.full(9, nan))),
            (keys.state(v), state(v, x=np.array([0, 0, 0, 31.6, 0, 0, 0, 0, 20100.0]))),
            (keys.state(v), state(v, sender=v)),
            (keys.state(v), state(v, k=far, t=float(far))),
            (keys.command(v), command(v, n=20100.0)),
            (keys.command(v), command(v, target=np.full(2, nan))),
            (keys.command(v), command(v, k=-2, t=-2.0)),
        ]
    wire = [(key, messages.encode(msg)) for key, msg in out]
    every = sorted({key for key, _ in wire})
    for key in every:
        wire.append((key, bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 120)))))
        wire.append((key, msgpack.packb({"v": 1, "kind": "state", "from": "world-sim", "k": "one", "x": [1, 2]})))
    return wire


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def sim_of(proc: subprocess.Popen) -> int:
    sims = [p for p in children(proc.pid) if "world_sim.main" in Path(f"/proc/{p}/cmdline").read_text()]
    return sims[0] if sims else 0


def fuzz(out: Path, insider: bool) -> dict:
    """Run Test one over Zenoh with a hostile peer; the run's metrics."""
    proc = subprocess.Popen(
        [str(Path(sys.executable).parent / "fleet"), "run", str(TEST_ONE), "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert wait_for(lambda: sim_of(proc) != 0, 30), "no simulator"
        sim = sim_of(proc)
        argv = Path(f"/proc/{sim}/cmdline").read_bytes().split(b"\0")
        endpoint = argv[argv.index(b"--listen") + 1].decode()
        keys = Keys(f"paper-test-1-{proc.pid}")
        env = dict(e.split(b"=", 1) for e in Path(f"/proc/{sim}/environ").read_bytes().split(b"\0") if b"=" in e)
        run_key = env[b"FLEET_RUN_KEY"] if insider else None
        payloads = [(key, messages.seal(body, key, run_key)) for key, body in hostile(keys, random.Random(11))]
        with zenoh.open(zenoh_bus.config(connect=[endpoint])) as session:
            tokens: set[str] = set()
            ticks = threading.Semaphore(0)
            lock = threading.Lock()

            def on_token(sample: zenoh.Sample) -> None:
                with lock:
                    (tokens.add if sample.kind == zenoh.SampleKind.PUT else tokens.discard)(str(sample.key_expr))

            alive = session.liveliness().declare_subscriber(f"{keys.root}/alive/**", on_token, history=True)
            clock = session.declare_subscriber(keys.clock, lambda s: ticks.release())
            assert wait_for(lambda: len(tokens) >= 5, 90), tokens  # a link to every node is up
            for _ in range(5):
                assert ticks.acquire(timeout=90), "the run did not start"  # under way
            for _ in range(20):
                for key, payload in payloads:
                    session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
                time.sleep(0.05)
            clock.undeclare()
            alive.undeclare()
        _, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=20)
    assert proc.returncode == 0, stderr
    assert sha256(out / "timeseries.csv") == PINNED["paper-test-1"]
    return json.loads((out / "metrics.json").read_text())


def reasons(metrics: dict) -> dict[str, set[str]]:
    return {node: {r for counts in kinds.values() for r in counts} for node, kinds in metrics["rejected"].items()}


def test_an_outsider_without_the_key_changes_nothing(tmp_path):
    out = tmp_path / "outsider"
    metrics = fuzz(out, insider=False)
    by_node = reasons(metrics)
    nodes = {"world-sim", "obstacle-gen"} | {f"vessel-agent:{v}" for v in VESSELS}
    assert nodes <= set(by_node), by_node
    assert all(found - {"duplicate"} == {"signature"} for found in by_node.values()), by_node  # a resend may be a duplicate
    assert metrics["rejected"]["obstacle-gen"]["clock"]["signature"] > 0
    assert metrics["comms"]["delivered"] == metrics["comms"]["sent"]
    assert_run_sends_only(metrics, out)  # what the run itself sent


def test_an_insider_with_the_key_is_stopped_by_validation(tmp_path):
    out = tmp_path / "insider"
    metrics = fuzz(out, insider=True)
    by_node = reasons(metrics)
    found = set().union(*by_node.values())
    assert "signature" not in found and found <= VALIDATION, found
    assert {"malformed", "unknown_sender", "shape", "nonfinite", "range", "stale", "ahead", "sender"} <= found
    for v in VESSELS:
        rep = metrics["rejected"][f"vessel-agent:{v}"]["report"]
        assert rep["unknown_sender"] > 0 and rep["shape"] > 0 and rep["nonfinite"] > 0
    assert metrics["rejected"]["world-sim"]["command"]["range"] > 0
    assert metrics["comms"]["delivered"] == metrics["comms"]["sent"]
    assert_run_sends_only(metrics, out)  # no forgery counted as delivered


def undisturbed_sends(out: Path) -> int:
    """What the run itself sends: each of 3 vessels reports to its 2 peers every tick it ran
    (the timeseries has one row per vessel per tick), so 3 x 2 x ticks."""
    ticks = ((out / "timeseries.csv").read_text().count("\n") - 1) // 3
    return 3 * 2 * ticks


def assert_run_sends_only(metrics: dict, out: Path) -> None:
    """The links counted the run's own reports and nothing else. Links are counted on the
    receiving side, so a report of the final tick that reaches a peer whose agent has already
    ended is not counted (seen once in a full CI run: 1685 of 1686): the count may fall short
    by at most that final tick's 3 x 2 reports, never exceed them (a forgery counted as
    delivered would)."""
    expected = undisturbed_sends(out)
    assert expected - 3 * 2 <= metrics["comms"]["sent"] <= expected, (metrics["comms"], expected)

"""The distributed runtime: one OS process per node over Zenoh (issue 3)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from fleet.config import scenario as scenario_io
from fleet.tools.launcher import run_memory
from fleet.wire import messages

from .procs import children, matching, wait_for

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
TEST_ONE = ROOT / "scenarios" / "paper-test-1.toml"


def fleet(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "fleet"), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def node(*args: str, log: Path) -> subprocess.Popen:
    stream = open(log, "w")
    return subprocess.Popen([str(BIN / args[0]), *args[1:]], stdout=stream, stderr=subprocess.STDOUT, start_new_session=True)


def test_test_one_over_zenoh_matches_the_memory_bus(tmp_path):
    out = tmp_path / "zenoh"
    proc = fleet("run", str(TEST_ONE), "--out", str(out))
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert "collisions: 0" in stdout and "goals reached: 3/3" in stdout
    result = json.loads((out / "metrics.json").read_text())
    assert result["bus"] == "zenoh"
    pids = {n["pid"] for n in result["nodes"]}
    assert len(result["nodes"]) >= 5 and len(pids) == len(result["nodes"])
    names = {n["name"] for n in result["nodes"]}
    assert {"world-sim", "obstacle-gen", "vessel-agent:leader", "vessel-agent:follower1", "vessel-agent:follower2"} <= names
    assert result["collisions"] == []
    assert all(v["reached_goal"] for v in result["vessels"].values())
    memory = tmp_path / "memory"
    run_memory(scenario_io.load(TEST_ONE), memory)
    assert (out / "timeseries.csv").read_bytes() == (memory / "timeseries.csv").read_bytes()


def test_nodes_started_by_hand_with_a_router(tmp_path):
    from fleet.wire.zenoh_bus import free_port

    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    run = f"manual-{os.getpid()}"
    out = tmp_path / "run"
    procs = [node("fleet", "router", "--listen", endpoint, log=tmp_path / "router.log")]
    try:
        sim = node("world-sim", "--scenario", str(TEST_ONE), "--run", run, "--out", str(out), "--connect", endpoint, log=tmp_path / "sim.log")
        procs.append(sim)
        procs.append(node("obstacle-gen", "--run", run, "--connect", endpoint, log=tmp_path / "gen.log"))
        for vid in ("leader", "follower1", "follower2"):
            procs.append(node("vessel-agent", "--id", vid, "--run", run, "--connect", endpoint, log=tmp_path / f"{vid}.log"))
        assert sim.wait(timeout=240) == 0, (tmp_path / "sim.log").read_text()
        result = json.loads((out / "metrics.json").read_text())
        assert result["collisions"] == []
        assert all(v["reached_goal"] for v in result["vessels"].values())
        assert len(result["nodes"]) == 5
        for p in procs[2:]:
            assert p.wait(timeout=10) == 0
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                p.wait(timeout=10)


def start_realtime_run(tmp_path: Path, scale: str = "20") -> tuple[subprocess.Popen, Path]:
    out = tmp_path / "rt"
    proc = fleet("run", str(TEST_ONE), "--out", str(out), "--realtime", scale)
    assert wait_for(lambda: len(children(proc.pid)) >= 5, 30), "the nodes did not start"
    assert wait_for(lambda: (out / "logs").exists(), 10)
    # the run is under way once the simulator's first rows are on disk (every node is up)
    series = out / "timeseries.csv"
    assert wait_for(lambda: series.is_file() and series.read_text().count("\n") > 3, 60), "no rows came"
    return proc, out


def run_name(proc: subprocess.Popen) -> str:
    return f"paper-test-1-{proc.pid}"


def test_ctrl_c_stops_every_node(tmp_path):
    proc, _ = start_realtime_run(tmp_path)
    kids = children(proc.pid)
    proc.send_signal(signal.SIGINT)
    started = time.monotonic()
    proc.communicate(timeout=10)
    assert time.monotonic() - started < 5.0
    assert wait_for(lambda: not matching(run_name(proc)), 2.0), matching(run_name(proc))
    assert not [k for k in kids if Path(f"/proc/{k}").exists() and "fleet" in Path(f"/proc/{k}/cmdline").read_text()]


def test_a_crashed_simulator_ends_the_run(tmp_path):
    proc, _ = start_realtime_run(tmp_path)
    sim = [pid for pid in children(proc.pid) if "world_sim.main" in Path(f"/proc/{pid}/cmdline").read_text()]
    assert sim
    os.kill(sim[0], signal.SIGKILL)
    started = time.monotonic()
    _, stderr = proc.communicate(timeout=10)
    assert time.monotonic() - started < 5.0
    assert proc.returncode == 1
    assert "world-sim" in stderr and "Traceback" not in stderr
    assert wait_for(lambda: not matching(run_name(proc)), 2.0), matching(run_name(proc))


def test_a_killed_agent_is_noticed_and_the_run_completes(tmp_path):
    proc, out = start_realtime_run(tmp_path)
    victim = [pid for pid in children(proc.pid) if "follower2" in Path(f"/proc/{pid}/cmdline").read_text()]
    assert victim
    os.kill(victim[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    result = json.loads((out / "metrics.json").read_text())
    lost = [e for e in result["events"] if e["kind"] == "agent_lost" and e["vessel"] == "follower2"]
    assert lost, result["events"]
    assert result["collisions"] == []
    assert result["vessels"]["leader"]["reached_goal"] and result["vessels"]["follower1"]["reached_goal"]
    assert not result["vessels"]["follower2"]["reached_goal"]  # its hull drifts, a contact the others avoid
    assert not matching(run_name(proc))


def garbage(rng: random.Random, key: str) -> list[bytes]:
    """Random bytes, a wrong schema version, a wrong kind, another sender's claim."""
    import msgpack
    import numpy as np

    report = messages.Report(
        sender="intruder", k=1, t=1.0, role="leader", x=0.0, y=0.0, course=0.0, speed=0.0, n=0.0,
        arrived=False, plan=np.zeros((3, 2)), plan_step=0.5,
    )  # fmt: skip
    wrong_version = msgpack.packb({"v": 99, "kind": "tick", "from": "world-sim", "k": 1, "t": 1.0})
    return [
        bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 200))),
        wrong_version,
        messages.encode(messages.Event(sender="x", t=1.0, kind="goal")),  # a wrong kind for most keys
        messages.encode(report),  # claims to be someone it is not, on a vessel key
        msgpack.packb({"v": 1, "kind": "state", "from": "world-sim", "k": "one"}),
    ]


def test_fuzzed_payloads_on_every_key_crash_nothing(tmp_path):
    from fleet.wire.zenoh_bus import ZenohBus, config

    proc, out = start_realtime_run(tmp_path, scale="25")
    run = run_name(proc)
    keys = messages.Keys(run)
    targets = [keys.clock, keys.obstacles, keys.events, keys.links_of("leader"), keys.stats_of("leader")]
    for vid in ("leader", "follower1", "follower2"):
        targets += [keys.state(vid), keys.command(vid), keys.report(vid)]
    logs = out / "logs" / "world-sim.log"
    # the launcher's simulator listens on a loopback port; find it from its command line
    sim = [pid for pid in children(proc.pid) if "world_sim.main" in Path(f"/proc/{pid}/cmdline").read_text()][0]
    argv = Path(f"/proc/{sim}/cmdline").read_bytes().split(b"\0")
    endpoint = argv[argv.index(b"--listen") + 1].decode()
    rng = random.Random(1)
    with ZenohBus("fuzzer", config(connect=[endpoint])) as bus:
        for _ in range(10):
            for key in targets:
                for payload in garbage(rng, key):
                    bus.publish_raw(key, payload)
            time.sleep(0.1)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    result = json.loads((out / "metrics.json").read_text())
    assert result["completed"]
    assert result["comms"]["rejected"] > 0
    assert all(n.get("exit") == 0 for n in result["nodes"]), result["nodes"]
    assert "Traceback" not in logs.read_text()

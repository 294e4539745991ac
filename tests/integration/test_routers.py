"""`fleet run --topology routers:N`: N meshed routers on loopback, each node the client of one."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.tools import topology
from fleet.tools.launcher import plan_children

from .procs import children, cmdline, wait_for

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
TEST_ONE = ROOT / "scenarios" / "paper-test-1.toml"
VESSELS = ["leader", "follower1", "follower2"]


def fleet_run(*args: str) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "fleet"), "run", str(TEST_ONE), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def single(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("router")
    proc = fleet_run("--topology", "router", "--out", str(out))
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    return out


@pytest.mark.parametrize("n", [2, 3])
def test_meshed_routers_give_the_single_router_timeseries(single, tmp_path, n):
    out = tmp_path / "mesh"
    proc = fleet_run("--topology", f"routers:{n}", "--out", str(out))
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert "goals reached: 3/3" in stdout
    assert (out / "timeseries.csv").read_bytes() == (single / "timeseries.csv").read_bytes()
    m = json.loads((out / "metrics.json").read_text())
    assert m["topology"] == f"routers:{n}" and json.loads((single / "metrics.json").read_text())["topology"] == "router"
    routers = [node for node in m["nodes"] if node["name"].startswith("router")]
    assert [r["name"] for r in routers] == [f"router-{i}" for i in range(1, n + 1)]
    assert all(r["exit"] is not None for r in routers)  # stopped with the run, none left behind


def test_each_router_links_to_the_ones_before_it_and_nodes_spread_round_robin(tmp_path):
    kids, args = plan_children(tmp_path / "s.toml", "run", tmp_path, 7000, None, {}, "routers:3", vessels=VESSELS)
    routers = {ch.name: ch for ch in kids if ch.name.startswith("router")}
    assert list(routers) == ["router-1", "router-2", "router-3"]
    listen = {name: ch.argv[ch.argv.index("--listen") + 1] for name, ch in routers.items()}
    assert listen["router-1"] == "tcp/127.0.0.1:7000" and len(set(listen.values())) == 3
    links = {name: [ch.argv[i + 1] for i, a in enumerate(ch.argv) if a == "--connect"] for name, ch in routers.items()}
    assert links == {"router-1": [], "router-2": [listen["router-1"]], "router-3": [listen["router-1"], listen["router-2"]]}
    assert [ch.critical for ch in routers.values()] == [True, False, False]

    def router_of(node: str) -> str:
        a = args[node]
        assert a[a.index("--mode") + 1] == "client"
        return {v: k for k, v in listen.items()}[a[a.index("--connect") + 1]]

    assert {node: router_of(node) for node in args} == {
        "world-sim": "router-1", "obstacle-gen": "router-1", "viz": "router-1",
        "vessel-agent:leader": "router-1", "vessel-agent:follower1": "router-2", "vessel-agent:follower2": "router-3",
    }
    sim = next(ch for ch in kids if ch.name == "world-sim")
    assert sim.argv[sim.argv.index("--connect") + 1] == listen["router-1"] and "--listen" not in sim.argv


@pytest.mark.parametrize("text", ["routers:1", "routers:17", "routers:", "mesh", "routers:two"])
def test_bad_topologies_are_refused(text):
    with pytest.raises(topology.TopologyError, match="routers:N"):
        topology.parse(text)
    proc = subprocess.run([str(BIN / "fleet"), "run", str(TEST_ONE), "--topology", text], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "routers:N" in proc.stderr, proc.stderr


def test_a_killed_router_loses_only_its_clients(tmp_path):
    """routers:2 at 20x real time: router-2 (follower1's) is killed mid-run. follower1 drops out
    of the barrier (agent_lost); the others, all on router-1, finish the run and reach their goals."""
    out = tmp_path / "cut"
    proc = fleet_run("--topology", "routers:2", "--realtime", "20", "--out", str(out))
    try:
        series = out / "timeseries.csv"
        assert wait_for(lambda: series.is_file() and series.read_text().count("\n") > 60, 120), "no rows came"
        second = [pid for pid in children(proc.pid) if " router " in cmdline(pid) and "--connect" in cmdline(pid)]
        assert len(second) == 1, [cmdline(p) for p in children(proc.pid)]
        os.kill(second[0], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] is True and m["collisions"] == []
    lost = {e["vessel"] for e in m["events"] if e["kind"] == "agent_lost" and e["t"] < m["sim_time"]}
    assert lost == {"follower1"}, m["events"]
    assert m["vessels"]["leader"]["reached_goal"] and m["vessels"]["follower2"]["reached_goal"], m["vessels"]
    exits = {n["name"]: n["exit"] for n in m["nodes"]}
    assert exits["router-2"] == -signal.SIGKILL and exits["router-1"] is not None

"""A node waiting for its router gives up after --connect-timeout and honours signals; a bad
--zenoh-config is exit 2 and one line for every node and `fleet router` (docs/spec.md, "Limits")."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fleet.wire.zenoh_bus import free_port

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = str(ROOT / "scenarios" / "paper-test-1.toml")
NODES = {
    "vessel-agent": ["-m", "vessel_agent.main", "--id", "leader", "--run", "t"],
    "obstacle-gen": ["-m", "world_sim.obstacle_main", "--run", "t"],
    "world-sim": ["-m", "world_sim.main", "--scenario", SCENARIO, "--out", "OUT", "--run", "t"],
    "viewer": ["-m", "fleet.viewer", "--run", "t", "--out", "OUT"],
    "fleet router": ["-m", "fleet.tools.cli", "router"],
}
CONFIGS = {
    "missing": (None, "expected an existing Zenoh JSON5 config file, got no such file"),
    "not JSON5": ("{ mode: ", "expected a Zenoh 1.10 JSON5 config, got"),
    "rejected": ("{ bananas: 1 }", "unknown field `bananas`"),
}


def start(argv: list[str], tmp_path: Path) -> subprocess.Popen:
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    env = os.environ | {"FLEET_RUN_KEY": "test-key"}  # a keyed node: its only line is the error
    return subprocess.Popen([sys.executable, *argv], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def absent_router() -> str:
    return f"tcp/127.0.0.1:{free_port()}"  # nobody listens there


def test_a_client_gives_up_on_an_absent_router(tmp_path) -> None:
    proc = start([*NODES["vessel-agent"], "--mode", "client", "--connect", absent_router(), "--connect-timeout", "1.5"], tmp_path)
    began = time.monotonic()
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 1
    assert len(err.strip().splitlines()) == 1 and "no router answered on tcp/127.0.0.1:" in err and "within 1.5 s" in err
    assert time.monotonic() - began < 15  # 1.5 s, plus start-up on a loaded machine


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_client_waiting_for_its_router_honours_signals(tmp_path, signum) -> None:
    proc = start([*NODES["obstacle-gen"], "--mode", "client", "--connect", absent_router(), "--connect-timeout", "120"], tmp_path)
    try:
        time.sleep(3.0)  # imported, and blocked in zenoh.open
        assert proc.poll() is None
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "Traceback" not in err


@pytest.mark.parametrize("case", CONFIGS)
@pytest.mark.parametrize("node", NODES)
def test_a_bad_zenoh_config_is_exit_2_and_one_line(tmp_path, node, case) -> None:
    text, said = CONFIGS[case]
    path = tmp_path / "zenoh.json5"
    if text is not None:
        path.write_text(text)
    argv = [*NODES[node], "--zenoh-config", str(path)] + ([] if node == "fleet router" else ["--connect", absent_router()])
    proc = start(argv, tmp_path)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert len(err.strip().splitlines()) == 1 and f"{path}: --zenoh-config: " in err and said in err
    assert "Traceback" not in err and "listening" not in out


def test_fleet_router_on_an_address_it_cannot_bind_is_exit_2(tmp_path) -> None:
    proc = start([*NODES["fleet router"], "--listen", "tcp/192.0.2.1:7447"], tmp_path)  # TEST-NET-1: not ours
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip().startswith("fleet router: --listen: expected options Zenoh can open a session with, got")
    assert len(err.strip().splitlines()) == 1

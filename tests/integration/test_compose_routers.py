"""`fleet compose --routers 2`: paper Test one over two meshed router containers, one of them cut off.

Select with `-m docker`; skipped without a Docker engine unless FLEET_REQUIRE_DOCKER=1, as
in test_compose.py (whose `images` fixture builds the images). Kept short: 60 s of Test one
at 4x real time, so the run itself is about 15 s of wall clock.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .test_compose import images  # noqa: F401 - the fixture: scripts/make-images, once

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.docker

SCALE, DURATION, CUT_AT = 4, 60.0, 12.0  # realtime x4, 60 s of simulation, router-2 cut at t = 12 s


def _compose() -> list[str]:
    try:
        if subprocess.run(["docker", "compose", "version"], capture_output=True, timeout=30).returncode == 0:
            return ["docker", "compose"]
    except (OSError, subprocess.TimeoutExpired):
        pass
    return ["docker-compose"]


def _sim_time(series: Path) -> float:
    """The newest tick's t in a timeseries.csv being written (0 before the first row)."""
    try:
        last = series.read_text().rstrip("\n").rsplit("\n", 1)[-1]
        return float(last.split(",", 1)[0])
    except (OSError, ValueError):
        return 0.0


def test_cutting_off_one_router_loses_its_clients_only(images: None, tmp_path: Path) -> None:  # noqa: F811
    """router-2 (follower1's only router) loses the network at t = 12 s, for good.

    follower1 is cut off from everyone: the simulator drops it from its barrier (an
    `agent_lost` event) and finishes the run with the leader and follower2, which reach
    router-1 directly; follower1's agent, seeing the simulator's token gone, leaves, and
    router-2 leaves once the simulator has been gone 3 s (`--until-done`). Every container
    exits by itself and metrics.json is on disk: no hang.
    """
    out = tmp_path / "routers.yml"
    made = subprocess.run(
        [sys.executable, "-m", "fleet.tools.cli", "compose", str(ROOT / "scenarios" / "paper-test-1.toml"), "--routers", "2", "-o", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )
    assert made.returncode == 0, made.stderr
    text = out.read_text()
    assert "--connect tcp/router-2:7447" in text and "--listen tcp/0.0.0.0:7447 --connect tcp/router-1:7447" in text
    run = f"t-routers-{os.getpid()}"
    project = f"fleetrouters{os.getpid()}"
    env = os.environ | {"FLEET_RUN": run, "FLEET_SIM_ARGS": f"--realtime {SCALE} --set run.duration={DURATION}", "FLEET_AGENT_ARGS": "--realtime"}
    base = [*_compose(), "-p", project, "-f", str(out)]

    def container(service: str) -> str:
        return subprocess.run([*base, "ps", "-a", "-q", service], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60).stdout.strip()

    started = time.monotonic()
    try:
        up = subprocess.run([*base, "up", "-d", "--no-build"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=180)
        assert up.returncode == 0, up.stderr[-3000:]
        series = tmp_path / "runs" / "compose" / run / "timeseries.csv"
        deadline = time.monotonic() + 120
        while _sim_time(series) < CUT_AT and time.monotonic() < deadline:
            time.sleep(0.2)
        assert _sim_time(series) >= CUT_AT, "the run did not get under way"
        cut = subprocess.run(["docker", "network", "disconnect", f"{project}_fleet", container("router-2")], capture_output=True, text=True, timeout=60)
        assert cut.returncode == 0, cut.stderr
        cut_at = _sim_time(series)
        sim = subprocess.run(["docker", "wait", container("world-sim")], capture_output=True, text=True, timeout=120)
        assert sim.stdout.strip() == "0", sim
        codes = {}
        for service in ("router-1", "router-2", "obstacle-gen", "leader", "follower1", "follower2"):
            codes[service] = subprocess.run(["docker", "wait", container(service)], capture_output=True, text=True, timeout=60).stdout.strip()
        elapsed = time.monotonic() - started
    finally:
        subprocess.run([*base, "logs", "--no-color"], cwd=tmp_path, env=env, stdout=open(tmp_path / "compose.log", "w"), stderr=subprocess.STDOUT, timeout=60)
        subprocess.run([*base, "down", "--remove-orphans", "--timeout", "10"], cwd=tmp_path, env=env, capture_output=True, timeout=120)
    assert set(codes.values()) == {"0"}, codes  # every node, the cut router and its client too, ended by itself
    m = json.loads((tmp_path / "runs" / "compose" / run / "metrics.json").read_text())
    assert m["completed"] is True and m["sim_time"] == DURATION and m["collisions"] == []
    lost = [e for e in m["events"] if e["kind"] == "agent_lost"]
    assert [e["vessel"] for e in lost] == ["follower1"] and cut_at <= lost[0]["t"] < DURATION, (cut_at, m["events"])
    reported = {n["name"] for n in m["nodes"]}
    # the nodes on router-1 sent their end-of-run stats to the simulator; follower1 could not
    assert reported == {"world-sim", "obstacle-gen", "vessel-agent:leader", "vessel-agent:follower2"}, reported
    # the leader and follower2 still heard each other after the cut; follower1 only by radar
    counters = m["node_counters"]
    assert counters["vessel-agent:leader"].get("peer_contact", 0) > 10, counters
    assert elapsed < 180, elapsed

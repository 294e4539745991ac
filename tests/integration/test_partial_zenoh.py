"""Every abnormal end of a Zenoh run leaves its data on disk, and a forged command changes nothing (issue 11)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fleet.tools import cli
from fleet.wire import messages

from .procs import children, wait_for

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
TEST_ONE = ROOT / "scenarios" / "paper-test-1.toml"


def start(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, Path]:
    """A realtime run under way: its first rows are on disk (no fixed sleep)."""
    out = tmp_path / "run"
    proc = subprocess.Popen([str(BIN / "fleet"), "run", str(TEST_ONE), "--out", str(out), "--realtime", "10", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    series = out / "timeseries.csv"
    assert wait_for(lambda: series.is_file() and series.read_text().count("\n") > 10, 60), "no rows came"
    return proc, out


def assert_partial(out: Path, reason: str) -> dict:
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["completed"] is False and reason in metrics["reason"], metrics.get("reason")
    rows = (out / "timeseries.csv").read_text().splitlines()[1:]
    last_t = float(rows[-1].split(",")[0])
    assert last_t >= 1.0 and len(rows) == 3 * (int(last_t) + 1)  # every vessel at every tick so far
    assert metrics["sim_time"] >= last_t - 1.0
    assert (out / "events.jsonl").is_file() and (out / "timing.csv").is_file()
    assert cli.main(["report", str(out)]) == 0
    return metrics


@pytest.mark.parametrize(("signum", "code", "reason"), [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
def test_stopping_the_launcher_closes_the_run_directory(tmp_path, signum, code, reason):
    proc, out = start(tmp_path)
    proc.send_signal(signum)
    proc.communicate(timeout=20)
    assert proc.returncode == code
    assert_partial(out, reason)


def test_a_killed_simulator_leaves_its_rows_and_the_launcher_closes_metrics(tmp_path):
    proc, out = start(tmp_path)
    sim = [pid for pid in children(proc.pid) if "world_sim.main" in Path(f"/proc/{pid}/cmdline").read_text()]
    time.sleep(0.5)
    os.kill(sim[0], signal.SIGKILL)
    proc.communicate(timeout=20)
    assert proc.returncode == 1
    metrics = assert_partial(out, "world-sim")
    assert metrics["recovered_from"] == ["timeseries.csv", "timing.csv", "events.jsonl"]


@pytest.mark.parametrize(
    ("node", "topology"),
    [("world_sim.obstacle_main", "peer"), ("fleet.tools.cli router", "router")],
    ids=["obstacle-gen", "router"],
)
def test_a_killed_generator_or_router_leaves_the_rows_so_far(tmp_path, node, topology):
    # the run cannot go on without them; it must end, and what it had must be on disk
    proc, out = start(tmp_path, "--topology", topology)
    victim = [pid for pid in children(proc.pid) if node in Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")]
    assert victim, node
    os.kill(victim[0], signal.SIGKILL)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1, stderr
    assert "Traceback" not in stderr
    assert_partial(out, "")


def test_a_forged_command_over_zenoh_is_rejected(tmp_path):
    from fleet.wire.zenoh_bus import ZenohBus, config

    proc, out = start(tmp_path, "--set", "run.duration=60.0")
    sim = [pid for pid in children(proc.pid) if "world_sim.main" in Path(f"/proc/{pid}/cmdline").read_text()][0]
    argv = Path(f"/proc/{sim}/cmdline").read_bytes().split(b"\0")
    endpoint = argv[argv.index(b"--listen") + 1].decode()
    keys = messages.Keys(f"paper-test-1-{proc.pid}")
    ticks: list[messages.Tick] = []
    with ZenohBus("intruder", config(connect=[endpoint])) as bus:
        bus.subscribe(keys.clock, messages.Tick, ticks.append)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            if ticks:
                tick = ticks[-1]
                forged = messages.Command(sender="leader", k=tick.k, t=tick.t, delta=0.0, n=20100.0, target=np.zeros(2), T=0.0)
                bus.publish(keys.command("leader"), forged)
            time.sleep(0.05)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["completed"] and metrics["collisions"] == []
    assert sum(metrics["rejected"]["world-sim"]["command"].values()) > 0  # by the wire's range check or the simulator's
    assert metrics["vessels"]["leader"]["n_rpm"]["max"] <= 3700.0

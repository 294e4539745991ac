"""Faults over Zenoh with real processes and signals: same outcomes, same bytes as in memory."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fleet.config import scenario as scenario_io
from fleet.tools.launcher import run_memory

ROOT = Path(__file__).resolve().parents[2]
TEST_ONE = ROOT / "scenarios" / "paper-test-1.toml"
FLEET = Path(sys.executable).parent / "fleet"


def run_zenoh(out: Path, *overrides: str, realtime: str | None = None) -> dict:
    args = [str(FLEET), "run", str(TEST_ONE), "--out", str(out)] + (["--realtime", realtime] if realtime else [])
    for o in overrides:
        args += ["--set", o]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "metrics.json").read_text())


@pytest.mark.parametrize(
    "overrides",
    [
        ("comms.loss=0.3", "comms.latency=0.5"),
        ('faults=[{vessel="follower1", kind="pause", at=80.0, duration=20.0}]',),
        ('faults=[{vessel="follower2", kind="restart", at=60.0, duration=15.0}]',),
    ],
    ids=["loss-latency", "sigstop", "restart"],
)
def test_faults_over_zenoh_match_memory(tmp_path, overrides):
    started = time.monotonic()
    result = run_zenoh(tmp_path / "zenoh", *overrides)
    assert result["collisions"] == []
    assert all(v["reached_goal"] for v in result["vessels"].values())
    halfway = time.monotonic()
    memory = run_memory(scenario_io.load(TEST_ONE, overrides), tmp_path / "memory")
    walls = (halfway - started, time.monotonic() - halfway)
    zenoh_rows = (tmp_path / "zenoh" / "timeseries.csv").read_text().splitlines()
    memory_rows = (tmp_path / "memory" / "timeseries.csv").read_text().splitlines()
    # a bool, not the lists: pytest's own diff of two 900-line lists ran for 20 min and more
    same = zenoh_rows == memory_rows
    assert same, diverged(tmp_path / "zenoh", zenoh_rows, memory_rows, memory["events"], walls)


def diverged(run: Path, got: list[str], want: list[str], memory_events: list[dict], walls: tuple[float, float]) -> str:
    """Where a Zenoh run's series first left the in-memory one, with what its nodes logged.

    The first line says it all in brief (pytest's short summary, at the end of CI's output,
    shows only that line): the row, both runs' events where they differ, and how long each
    run took on the wall clock (a run far slower than usual points at the machine), and
    what the Zenoh run's nodes logged first."""
    first = next((i for i, (a, b) in enumerate(zip(got, want)) if a != b), min(len(got), len(want)))
    metrics = json.loads((run / "metrics.json").read_text())
    brief = f"timeseries differ from row {first} of {len(want)} (zenoh {len(got)})"
    if metrics["events"] != memory_events:
        brief += f"; events zenoh {metrics['events']} != memory {memory_events}"
    brief += f"; wall s: zenoh {walls[0]:.0f}, memory {walls[1]:.0f}; zenoh rejected {metrics['rejected']}"
    logged = {log.stem: log.read_text().splitlines()[:4] for log in sorted((run / "logs").glob("*.log"))}
    brief += f"; zenoh logs (first lines): { {name: said for name, said in logged.items() if said} }"
    lines = [brief, f"row: {got[first:first + 1]} != {want[first:first + 1]}"]
    lines.append(f"events: {metrics['events']}")
    lines.append(f"wall_time: {metrics['wall_time']}; rejected: {metrics['rejected']}")
    for log in sorted((run / "logs").glob("*.log")):
        lines.append(f"--- {log.name}\n" + "\n".join(log.read_text().splitlines()[-15:]))
    return "\n".join(lines)


def test_restart_starts_a_new_process(tmp_path):
    result = run_zenoh(tmp_path / "z", 'faults=[{vessel="follower2", kind="restart", at=60.0, duration=15.0}]')
    agents = [n for n in result["nodes"] if n["name"].startswith("vessel-agent:follower2")]
    assert len(agents) == 2 and agents[0]["pid"] != agents[1]["pid"]
    assert agents[0]["exit"] == -9


def test_leader_killed_over_zenoh(tmp_path):
    # killed inside the field, where the new leader must plan its route from where it is
    # (issue 10; the in-memory bus runs 50, 100 and 150 s in tests/scenario/test_faults.py)
    result = run_zenoh(tmp_path / "z", 'faults=[{vessel="leader", kind="kill", at=100.0}]')
    assert result["collisions"] == []
    change = [e for e in result["events"] if e["kind"] == "leader_change"]
    assert change[0]["vessel"] == "follower1" and change[0]["t"] - 100.0 <= 3.0
    assert result["vessels"]["follower1"]["reached_goal"] and result["vessels"]["follower2"]["reached_goal"]


def test_a_follower_cut_off_for_30_s_at_4x_realtime_rejoins_and_all_arrive(tmp_path):
    """Issue 13, item 5: SIGSTOP for 30 s of wall clock (120 s simulated) at 4x realtime.

    The agents keep acting on what has arrived (no barrier); the lease drops follower1's
    token, the others see its hull as a radar contact, and when it thaws it rejoins.
    Before the fix: 0/3 goals (follower2 stalled beside the hull, the leader waited for it).
    """
    result = run_zenoh(tmp_path / "z", 'faults=[{vessel="follower1", kind="pause", at=80.0, duration=120.0}]', realtime="4")
    assert result["collisions"] == []
    assert {v: r["reached_goal"] for v, r in result["vessels"].items()} == dict.fromkeys(result["vessels"], True)
    assert [e["vessel"] for e in result["events"] if e["kind"] == "agent_lost"] == ["follower1"]
    assert result["vessels"]["follower1"]["rejoins"] == 1
    # its reports are heard again after the cut: 80 before it, and most of the ticks after
    assert result["comms"]["links"]["follower1->leader"]["delivered"] > 80 + 100

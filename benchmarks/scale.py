"""Run speed by fleet size in lockstep over Zenoh, with where a tick's time goes.

    python benchmarks/scale.py [--topology router] [--only paper-test-1,fleet-10,fleet-30]

Runs `fleet run` on paper-test-1 (3 vessels), fleet-10 and fleet-30 over Zenoh, one OS
process per node, and prints a markdown table: the simulator's loop wall time (first tick
to last) and real-time factor, then per tick (means, ms): the simulator publishing the
tick and every state (`publish`), its wait at the barrier (`barrier`), the rest of its
loop (`world`: admission, record, integration, run directory); and over the agents, per
agent per tick, the decision (`decide`, the T column's sum), the codec (encode, seal,
unseal, decode, validate: `codec`) and handing payloads to Zenoh (`put`); then CPU
seconds per tick of the simulator's loop, of all agents' loops together, and of the whole
command (every process, start-up included; `getrusage` of the reaped children).

Everything is read from the run's metrics.json (`wall_time`, `node_counters`): the nodes
time themselves with a few `perf_counter` calls per message.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FLEET = Path(sys.executable).parent / "fleet"
SCENARIOS = ("paper-test-1", "fleet-10", "fleet-30")


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run(scenario: str, out: Path, topology: str) -> tuple[dict, float, float]:
    """metrics.json of one run, its total wall time and the CPU time of all its processes."""
    cpu, started = children_cpu(), time.monotonic()
    args = [str(FLEET), "run", str(ROOT / "scenarios" / f"{scenario}.toml"), "--bus", "zenoh", "--topology", topology, "--out", str(out)]
    proc = subprocess.run(args, capture_output=True, text=True)
    total = time.monotonic() - started
    if proc.returncode != 0:
        raise SystemExit(f"{scenario} over {topology} failed: {proc.stderr[-500:]}")
    return json.loads((out / "metrics.json").read_text()), total, children_cpu() - cpu


def row(name: str, topology: str, m: dict, total: float, cpu: float) -> str:
    counters = m["node_counters"]
    sim = counters.get("world-sim", {})
    agents = [c for n, c in counters.items() if n.startswith("vessel-agent:")]
    ticks = max(1, int(sim.get("ticks", m["sim_time"] / 0.5 + 1)))
    wall = m["wall_time"]
    per_tick = 1e3 / ticks
    publish, barrier = sim.get("publish_s", 0.0) * per_tick, sim.get("barrier_s", 0.0) * per_tick
    world = 1e3 * wall / ticks - publish - barrier
    n = max(1, len(agents))
    decide = sum(a.get("decide_s", 0.0) for a in agents) / n * per_tick
    codec = sum(a.get("codec_s", 0.0) for a in agents) / n * per_tick
    put = sum(a.get("publish_s", 0.0) for a in agents) / n * per_tick
    agents_cpu = sum(a.get("cpu_s", 0.0) for a in agents) * per_tick
    cells = [
        name,
        str(len(m["vessels"])),
        topology,
        f"{m['sim_time']:.0f}",
        f"{wall:.1f}",
        f"{m['sim_time'] / wall:.1f}x",
        f"{1e3 * wall / ticks:.1f}",
        f"{publish:.1f}",
        f"{barrier:.1f}",
        f"{world:.1f}",
        f"{decide:.2f}",
        f"{codec:.2f}",
        f"{put:.2f}",
        f"{sim.get('cpu_s', 0.0) * per_tick:.1f}",
        f"{agents_cpu:.1f}",
        f"{1e3 * cpu / ticks:.1f}",
    ]
    return "| " + " | ".join(cells) + " |"


HEADER = (
    "| scenario | vessels | topology | sim (s) | loop wall (s) | real time | tick (ms) | sim publish | sim barrier | sim world "
    "| agent decide | agent codec | agent put | sim CPU/tick | agents CPU/tick | all CPU/tick |\n"
    "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--topology", default="router", help="peer, router or routers:N (default router)")
    ap.add_argument("--only", default=",".join(SCENARIOS), help="comma-separated scenarios (default all three)")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only.split(","):
            m, total, cpu = run(name, Path(tmp) / name, args.topology)
            rows.append(row(name, args.topology, m, total, cpu))
            print(rows[-1], file=sys.stderr, flush=True)
    print("Per tick, ms (agent columns: mean per agent; CPU columns: ms of CPU per tick, summed over processes)\n")
    print(HEADER)
    print("\n".join(rows))


if __name__ == "__main__":
    main()

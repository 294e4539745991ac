"""Measure what `fleet.config.limits` defaults are drawn from: memory per node, time per tick vs obstacles.

1. Memory: a short `fleet run` over Zenoh (paper Test one, 3 vessels); the peak resident
   set (VmHWM, else the largest VmRSS sampled) of every node process, by node kind.
2. Time per control tick against the obstacle count M: the obstacle generator's work
   (`Field.at`, encoding the report), the agent's (decoding it, one CAS decision over a
   field of M random circles in Test one's square, radius 10-60 m, from its centre) and
   the field's seeded generation, once per run. One process, this machine's load included.

Run as ``python benchmarks/limits.py``; it prints two markdown tables (docs/spec.md, "Limits").
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KINDS = ("vessel_agent.main", "world_sim.main", "world_sim.obstacle_main")


def _status(pid: int) -> dict[str, int]:
    out = {}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            key, _, rest = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key] = int(rest.split()[0])
    except OSError:
        pass
    return out


def _kind(pid: int) -> str | None:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return None
    return next((k for k in KINDS if f"-m {k}" in cmd), None)


def memory(duration: float) -> dict[str, float]:
    """Peak RSS in MiB of each node kind during a short Test one run over Zenoh."""
    peak: dict[int, tuple[str, int]] = {}
    with tempfile.TemporaryDirectory(prefix="limits-") as out:
        cmd = [sys.executable, "-m", "fleet.tools.cli", "run", str(ROOT / "scenarios/paper-test-1.toml"), "--out", out,
               "--set", f"run.duration={duration}"]
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while proc.poll() is None:
            for entry in os.listdir("/proc"):
                if entry.isdigit() and (kind := _kind(int(entry))):
                    s = _status(int(entry))
                    kb = max(s.get("VmHWM", 0), s.get("VmRSS", 0))
                    if kb > peak.get(int(entry), ("", 0))[1]:
                        peak[int(entry)] = (kind, kb)
            time.sleep(0.2)
    by_kind: dict[str, float] = {}
    for kind, kb in peak.values():
        by_kind[kind] = max(by_kind.get(kind, 0.0), kb / 1024.0)
    return by_kind


def tick(count: int, decisions: int) -> dict[str, float]:
    """Seconds of the per-tick work and of the field's generation with `count` random obstacles."""
    import numpy as np

    from fleet.config import scenario as scenario_io
    from fleet.core.model import initial_state
    from fleet.wire import messages
    from vessel_agent.cas import decide
    from world_sim import obstacles

    sc = scenario_io.load(ROOT / "scenarios/paper-test-1.toml", [f"obstacles.random.count={count}",
                                                                 "obstacles.random.clearance=0"])
    t0 = time.perf_counter()
    field = obstacles.build(sc)
    generate = time.perf_counter() - t0
    leader = sc.vessels[0]
    x0 = initial_state(500.0, 500.0, 0.0)
    x0[3], x0[8] = 8.0, 3000.0
    target = np.array(leader.goal)
    decide(x0, (0.0, 3000.0), target, field.base, [], leader.model, sc.controller, 1.0)  # compile, warm
    t_gen = t_dec = 0.0
    for k in range(decisions):
        t0 = time.perf_counter()
        msg = messages.Obstacles(sender="obstacle-gen", k=k, t=float(k), ids=field.ids, circles=field.at(float(k)))
        payload = messages.encode(msg)
        t1 = time.perf_counter()
        got = messages.decode(payload, messages.Obstacles)
        decide(x0, (0.0, 3000.0), target, np.asarray(got.circles), [], leader.model, sc.controller, 1.0)
        t2 = time.perf_counter()
        t_gen += t1 - t0
        t_dec += t2 - t1
    return {"generate_s": generate, "report_ms": 1e3 * t_gen / decisions, "agent_ms": 1e3 * t_dec / decisions,
            "bytes": len(payload)}


def main(duration: float, counts: list[int], decisions: int) -> int:
    print(f"Load average {os.getloadavg()[0]:.2f}.\n")
    mem = memory(duration)
    print("| node | peak RSS (MiB) |\n|---|---:|")
    for kind, mib in sorted(mem.items()):
        print(f"| {kind} | {mib:.0f} |")
    print("\n| obstacles M | field generation (s) | report build+encode (ms) | decode + decision (ms) | report bytes |")
    print("|---:|---:|---:|---:|---:|")
    for m in counts:
        r = tick(m, decisions)
        print(f"| {m} | {r['generate_s']:.2f} | {r['report_ms']:.2f} | {r['agent_ms']:.2f} | {r['bytes']} |")
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="s of simulated time for the memory run")
    ap.add_argument("--counts", type=int, nargs="+", default=[30, 300, 1000, 3000, 10000, 30000])
    ap.add_argument("--decisions", type=int, default=20)
    args = ap.parse_args()
    sys.exit(main(args.duration, args.counts, args.decisions))

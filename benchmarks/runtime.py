"""Run speed over the two buses: paper Test one in memory and over Zenoh, and 10- and
30-vessel formations over Zenoh (one OS process per node), plus the bus's round trip.

    python benchmarks/runtime.py [--repeat N]

Prints a markdown table: the wall time of the simulation loop (from the first tick to the
last; start-up and shutdown of the processes reported apart), the speed factor (simulated
seconds per wall second), the Zenoh/memory ratio, and the decision time T.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FLEET = Path(sys.executable).parent / "fleet"


def run(scenario: str, bus: str, out: Path, topology: str = "peer") -> tuple[dict, float]:
    started = time.monotonic()
    args = [str(FLEET), "run", str(ROOT / "scenarios" / scenario), "--bus", bus, "--out", str(out)]
    if bus == "zenoh":
        args += ["--topology", topology]
    proc = subprocess.run(args, capture_output=True, text=True)
    total = time.monotonic() - started
    if proc.returncode != 0:
        raise SystemExit(f"{scenario} over {bus} failed: {proc.stderr[-500:]}")
    return json.loads((out / "metrics.json").read_text()), total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3, help="runs of paper Test one per bus (the median is shown)")
    args = ap.parse_args()
    rows = []
    loops: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for bus in ("memory", "zenoh"):
            results = [run("paper-test-1.toml", bus, Path(tmp) / f"t1-{bus}-{i}") for i in range(args.repeat)]
            loop = statistics.median(r["wall_time"] for r, _ in results)
            total = statistics.median(t for _, t in results)
            loops[bus] = loop
            m = results[0][0]
            t_p99 = max(v["T"]["p99"] for v in m["vessels"].values())
            rows.append(("paper-test-1", len(m["vessels"]), bus, m["sim_time"], loop, total, m["sim_time"] / loop, t_p99))
        for scenario in ("fleet-10.toml", "fleet-30.toml"):
            for topology in ("peer", "router"):
                m, total = run(scenario, "zenoh", Path(tmp) / f"{scenario}-{topology}", topology)
                t_p99 = max(v["T"]["p99"] for v in m["vessels"].values())
                rows.append((scenario[:-5], len(m["vessels"]), f"zenoh ({topology})", m["sim_time"], m["wall_time"], total, m["sim_time"] / m["wall_time"], t_p99))
    print("| scenario | vessels | bus | sim time (s) | loop wall (s) | total wall (s) | speed factor | T p99 (ms) |")
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    for name, n, bus, sim, loop, total, factor, tp in rows:
        print(f"| {name} | {n} | {bus} | {sim:.0f} | {loop:.2f} | {total:.2f} | {factor:.0f}x | {1e3 * tp:.2f} |")
    print(f"\nZenoh / memory loop wall time on paper Test one: {loops['zenoh'] / loops['memory']:.2f} (goal <= 1.5)")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bus_latency import round_trip_latency

    lat = round_trip_latency(300)
    print(f"Bus round trip (Report ~600 B, two processes, codec both ways): p50 {lat['p50_us']:.0f} us, p99 {lat['p99_us']:.0f} us")


if __name__ == "__main__":
    main()

"""What a secure run costs: paper Test one (and fleet-30) over plain TCP and over mutual TLS with the ACL.

    python benchmarks/secure.py [--repeat N] [--fleet-30]

Runs each scenario as ``fleet run`` three ways: plain peers (the default topology of a
small fleet), plain clients of a router (the secure run's own topology, without TLS) and
``--secure`` (TLS clients of a router that checks the ACL on every message). Prints a
markdown table of the simulation loop's wall time (metrics.json ``wall_time``, first
tick to last; start-up apart), the median over the repeats, and secure / plain ratios.
Also checks that every variant wrote the same timeseries.csv (goal: ratio <= 1.2).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FLEET = Path(sys.executable).parent / "fleet"
VARIANTS = {"plain peer": ["--topology", "peer"], "plain router": ["--topology", "router"], "secure": ["--secure"]}


def run(scenario: str, extra: list[str], out: Path) -> tuple[float, float, str]:
    """(loop wall time s, total wall time s, sha256 of timeseries.csv) of one run."""
    started = time.monotonic()
    proc = subprocess.run([str(FLEET), "run", str(ROOT / "scenarios" / scenario), "--out", str(out), *extra], capture_output=True, text=True)
    total = time.monotonic() - started
    if proc.returncode != 0:
        raise SystemExit(f"{scenario} {' '.join(extra)} failed: {proc.stderr[-500:]}")
    metrics = json.loads((out / "metrics.json").read_text())
    return float(metrics["wall_time"]), total, hashlib.sha256((out / "timeseries.csv").read_bytes()).hexdigest()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3, help="runs per variant (the median is shown)")
    ap.add_argument("--fleet-30", action="store_true", help="also fleet-30 (about a minute per run on 2 cores)")
    args = ap.parse_args()
    scenarios = ["paper-test-1.toml"] + (["fleet-30.toml"] if args.fleet_30 else [])
    print("| scenario | variant | loop wall s (median) | runs | total wall s (median) | secure / this |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in scenarios:
            loops: dict[str, list[float]] = {}
            totals: dict[str, list[float]] = {}
            hashes: set[str] = set()
            for i in range(args.repeat):
                for name, extra in VARIANTS.items():  # interleaved: a busy moment of the machine hits every variant
                    loop, total, digest = run(scenario, extra, Path(tmp) / f"{scenario}-{name.replace(' ', '-')}-{i}")
                    loops.setdefault(name, []).append(loop)
                    totals.setdefault(name, []).append(total)
                    hashes.add(digest)
            secure = statistics.median(loops["secure"])
            for name in VARIANTS:
                med = statistics.median(loops[name])
                runs = ", ".join(f"{x:.2f}" for x in loops[name])
                print(f"| {scenario} | {name} | {med:.2f} | {runs} | {statistics.median(totals[name]):.1f} | {secure / med:.2f} |")
            print(f"| {scenario} | timeseries.csv | {'identical' if len(hashes) == 1 else 'DIFFERENT'} in every run | | | |")


if __name__ == "__main__":
    main()

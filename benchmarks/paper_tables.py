"""The paper's Tables 2-4 beside ours: run the three paper tests and print both.

    python benchmarks/paper_tables.py [--bus memory|zenoh]

Ours are measured in the run (T is this machine's decision time, numba, one process per
vessel over Zenoh or threads in memory); the paper's are copied from its Tables 2-4
(MATLAB, Core i7 3.6 GHz).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FLEET = Path(sys.executable).parent / "fleet"

# vessel -> index -> (V, n, delta, T, D), from the paper's Tables 2, 3 and 4
PAPER = {
    "paper-test-1": {
        "leader": {"max": (9.5, 3700, 5.0, 0.20, 200.0), "min": (0.0, 0, -5.0, 0.02, 54.9), "mean": (8.4, 3450, 0.1, 0.11, 157.7)},
        "follower1": {"max": (11.1, 4000, 9.0, 0.20, 200.0), "min": (0.0, 0, -15.0, 0.09, 16.4), "mean": (8.7, 3475, 0.4, 0.14, 147.9)},
        "follower2": {"max": (11.1, 4000, 15.0, 0.21, 200.0), "min": (0.0, 0, -5.0, 0.09, 42.8), "mean": (8.7, 3493, 0.4, 0.15, 159.5)},
    },
    "paper-test-2": {
        "leader": {"max": (9.5, 3700, 6.0, 0.21, 200.0), "min": (0.0, 0, -10.0, 0.02, 5.7), "mean": (7.7, 3263, 0.1, 0.11, 150.9)},
        "follower1": {"max": (11.1, 4000, 20.0, 0.22, 200.0), "min": (0.0, 0, -15.0, 0.10, 14.8), "mean": (8.1, 3344, 0.4, 0.15, 147.1)},
        "follower2": {"max": (11.1, 4000, 15.0, 0.21, 200.0), "min": (0.0, 0, -8.0, 0.10, 15.2), "mean": (8.0, 3341, 0.4, 0.15, 153.4)},
    },
    "paper-test-3": {
        "leader": {"max": (9.5, 3700, 20.0, 0.21, 200.0), "min": (0.0, 0, -7.0, 0.02, 19.5), "mean": (8.0, 3344, 1.0, 0.11, 120.3)},
        "follower1": {"max": (11.1, 4000, 10.0, 0.21, 200.0), "min": (0.0, 0, -6.0, 0.09, 4.3), "mean": (9.0, 3564, 1.2, 0.13, 130.9)},
        "follower2": {"max": (11.1, 4000, 12.0, 0.20, 200.0), "min": (0.0, 0, -5.0, 0.09, 19.0), "mean": (8.2, 3371, 1.1, 0.15, 113.5)},
    },
}
PAPER_TIME = {"paper-test-1": 281, "paper-test-2": 308, "paper-test-3": 261}


def table(name: str, m: dict) -> str:
    lines = [
        f"### {name}: ours (paper)",
        "",
        f"Arrival: ours {max(v['time_to_goal'] or float('nan') for v in m['vessels'].values()):.0f} s (paper {PAPER_TIME[name]} s); "
        f"collisions {len(m['collisions'])}; min separation {m['min_separation']:.1f} m; "
        + "; ".join(f"{vid} min clearance {v['min_clearance']:.1f} m" for vid, v in m["vessels"].items()),
        "",
        "| USV | index | V (m/s) | n (r/min) | delta (deg) | T (s) | D (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for vid, v in m["vessels"].items():
        for key, label in (("max", "maximum"), ("min", "minimum"), ("mean", "average")):
            ours = (v["V"][key], v["n_rpm"][key], v["delta_deg"][key], v["T"][key], v["D"][key])
            theirs = PAPER[name].get(vid, {}).get(key)
            cells = []
            for i, (digits, value) in enumerate(zip((1, 0, 1, 4, 1), ours)):
                paper = f" ({theirs[i]})" if theirs else ""
                cells.append(f"{value:.{digits}f}{paper}")
            lines.append(f"| {vid if key == 'max' else ''} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--bus", default="zenoh", choices=("zenoh", "memory"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for name in PAPER:
            out = Path(tmp) / name
            proc = subprocess.run([str(FLEET), "run", str(ROOT / "scenarios" / f"{name}.toml"), "--bus", args.bus, "--out", str(out)], capture_output=True, text=True)
            if proc.returncode != 0:
                raise SystemExit(proc.stderr[-400:])
            print(table(name, json.loads((out / "metrics.json").read_text())))
            print()


if __name__ == "__main__":
    main()

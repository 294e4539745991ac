"""How well the formation holds: one row per run of every shipped scenario and of Test one
over a handful of seeds (issue 10, item 7); with `--untuned`, the scenarios written after the
controller instead (scenarios/untuned/, docs/results.md, "Scenarios written after the
controller").

    python benchmarks/formation.py [--seeds 1,2,3,4,5] [--only NAME ...] [--untuned] [--out DIR]

Memory bus, lockstep: the numbers are the referee's (`metrics.json`, docs/spec.md,
"Metrics"), not this machine's. Columns: goals reached / vessels; collisions; min
clearance, m, over every vessel; E_open, each follower's open-water mean E, m (- when the
run has no open water); in_formation, the least share over followers of open-water ticks
with E <= 10 m; loops, summed over followers; arrival, the last vessel's time_to_goal, s
("no": not every vessel arrived within the run's duration).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from fleet.config import scenario as scenario_io
from fleet.tools.launcher import run_memory

ROOT = Path(__file__).resolve().parent.parent
HEADER = "| run | goals | collisions | clearance | E_open | in_formation | loops | arrival |\n|---|---:|---:|---:|---|---:|---:|---:|"


def row(label: str, m: dict) -> str:
    """One table row from a run's metrics.json."""
    vessels = m["vessels"].values()
    followers = [v for v in vessels if v["role"] == "follower"]
    goals = sum(v["reached_goal"] for v in vessels)
    clearances = [v["min_clearance"] for v in vessels if v["min_clearance"] is not None]
    e_open = " / ".join(f"{v['E_open']['mean']:.1f}" if v["E_open"] else "-" for v in followers)
    shares = [v["in_formation"] for v in followers if v["in_formation"] is not None]
    arrival = f"{m['last_arrival']:.0f}" if m.get("last_arrival") is not None else "no"
    return (
        f"| {label} | {goals}/{len(m['vessels'])} | {len(m['collisions'])} | "
        + (f"{min(clearances):.1f}" if clearances else "-")
        + f" | {e_open or '-'} | "
        + (f"{min(shares):.2f}" if shares else "-")
        + f" | {sum(v['loops'] for v in followers)} | {arrival} |"
    )


def run(name: str, overrides: list[str], out: Path | None = None) -> dict:
    """One run of scenarios/NAME.toml (NAME may be `untuned/...`); its run directory is kept
    under `out` (as NAME with `/` turned to `-`) when given."""
    sc = scenario_io.load(ROOT / "scenarios" / f"{name}.toml", overrides)
    if out is not None:
        return run_memory(sc, out / "-".join([name.replace("/", "-"), *overrides]).replace("=", "_"))
    with tempfile.TemporaryDirectory() as tmp:
        return run_memory(sc, Path(tmp))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="1,2,3,4,5", help="Test one's seeds, comma-separated (default 1..5)")
    ap.add_argument("--only", nargs="*", default=None, metavar="NAME", help="these shipped scenarios only (no seeds)")
    ap.add_argument("--untuned", action="store_true", help="the scenarios of scenarios/untuned/ only (no seeds)")
    ap.add_argument("--out", type=Path, default=None, metavar="DIR", help="keep every run directory under DIR")
    args = ap.parse_args()
    if args.only is not None:
        names = args.only
    elif args.untuned:
        names = [f"untuned/{p.stem}" for p in sorted((ROOT / "scenarios" / "untuned").glob("*.toml"))]
    else:
        names = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    print(HEADER, flush=True)
    for name in names:
        print(row(name, run(name, [], args.out)), flush=True)
    if args.only is None and not args.untuned:
        for seed in (int(s) for s in args.seeds.split(",") if s.strip()):
            print(row(f"paper-test-1, seed {seed}", run("paper-test-1", [f"run.seed={seed}"], args.out)), flush=True)


if __name__ == "__main__":
    main()

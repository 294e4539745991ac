"""The Imazu set (scenarios/imazu/, scripts/make-imazu) with the COLREGs cost off and on:
collisions, near misses and the compliant share per case, as a markdown table.

    python benchmarks/imazu.py [--out DIR] [--weight W] [--arms off,on] [--cases 1,5,22]
                               [--table-only] [--judge evaluation.KEY=VALUE ...]

Each case runs over the memory bus in lockstep (the referee's numbers, not this machine's),
one after another; run directories are kept under DIR/<arm>/imazu-NN (default
runs/imazu-bench) and a case whose directory already holds a completed run is not run
again, so an interrupted benchmark resumes. The arm "on" sets
``controller.weights.colregs=W`` (default 1.0); a build without that cost term says so and
skips the arm. The encounter columns are computed afresh from each run's timeseries.csv and
scenario (fleet/core/encounters.py), so a change to the evaluation needs no new runs, and
``--judge evaluation.action_range=300`` re-judges the same runs with another threshold.

Columns per arm: collisions, the simulator's count (`metrics.json` `collisions`); near, the
near misses of `colregs` (pairs with clearance under [evaluation] near_miss); compliant,
compliant / judged pairs (a vessel against a target ship it met in a COLREGs situation) and
the share. The last row sums collisions and near misses, counts the cases with none, and
gives the compliant share over every judged pair.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from fleet.config import scenario as scenario_io
from fleet.core import encounters
from fleet.tools.launcher import run_memory
from world_sim import rundir

ROOT = Path(__file__).resolve().parent.parent
CASES = ROOT / "scenarios" / "imazu"
ARMS = ("off", "on")


def arm_overrides(arm: str, weight: float) -> list[str]:
    return [f"controller.weights.colregs={weight}"] if arm == "on" else []


def run_case(path: Path, out: Path, overrides: list[str]) -> None:
    """Run one case into `out` unless a completed run is there already."""
    metrics = out / "metrics.json"
    if metrics.is_file() and json.loads(metrics.read_text()).get("completed"):
        return
    started = time.monotonic()
    run_memory(scenario_io.load(path, overrides), out)
    print(f"  {out.parent.name}/{out.name}: {time.monotonic() - started:.0f} s wall", file=sys.stderr, flush=True)


def evaluate(out: Path, judge: list[str]) -> dict:
    """A finished run's collisions (the simulator's) and encounter counts, evaluated afresh
    (with the ``evaluation.*`` overrides `judge`)."""
    scenario = scenario_io.loads((out / "scenario.toml").read_text(), source=str(out / "scenario.toml"), overrides=judge)
    world, _ = rundir.recover(out, scenario)
    _, counts = encounters.evaluate(scenario, world.rows)
    metrics = json.loads((out / "metrics.json").read_text())
    return counts | {"sim_collisions": len(metrics["collisions"]), "targets": len(scenario.dynamic)}


def cells(c: dict | None) -> str:
    if c is None:
        return "- | - | -"
    share = f"{c['compliant'] / c['judged']:.2f}" if c["judged"] else "-"
    return f"{c['sim_collisions']} | {c['near_misses']} | {c['compliant']}/{c['judged']} ({share})"


def totals(results: list[dict]) -> str:
    if not results:
        return "- | - | -"
    coll = sum(r["sim_collisions"] for r in results)
    near = sum(r["near_misses"] for r in results)
    free = sum(r["sim_collisions"] == 0 for r in results)
    judged = sum(r["judged"] for r in results)
    ok = sum(r["compliant"] for r in results)
    share = f"{ok / judged:.2f}" if judged else "-"
    return f"{coll} ({free}/{len(results)} cases none) | {near} | {ok}/{judged} ({share})"


def table(rows: dict[int, dict[str, dict | None]], arms: list[str], weight: float, judge: list[str]) -> str:
    note = "; judged with " + ", ".join(judge) if judge else ""
    head = "| case | targets | " + " | ".join(f"collisions ({a}) | near ({a}) | compliant ({a})" for a in arms) + " |"
    rule = "|---:|---:|" + "---:|---:|---:|" * len(arms)
    lines = [f"COLREGs cost: off = weight 0; on = controller.weights.colregs={weight:g}{note}", "", head, rule]
    for n, by_arm in sorted(rows.items()):
        targets = next((c["targets"] for c in by_arm.values() if c is not None), "-")
        lines.append(f"| {n} | {targets} | " + " | ".join(cells(by_arm.get(a)) for a in arms) + " |")
    lines.append("| all | | " + " | ".join(totals([r[a] for r in rows.values() if r.get(a) is not None]) for a in arms) + " |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--out", type=Path, default=ROOT / "runs" / "imazu-bench", help="where the run directories go (default runs/imazu-bench)"
    )
    ap.add_argument("--weight", type=float, default=1.0, help="controller.weights.colregs in the arm 'on' (default 1.0)")
    ap.add_argument("--arms", default="off,on", help="off, on or both (default off,on)")
    ap.add_argument("--cases", default="", help="case numbers, comma-separated (default all 22)")
    ap.add_argument("--table-only", action="store_true", help="run nothing; tabulate the runs already in --out")
    ap.add_argument(
        "--judge",
        action="append",
        default=[],
        metavar="evaluation.KEY=VALUE",
        help="evaluate with another [evaluation] value (runs unchanged)",
    )
    args = ap.parse_args()
    if any(not j.startswith("evaluation.") for j in args.judge):
        ap.error("--judge: only evaluation.* keys (the runs themselves do not change)")
    arms = [a for a in args.arms.split(",") if a]
    if not arms or set(arms) - set(ARMS):
        ap.error(f"--arms: a comma-separated choice of {', '.join(ARMS)}")
    paths = sorted(CASES.glob("imazu-*.toml"))
    if args.cases:
        wanted = {int(c) for c in args.cases.split(",")}
        paths = [p for p in paths if int(p.stem.split("-")[1]) in wanted]
    rows: dict[int, dict[str, dict | None]] = {int(p.stem.split("-")[1]): {} for p in paths}
    for arm in arms:
        try:
            scenario_io.load(paths[0], arm_overrides(arm, args.weight))
        except scenario_io.ScenarioError as exc:
            print(f"arm {arm}: skipped, this build cannot run it ({exc})", file=sys.stderr)
            arms = [a for a in arms if a != arm]
            continue
        for p in paths:
            out = args.out / arm / p.stem
            if not args.table_only:
                run_case(p, out, arm_overrides(arm, args.weight))
            done = (out / "metrics.json").is_file()
            rows[int(p.stem.split("-")[1])][arm] = evaluate(out, args.judge) if done else None
    print(table(rows, arms, args.weight, args.judge))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

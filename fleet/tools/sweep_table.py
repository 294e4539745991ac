"""The table of `fleet sweep`: a sweep.csv row per cell, and the rows grouped per (loss, latency).

Success = no collision and every vessel reached its goal.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fleet.tools.sweep_grid import Cell

COLUMNS = (
    "loss", "latency", "seed", "collisions", "goals_reached", "vessels", "all_reached", "success",
    "min_separation", "min_clearance", "mean_formation_error", "e_open_mean",
    "messages_dropped", "messages_sent", "sim_time", "wall_time", "error",
)


def row_of(cell: Cell, metrics_file: Path, error: str | None = None) -> dict[str, Any]:
    """One sweep.csv row from a cell's metrics.json; only the axes and `error` when it failed."""
    row: dict[str, Any] = dict.fromkeys(COLUMNS, "")
    row.update(loss=cell.loss, latency=cell.latency, seed=cell.seed)
    if error is not None or not metrics_file.exists():
        row["error"] = error or "no metrics.json"
        return row
    m = json.loads(metrics_file.read_text())
    vessels = m["vessels"]
    followers = [v for v in vessels.values() if v.get("role") == "follower"]
    reached = sum(bool(v["reached_goal"]) for v in vessels.values())
    clearances = [v["min_clearance"] for v in vessels.values() if v.get("min_clearance") is not None]
    e_means = [v["E"]["mean"] for v in followers if v.get("E")]
    e_open = [v["E_open"]["mean"] for v in followers if v.get("E_open")]
    all_reached = reached == len(vessels)
    row.update(
        collisions=len(m["collisions"]),
        goals_reached=reached,
        vessels=len(vessels),
        all_reached=int(all_reached),
        success=int(all_reached and not m["collisions"]),
        min_separation=_opt(m.get("min_separation")),
        min_clearance=_opt(min(clearances) if clearances else None),
        mean_formation_error=_opt(sum(e_means) / len(e_means) if e_means else None),
        e_open_mean=_opt(sum(e_open) / len(e_open) if e_open else None),
        messages_dropped=int(m["comms"]["dropped"]),
        messages_sent=int(m["comms"]["sent"]),
        sim_time=m["sim_time"],
        wall_time=m["wall_time"],
    )
    return row


def _opt(x: float | None) -> float | str:
    return "" if x is None else round(float(x), 4)


def write_csv(path: Path, rows: list[dict[str, Any]]) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return path


def read_csv(path: Path) -> list[dict[str, Any]]:
    """sweep.csv back as rows of numbers ('' stays '' for empty cells)."""
    ints = {"seed", "collisions", "goals_reached", "vessels", "all_reached", "success", "messages_dropped", "messages_sent"}
    rows = []
    with open(path, newline="") as f:
        for raw in csv.DictReader(f):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                row[k] = v if k == "error" or v == "" else (int(v) if k in ints else float(v))
            rows.append(row)
    return rows


@dataclass(frozen=True)
class Point:
    """The runs of one (loss, latency): counts, and per-metric mean / min / max over seeds."""

    loss: float
    latency: float
    runs: int
    failed: int
    successes: int
    collisions: int
    stats: dict[str, tuple[float, float, float] | None]  # column -> (mean, min, max)

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs if self.runs else math.nan


def aggregate(rows: list[dict[str, Any]]) -> list[Point]:
    """Rows grouped by (loss, latency) in first-seen order; failed cells only counted."""
    groups: dict[tuple[float, float], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((float(r["loss"]), float(r["latency"])), []).append(r)
    points = []
    for (loss, latency), rs in groups.items():
        ok = [r for r in rs if not r["error"]]
        stats: dict[str, tuple[float, float, float] | None] = {}
        for col in ("min_separation", "min_clearance", "mean_formation_error", "e_open_mean", "messages_dropped", "messages_sent", "sim_time"):
            vals = [float(r[col]) for r in ok if r[col] != ""]
            stats[col] = (sum(vals) / len(vals), min(vals), max(vals)) if vals else None
        points.append(Point(loss, latency, len(ok), len(rs) - len(ok), sum(int(r["success"]) for r in ok), sum(int(r["collisions"]) for r in ok), stats))
    return points


def summary(rows: list[dict[str, Any]]) -> str:
    """A plain-text table: one line per (loss, latency), over its seeds."""

    def cell(p: Point, col: str, digits: int = 1) -> str:
        s = p.stats[col]
        return "-" if s is None else f"{s[0]:.{digits}f} [{s[1]:.{digits}f}, {s[2]:.{digits}f}]"

    head = f"{'loss':>5} {'latency':>8} {'success':>8} {'coll.':>5} {'min separation m':>22} {'formation error E m':>24} {'open-water E m':>24} {'dropped':>8}"
    lines = [head, "-" * len(head)]
    for p in aggregate(rows):
        dropped = p.stats["messages_dropped"]
        sent = p.stats["messages_sent"]
        share = f"{100 * dropped[0] / sent[0]:.0f} %" if dropped and sent and sent[0] else "-"
        ok = f"{p.successes}/{p.runs}" + (f" +{p.failed} failed" if p.failed else "")
        lines.append(
            f"{p.loss:>5g} {p.latency:>7g}s {ok:>8} {p.collisions:>5} {cell(p, 'min_separation'):>22} "
            f"{cell(p, 'mean_formation_error'):>24} {cell(p, 'e_open_mean'):>24} {share:>8}"
        )
    lines.append("values: mean [min, max] over the seeds of a row")
    return "\n".join(lines)

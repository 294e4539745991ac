"""The encounters of a run for `fleet report`: a map of every pair's CPA and rank, and a table.

The pairs come from metrics.json ``encounters`` (fleet/core/encounters.py); a run directory
written before that key existed gets them computed afresh from its timeseries.csv.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fleet.core import encounters
from fleet.tools.figures import _plt, _rgb
from fleet.viewer.styles import DYNAMIC_OBSTACLE_COLOR, STATIC_OBSTACLE_COLOR, vessel_colors
from world_sim import obstacles as obstacle_field
from world_sim import rundir

if TYPE_CHECKING:
    from fleet.tools.report import Run

# rank -> marker colour and shape on the map
RANK_STYLE = {
    encounters.COLLISION: ("#d62728", "X", 11),
    encounters.NEAR_MISS: ("#ff7f0e", "D", 8),
    encounters.ENCOUNTER: ("#2ca02c", "o", 7),
    encounters.CLEAR: ("0.55", "o", 5),
}


def pairs_of(run: Run) -> tuple[list[dict], dict]:
    """The run's encounter records and counts: metrics.json's, or evaluated from the series."""
    m = run.metrics or {}
    if "encounters" in m and "colregs" in m:
        return m["encounters"], m["colregs"]
    world, _ = rundir.recover(run.directory, run.scenario)
    return encounters.evaluate(run.scenario, world.rows)


def _extent(run: Run, records: list[dict], pad: float = 150.0) -> tuple[tuple[float, float], tuple[float, float]]:
    """The map's window: every track and CPA point with `pad` around them, within the scenario's area."""
    xs = [run.series[v.id]["x"] for v in run.scenario.vessels] + [np.array([r["cpa"]["other_xy"][0] for r in records])]
    ys = [run.series[v.id]["y"] for v in run.scenario.vessels] + [np.array([r["cpa"]["other_xy"][1] for r in records])]
    x, y = np.concatenate(xs), np.concatenate(ys)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    (ax0, ax1), (ay0, ay1) = run.scenario.area
    if not len(x):
        return (ax0, ax1), (ay0, ay1)
    return (max(ax0, x.min() - pad), min(ax1, x.max() + pad)), (max(ay0, y.min() - pad), min(ay1, y.max() + pad))


def encounter_figure(run: Run, path: Path) -> Path:
    """The whole run on the map: every track, each target ship's line, and at each pair's CPA
    a segment between the two positions, marked by rank (a cross where own did not comply)."""
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    sc = run.scenario
    records, counts = pairs_of(run)
    colors = {k: _rgb(c) for k, c in vessel_colors(sc).items()}
    field_ = obstacle_field.build(sc)
    end = max(float(run.series[v.id]["t"][-1]) for v in sc.vessels if len(run.series[v.id]["t"]))
    fig, ax = plt.subplots(figsize=(9, 10), layout="constrained")
    for i, (cx, cy, r, vx, vy) in enumerate(field_.base):
        if np.hypot(vx, vy) > 0:
            ax.plot([cx, cx + vx * end], [cy, cy + vy * end], ls=":", color=_rgb(DYNAMIC_OBSTACLE_COLOR), lw=1.2, zorder=2)
            ax.annotate(field_.ids[i], (cx, cy), xytext=(4, 4), textcoords="offset points", fontsize=8.5)
        else:
            ax.add_patch(Circle((cx, cy), r, facecolor=_rgb(STATIC_OBSTACLE_COLOR), edgecolor="none", alpha=0.75, zorder=2))
    for v in sc.vessels:
        s = run.series[v.id]
        ax.plot(s["x"], s["y"], color=colors[v.id], lw=1.3, zorder=4, label=v.id)
    for r in records:
        color, marker, size = RANK_STYLE[r["rank"]]
        (ox, oy), (tx, ty) = r["cpa"]["own_xy"], r["cpa"]["other_xy"]
        ax.plot([ox, tx], [oy, ty], color=color, lw=1.0, zorder=5)
        ax.plot(ox, oy, marker=marker, ms=size, color=color, mec="black", mew=0.5, zorder=6)
        if r["compliant"] is False:
            ax.plot(ox, oy, marker="x", ms=size + 5, color="black", mew=1.4, zorder=7)
        if r["rank"] != encounters.CLEAR:
            ax.annotate(
                f"{r['other']} {r['cpa']['clearance']:.0f} m", (ox, oy), xytext=(5, -10), textcoords="offset points", fontsize=7.5
            )
    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Line2D([], [], ls="none", marker=m, ms=s, color=c, mec="black", mew=0.5, label=f"CPA: {k}")
        for k, (c, m, s) in RANK_STYLE.items()
    ]
    handles.append(Line2D([], [], ls="none", marker="x", ms=10, color="black", mew=1.4, label="not compliant (rules 13-17)"))
    handles.append(Line2D([], [], ls=":", color=_rgb(DYNAMIC_OBSTACLE_COLOR), label="target ship's line"))
    ax.legend(handles=handles, loc="best", fontsize=8.5, framealpha=0.85)
    (x0, x1), (y0, y1) = _extent(run, records)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"{sc.run.name}: encounters {counts['encounters']}, compliant {counts['compliant']}/{counts['judged']}, "
        f"near misses {counts['near_misses']}, collisions {counts['collisions']}"
    )
    fig.savefig(path)
    plt.close(fig)
    return path


def table(run: Run) -> list[str]:
    """report.md's encounter table: one row per pair, and the counts."""
    records, counts = pairs_of(run)
    ev = run.scenario.evaluation
    lines = [
        f"Counts: {json.dumps(counts)}. Ranks by edge clearance at CPA: collision < {ev.collision:g} m, "
        f"near miss < {ev.near_miss:g} m, encounter < {ev.encounter:g} m (`[evaluation]`); the situation is own's at first "
        f"detection (within {run.scenario.controller.detection_range:g} m); compliance with rules 13-17 is judged against "
        "target ships only.",
        "",
    ]
    if not records:
        return [*lines, "No pair came within detection range or the encounter clearance."]
    lines += [
        "| own | other | detected (s) | situation | CPA t (s) | CPA (m) | clearance (m) | rank | compliant | why |",
        "|---|---|---:|---|---:|---:|---:|---|---|---|",
    ]
    for r in records:
        verdict = {True: "yes", False: "**no**", None: "-"}[r["compliant"]]
        detected = "-" if r["detected"] is None else f"{r['detected']:.0f}"
        c = r["cpa"]
        lines.append(
            f"| `{r['own']}` | `{r['other']}` | {detected} | {r['situation']} | {c['t']:.1f} | {c['distance']:.1f} | {c['clearance']:.1f} "
            f"| {r['rank']} | {verdict} | {r['why'] or ''} |"
        )
    return lines


def section(run: Run, figures: Path) -> list[str]:
    """The report's "Encounters" section with its figure."""
    fig = encounter_figure(run, figures / "encounters.png")
    caption = (
        "*Encounters: tracks of the whole run, each target ship's straight line dotted, and for each pair a segment "
        "joining the two positions at their closest point of approach, marked at own's end by rank; a black cross "
        "where own's manoeuvre did not comply with rules 13-17.*"
    )
    return ["## Encounters", "", *table(run), "", f"![Encounters](figures/{fig.name})", "", caption, ""]

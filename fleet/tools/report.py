"""`fleet report DIR`: report.md and figures/*.png from a finished run directory.

The tables follow the paper's Table 2 (max / min / average of V, n, delta, T, D per vessel,
and E for followers) with the run's outcome; the figures follow its Figures 6-12: motion
sequence snapshots of the map, and the time series of V, psi, n, delta, T, D and E.

Everything comes from the run directory: scenario.toml (the field is rebuilt from it with
`world_sim.obstacles.build`, so moving obstacles are drawn where they were), timeseries.csv,
timing.csv, metrics.json, and, if present, recording.rrd for the predicted trajectories
(timeseries.csv holds no plans). The figures are drawn by `fleet.tools.figures`.
"""

from __future__ import annotations

import csv
import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fleet.config import scenario as scenario_io
from fleet.core import metrics
from fleet.core.params import Scenario
from fleet.tools.encounter_figure import section as encounter_section
from fleet.tools.figures import PANELS as PANELS  # re-exported: the number of motion snapshots
from fleet.tools.figures import formation_figure, motion_figure, series_figures, snapshot_times
from world_sim import obstacles as obstacle_field

log = logging.getLogger(__name__)


class ReportError(ValueError):
    """A run directory that cannot be reported on (what is missing is in the message)."""


@dataclass
class Run:
    """What a run directory holds, as arrays."""

    directory: Path
    scenario: Scenario
    series: dict[str, dict[str, np.ndarray]]  # vessel -> column -> (K,)
    timing: dict[str, tuple[np.ndarray, np.ndarray]]  # vessel -> (t, T)
    metrics: dict[str, Any] | None
    plans: dict[str, list[tuple[float, np.ndarray]]] = field(default_factory=dict)
    plans_note: str = ""


def load_run(run_dir: Path) -> Run:
    """Read a run directory; `ReportError` names what is missing or unreadable."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ReportError(f"{run_dir}: not a run directory")
    for name in ("scenario.toml", "timeseries.csv"):
        if not (run_dir / name).is_file():
            raise ReportError(f"{run_dir}: no {name} (is this a finished run's directory?)")
    try:
        sc = scenario_io.load(run_dir / "scenario.toml")
    except scenario_io.ScenarioError as exc:
        raise ReportError(str(exc)) from None
    series = read_series(run_dir / "timeseries.csv")
    if not series:
        raise ReportError(f"{run_dir / 'timeseries.csv'}: no rows")
    timing: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if (run_dir / "timing.csv").is_file():
        rows: dict[str, list[tuple[float, float]]] = {}
        with open(run_dir / "timing.csv", newline="") as f:
            for row in csv.DictReader(f):
                rows.setdefault(row["vessel"], []).append((float(row["t"]), float(row["T"])))
        timing = {v: (np.array([r[0] for r in rs]), np.array([r[1] for r in rs])) for v, rs in rows.items()}
    result = None
    if (run_dir / "metrics.json").is_file():
        result = json.loads((run_dir / "metrics.json").read_text())
    run = Run(run_dir, sc, series, timing, result)
    rrd = run_dir / "recording.rrd"
    if rrd.is_file():
        try:
            from fleet.viewer import recording

            run.plans = recording.read_plans(rrd)
            run.plans_note = "predicted trajectories (green) from recording.rrd"
        except Exception as exc:  # no rerun here, or an unreadable file: draw without plans
            run.plans_note = f"no predicted trajectories: recording.rrd could not be read ({type(exc).__name__})"
    else:
        run.plans_note = "no predicted trajectories: the run has no recording.rrd (run it with --viewer rrd to get them)"
    return run


def read_series(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """timeseries.csv as vessel -> column -> array (empty cells are NaN)."""
    cols: dict[str, dict[str, list[float]]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            per = cols.setdefault(row["vessel"], {})
            for name in metrics.COLUMNS:
                if name == "vessel":
                    continue
                cell = row.get(name, "")
                per.setdefault(name, []).append(float(cell) if cell not in ("", None) else math.nan)
    return {v: {k: np.asarray(vals, dtype=float) for k, vals in per.items()} for v, per in cols.items()}


# --- tables ------------------------------------------------------------------------------


def _fmt(value: float | None, digits: int) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.{digits}f}"


def indices(run: Run) -> dict[str, dict[str, dict[str, float] | None]]:
    """Table 2's max / min / mean per vessel: V, n, delta, T, D, and E for followers."""
    out: dict[str, dict[str, dict[str, float] | None]] = {}
    for v in run.scenario.vessels:
        s = run.series.get(v.id)
        if s is None:
            continue
        t_vals = run.timing.get(v.id, (np.zeros(0), np.zeros(0)))[1]
        out[v.id] = {
            "V": metrics.spread(s["V"]),
            "n_rpm": metrics.spread(s["n_rpm"], 1),
            "delta_deg": metrics.spread(s["delta_deg"], 3),
            "T": metrics.spread(t_vals, 6),
            "D": metrics.spread(s["D"]),
            "E": metrics.spread(s["E"]) if v.role == "follower" else None,
        }
    return out


def table2(run: Run) -> list[str]:
    """The indices as a Markdown table in the paper's layout."""
    lines = [
        "| USV | Index | V (m/s) | n (r/min) | δ (°) | T (s) | D (m) | E (m) |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    columns = (("V", 1), ("n_rpm", 0), ("delta_deg", 1), ("T", 4), ("D", 1), ("E", 1))
    for vid, idx in indices(run).items():
        for key, label in (("max", "maximum"), ("min", "minimum"), ("mean", "average")):
            cells = [_fmt(idx[c][key], d) if idx[c] else "-" for c, d in columns]  # type: ignore[index]
            lines.append(f"| {vid if key == 'max' else ''} | {label} | " + " | ".join(cells) + " |")
    return lines


def outcome(run: Run) -> list[str]:
    """The run's outcome from metrics.json: collisions, goals, separation, clearance, E_open."""
    m = run.metrics
    if m is None:
        return ["metrics.json is missing: the outcome is unknown (the tables below come from timeseries.csv)."]
    lines = [
        f"- **Completed**: {'yes' if m.get('completed') else 'no'}, at t = {m.get('sim_time', math.nan):.0f} s of simulation "
        f"({m.get('wall_time', math.nan):.1f} s wall; bus {m.get('bus', '?')}, clock {m.get('clock', '?')}).",
    ]
    collisions = m.get("collisions", [])
    if collisions:
        lines.append(
            f"- **Collisions**: {len(collisions)}: "
            + "; ".join(f"{c['vessel']} with {c['with']} at {c['t']:.1f} s" for c in collisions)
            + "."
        )
    else:
        lines.append("- **Collisions**: none.")
    vessels = m.get("vessels", {})
    goals = []
    for vid, v in vessels.items():
        goals.append(f"{vid} at {v['time_to_goal']:.0f} s" if v.get("reached_goal") else f"{vid} **not reached**")
    reached = sum(1 for v in vessels.values() if v.get("reached_goal"))
    lines.append(f"- **Goals**: {reached} of {len(vessels)}: " + ", ".join(goals) + ".")
    sep = m.get("min_separation")
    lines.append(f"- **Minimum separation** between two vessels' centres: {_fmt(sep, 1)} m.")
    clear = [f"{vid} {_fmt(v.get('min_clearance'), 1)} m" for vid, v in vessels.items()]
    lines.append("- **Minimum clearance** (centre to an obstacle's edge, every physics step): " + ", ".join(clear) + ".")
    e_open = []
    for vid, v in vessels.items():
        if v.get("role") != "follower":
            continue
        eo = v.get("E_open")
        if eo:
            e_open.append(
                f"{vid} mean {eo['mean']:.1f} m (min {eo['min']:.1f}, max {eo['max']:.1f}, over {eo.get('ticks', '?')} ticks)"
            )
        else:
            e_open.append(f"{vid}: no open-water stretch")
    if e_open:
        lines.append(
            "- **Formation error in open water** (E_open: no obstacle within d_r for 30 s, no formation change, leader > 150 m from its goal): "
            + "; ".join(e_open)
            + "."
        )
    t_note = []
    for vid, v in vessels.items():
        tt = v.get("T")
        if tt and "p99" in tt:
            t_note.append(f"{vid} p99 {tt['p99'] * 1000:.1f} ms")
    if t_note:
        lines.append(
            "- **Decision time**: "
            + ", ".join(t_note)
            + ". The maximum of T is usually the first decision, which includes compiling the kernels."
        )
    return lines


def formation(run: Run, figures: Path) -> list[str]:
    """The formation measures (metrics.json: in_formation, loops, stuck) as a section, with
    figures/formation.png; nothing without metrics or followers."""
    vessels = (run.metrics or {}).get("vessels", {})
    path = formation_figure(run, figures / "formation.png")
    if path is None:
        return []
    lines = ["## Formation", "", "| vessel | E_open mean (m) | in formation | loops | stuck (s from-to) |", "|---|---:|---:|---:|---|"]
    for vid, v in vessels.items():
        eo, share = v.get("E_open"), v.get("in_formation")
        spans = ", ".join(f"{s['from']:.0f}-{s['to']:.0f}" for s in v.get("stuck", [])) or "-"
        lines.append(f"| **{vid}** | {_fmt(eo['mean'] if eo else None, 1)} | {_fmt(share, 2)} | {v.get('loops', 0)} | {spans} |")
    lines += [
        "",
        "In formation: the share of open-water ticks with E <= 10 m; loops: full one-way circles of the heading; "
        "stuck: stretches of 20 s or more below 1 m/s short of the end area (docs/spec.md, \"Metrics\").",
        "",
        f"![Formation measures](figures/{path.name})",
        "",
    ]
    return lines


def events(run: Run) -> list[str]:
    """The run's events as a Markdown table."""
    evs = (run.metrics or {}).get("events", [])
    if not evs:
        return ["No events recorded."]
    lines = ["| t (s) | event | details |", "|---:|---|---|"]
    for e in evs:
        details = ", ".join(f"{k} {v}" for k, v in e.items() if k not in ("t", "kind"))
        lines.append(f"| {e['t']:.1f} | {e['kind']} | {details} |")
    return lines


def comms(run: Run) -> list[str]:
    """The comms counters of metrics.json."""
    c = (run.metrics or {}).get("comms")
    if not c:
        return []
    return ["| " + " | ".join(c) + " |", "|" + "---:|" * len(c), "| " + " | ".join(str(v) for v in c.values()) + " |"]


def summary_text(run: Run) -> str:
    """A few lines of outcome for the spare panel of evaluation.png."""
    m = run.metrics
    if m is None:
        return "metrics.json missing: outcome unknown"
    vessels = m.get("vessels", {})
    lines = [
        f"run: {m.get('scenario')}, seed {m.get('seed')}, {m.get('sim_time', 0):.0f} s",
        f"collisions: {len(m.get('collisions', [])) or 'none'}",
        f"goals: {sum(1 for v in vessels.values() if v.get('reached_goal'))}/{len(vessels)}",
        f"min separation: {_fmt(m.get('min_separation'), 1)} m",
    ]
    for vid, v in vessels.items():
        line = f"{vid}: min clearance {_fmt(v.get('min_clearance'), 1)} m"
        if v.get("E_open"):
            line += f", E_open mean {v['E_open']['mean']:.1f} m"
        lines.append(line)
    return "\n".join(lines)


# --- the report --------------------------------------------------------------------------


def report(run_dir: Path) -> Path:
    """Write report.md and figures/*.png for a finished run; return report.md's path."""
    run = load_run(Path(run_dir))
    figures = run.directory / "figures"
    figures.mkdir(exist_ok=True)
    times = snapshot_times(run)
    motion = motion_figure(run, figures / "motion.png", times)
    series = series_figures(run, figures, summary_text(run))
    sc, m = run.scenario, run.metrics or {}
    lines = [
        f"# Run report: {sc.run.name}",
        "",
        f"Scenario `{sc.run.name}` (seed {sc.run.seed}), {len(sc.vessels)} vessels, "
        f"{sum(1 for _ in obstacle_field.build(sc).ids)} obstacles ({len(sc.dynamic)} moving); "
        f"d_a = {sc.controller.detection_range:.0f} m, d_r = {sc.controller.safety_range:.0f} m, t_p = {sc.controller.horizon:g} s, "
        f"Δt_c = {sc.run.control_interval:g} s.",
        "",
        "## Outcome",
        "",
        *outcome(run),
        "",
        "## Evaluation indices",
        "",
        "As the paper's Table 2, over every control tick of the run; E (the distance between a follower and "
        "its desired slot) for followers only. T is the decision's computing time (timing.csv).",
        "",
        *table2(run),
        "",
        *formation(run, figures),
        "## Events",
        "",
        *events(run),
        "",
    ]
    lines += encounter_section(run, figures)
    if comms(run):
        lines += ["## Comms", "", *comms(run), ""]
    caption_times = ", ".join(f"({'abcdefghijklmnop'[i]}) {t:.0f} s" for i, t in enumerate(times))
    lines += [
        "## Figures",
        "",
        f"![Motion sequence](figures/{motion.name})",
        "",
        f"*Motion sequence of {sc.run.name}: {caption_times}. Tracks so far in the vessels' colours "
        f"(leader blue, follower 1 red, follower 2 magenta), triangles at the vessels' positions pointing along "
        f"their headings, '+' at the starts, dashed circles the end areas (the leader's goal; the followers' slots "
        f"when the leader arrived), static obstacles grey, moving obstacles cyan where they were at that time. "
        f"{run.plans_note[0].upper() + run.plans_note[1:]}.*",
        "",
        f"![Evaluation results](figures/{series[0].name})",
        "",
        "*Evaluation results: (a) speed V, (b) heading ψ (from +x, counter-clockwise), (c) thruster speed n, "
        "(d) propulsion angle δ, (e) computing time T (log scale; the first decision includes compiling the kernels), "
        "(f) distance D to the nearest obstacle within d_r, (g) formation keeping error E, with the open-water ticks "
        "that E_open averages shaded grey. Formation changes, if any, are shaded orange.*",
        "",
        "One figure per series: " + ", ".join(f"[{p.stem}](figures/{p.name})" for p in series[1:]) + ".",
        "",
    ]
    if m.get("nodes"):
        lines += ["Nodes: " + ", ".join(f"{n['name']} (pid {n.get('pid')}, {n.get('host')})" for n in m["nodes"]) + ".", ""]
    out = run.directory / "report.md"
    out.write_text("\n".join(lines))
    return out

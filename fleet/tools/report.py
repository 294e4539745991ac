"""`fleet report DIR`: report.md and figures/*.png from a finished run directory.

The tables follow the paper's Table 2 (max / min / average of V, n, delta, T, D per vessel,
and E for followers) with the run's outcome; the figures follow its Figures 6-12: motion
sequence snapshots of the map, and the time series of V, psi, n, delta, T, D and E.

Everything comes from the run directory: scenario.toml (the field is rebuilt from it with
`world_sim.obstacles.build`, so moving obstacles are drawn where they were), timeseries.csv,
timing.csv, metrics.json, and, if present, recording.rrd for the predicted trajectories
(timeseries.csv holds no plans). Matplotlib runs headless (Agg).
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
from fleet.core import formation, metrics
from fleet.core.params import Scenario
from fleet.viewer.viz import DYNAMIC_OBSTACLE_COLOR, PLAN_COLOR, STATIC_OBSTACLE_COLOR, vessel_colors
from world_sim import obstacles as obstacle_field

log = logging.getLogger(__name__)

PANELS = 6  # motion-sequence snapshots, as in the paper's Figures 6 and 8
SERIES_FIGURES = (  # file stem, csv column or "T", y label, title
    ("V", "V", "V (m/s)", "Speed V"),
    ("psi", "psi_deg", "ψ (deg, unwrapped)", "Heading ψ"),
    ("n", "n_rpm", "n (r/min)", "Thruster speed n"),
    ("delta", "delta_deg", "δ (deg)", "Propulsion angle δ"),
    ("T", "T", "T (s, log scale)", "Computation time T"),
    ("D", "D", "D (m)", "Distance D to obstacles within d_r"),
    ("E", "E", "E (m)", "Formation keeping error E"),
)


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


def _rgb(color: tuple[int, ...]) -> tuple[float, ...]:
    return tuple(c / 255.0 for c in color)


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
            from fleet.viewer import viz

            run.plans = viz.read_plans(rrd)
            run.plans_note = "predicted trajectories (green) from recording.rrd"
        except Exception as exc:  # no rerun here, or an unreadable file: draw without plans
            run.plans_note = f"no predicted trajectories: recording.rrd could not be read ({type(exc).__name__})"
    else:
        run.plans_note = "no predicted trajectories: the run has no recording.rrd (run it with --viz rrd to get them)"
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


# --- figures -----------------------------------------------------------------------------


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "legend.fontsize": 9.5, "figure.dpi": 110})
    return plt


def snapshot_times(run: Run, count: int = PANELS) -> list[float]:
    """Evenly spread snapshot times from 1 s (the paper's first panel) to the end, on ticks."""
    t = run.series[run.scenario.leader.id]["t"]
    first, last = float(t[min(1, len(t) - 1)]), float(t[-1])
    if count <= 1 or last <= first:
        return [last]
    ticks = np.unique(t)
    wanted = np.linspace(first, last, count)
    return [float(ticks[np.abs(ticks - w).argmin()]) for w in wanted]


def end_areas(run: Run) -> dict[str, np.ndarray]:
    """Each vessel's end area centre: the leader's goal; a follower's slot when the leader arrived."""
    sc = run.scenario
    lead = sc.leader
    out: dict[str, np.ndarray] = {}
    if lead.goal is not None:
        out[lead.id] = np.asarray(lead.goal, dtype=float)
    s = run.series[lead.id]
    reached = None
    if run.metrics:
        reached = run.metrics.get("vessels", {}).get(lead.id, {}).get("time_to_goal")
    if reached is None:
        return out
    k = int(np.abs(s["t"] - reached).argmin())
    pos = np.array([s["x"][k], s["y"][k]])
    u, v = s["u"][k], s["v"][k]
    heading = math.radians(s["psi_deg"][k])
    crs = heading if math.hypot(u, v) < 0.1 else heading + math.atan2(v, u)  # fleet.core.model.course
    for f in sc.vessels:
        if f.slot is not None and f.id != lead.id:
            out[f.id] = formation.desired_position(f.id, f.slot, sc.tasks, reached, pos, crs, sc.controller)
    return out


def _plan_at(plans: list[tuple[float, np.ndarray]], t: float) -> np.ndarray | None:
    best = None
    for pt, plan in plans:
        if pt <= t + 1e-9:
            best = plan
        else:
            break
    return best


def motion_figure(run: Run, path: Path, times: list[float] | None = None) -> Path:
    """The motion sequence (paper Fig. 6, 8, 11): the map at several times, tracks so far."""
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    sc = run.scenario
    times = times or snapshot_times(run)
    field_ = obstacle_field.build(sc)
    moving = np.hypot(field_.base[:, 3], field_.base[:, 4]) > 0
    colors = {k: _rgb(c) for k, c in vessel_colors(sc).items()}
    ends = end_areas(run)
    (x0, x1), (y0, y1) = sc.area
    cols = 3 if len(times) > 4 else len(times)
    rows = math.ceil(len(times) / cols)
    fig = plt.figure(figsize=(5.4 * cols, 5.4 * rows + 0.8), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    letters = "abcdefghijklmnop"
    for n, (ax, t) in enumerate(zip(axes.flat, times)):
        circles = field_.at(t)
        for i, (cx, cy, r, _, _) in enumerate(circles):
            if moving[i]:
                ax.add_patch(Circle((cx, cy), r, facecolor=_rgb(DYNAMIC_OBSTACLE_COLOR), edgecolor="black", lw=0.6, zorder=3))
                ax.annotate(
                    field_.ids[i],
                    (cx, cy),
                    xytext=(6, 4),
                    textcoords="offset points",
                    ha="left",
                    fontsize=8.5,
                    zorder=6,
                    annotation_clip=True,
                )
                bx, by = field_.base[i, 0], field_.base[i, 1]
                ax.plot([bx, cx], [by, cy], ls=":", color=_rgb(DYNAMIC_OBSTACLE_COLOR), lw=1.0, zorder=2)
            else:
                ax.add_patch(Circle((cx, cy), r, facecolor=_rgb(STATIC_OBSTACLE_COLOR), edgecolor="none", alpha=0.75, zorder=2))
        for vid, c in ends.items():
            ax.add_patch(
                Circle(
                    tuple(c), max(sc.controller.goal_radius, 0.0), fill=False, ls="--", lw=1.2, edgecolor=colors[vid], zorder=4
                )
            )
        for v in sc.vessels:
            s = run.series[v.id]
            upto = s["t"] <= t + 1e-9
            if not upto.any():
                continue
            color = colors[v.id]
            ax.plot(v.start[0], v.start[1], marker="+", ms=10, mew=1.8, color=color, zorder=5)
            ax.plot(s["x"][upto], s["y"][upto], color=color, lw=1.4, zorder=5)
            k = int(np.nonzero(upto)[0][-1])
            plan = _plan_at(run.plans.get(v.id, []), t)
            if plan is not None:
                ax.plot(plan[:, 0], plan[:, 1], color=_rgb(PLAN_COLOR), lw=1.6, zorder=6)
            ax.plot(
                s["x"][k], s["y"][k], marker=(3, 0, s["psi_deg"][k] - 90.0), ms=9, color=color, mec="black", mew=0.5, zorder=7
            )
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_title(f"({letters[n]}) t = {t:.0f} s")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(True, lw=0.3, alpha=0.5)
    for ax in list(axes.flat)[len(times) :]:
        ax.axis("off")
    handles = [Line2D([], [], color=colors[v.id], lw=1.6, marker=(3, 0, 0), ms=8, label=v.id) for v in sc.vessels]
    if run.plans:
        handles.append(Line2D([], [], color=_rgb(PLAN_COLOR), lw=1.6, label="predicted trajectory"))
    handles.append(Line2D([], [], ls="none", marker="+", ms=10, mew=1.8, color="black", label="start"))
    handles.append(Line2D([], [], ls="--", color="black", lw=1.2, label=f"end area (r = {sc.controller.goal_radius:.0f} m)"))
    if (~moving).any():
        handles.append(Patch(facecolor=_rgb(STATIC_OBSTACLE_COLOR), alpha=0.75, label="static obstacle"))
    if moving.any():
        handles.append(
            Patch(facecolor=_rgb(DYNAMIC_OBSTACLE_COLOR), edgecolor="black", label="dynamic obstacle (dotted: its track)")
        )
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 8), frameon=False)
    fig.suptitle(f"{sc.run.name}: motion sequence" + ("" if run.plans else " (predicted trajectories not recorded)"), fontsize=13)
    fig.savefig(path)
    plt.close(fig)
    return path


def _series(run: Run, vid: str, column: str) -> tuple[np.ndarray, np.ndarray]:
    if column == "T":
        return run.timing.get(vid, (np.zeros(0), np.zeros(0)))
    s = run.series[vid]
    return s["t"], s[column]


def open_water_mask(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """The ticks that count as open water for E_open (`fleet.core.metrics.open_water`)."""
    sc = run.scenario
    lead = run.series[sc.leader.id]
    times = lead["t"]
    d_min = np.min(np.vstack([np.interp(times, run.series[v.id]["t"], run.series[v.id]["D"]) for v in sc.vessels]), axis=0)
    goal = sc.leader.goal
    gap = np.hypot(lead["x"] - goal[0], lead["y"] - goal[1]) if goal is not None else np.full(len(times), np.inf)
    return times, metrics.open_water(sc, times, d_min, gap)


def _spans(times: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    spans, start = [], None
    for t, m in zip(times, mask):
        if m and start is None:
            start = t
        elif not m and start is not None:
            spans.append((start, t))
            start = None
    if start is not None:
        spans.append((start, float(times[-1])))
    return spans


def unwrap_deg(values: np.ndarray) -> np.ndarray:
    """Angles in degrees without the jumps at +-180 (a full turn shows as 360 deg more)."""
    finite = np.isfinite(values)
    out = values.copy()
    if finite.any():
        out[finite] = np.degrees(np.unwrap(np.radians(values[finite])))
    return out


def draw_series(ax: Any, run: Run, stem: str, column: str, ylabel: str, title: str, vessel_legend: bool = True) -> None:
    """One evaluation plot (paper Fig. 7, 9, 12): every vessel's series over time.

    vessel_legend False leaves the vessels and formation changes to a figure-level legend.
    """
    sc = run.scenario
    colors = {k: _rgb(c) for k, c in vessel_colors(sc).items()}
    for task in sc.tasks:
        ax.axvspan(task.at, task.at + task.duration, color="orange", alpha=0.15, lw=0, label="formation change")
    if stem == "E":
        times, mask = open_water_mask(run)
        for n, (a, b) in enumerate(_spans(times, mask)):
            ax.axvspan(a, b, color="0.6", alpha=0.18, lw=0, label="open water (E_open)" if n == 0 else None)
    for v in sc.vessels:
        if stem == "E" and v.role != "follower":
            continue
        t, y = _series(run, v.id, column)
        if stem == "psi":
            y = unwrap_deg(y)
        if len(t):
            ax.plot(t, y, color=colors[v.id], lw=1.2, label=v.id)
    if stem == "D":
        ax.axhline(sc.controller.safety_range, color="0.3", ls="--", lw=0.9, label=f"d_r = {sc.controller.safety_range:.0f} m")
        ax.set_ylim(bottom=0)
    if stem == "T":
        ax.set_yscale("log")
        ax.axhline(sc.run.control_interval, color="0.3", ls="--", lw=0.9, label=f"Δt_c = {sc.run.control_interval:g} s")
    if stem == "n":
        ax.set_ylim(bottom=0)
    if stem == "E":
        ax.set_ylim(bottom=0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, lw=0.3, alpha=0.6)
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    if not vessel_legend:
        shared = {v.id for v in sc.vessels} | {"formation change"}
        unique = {k: h for k, h in unique.items() if k not in shared}
    if unique:
        ax.legend(unique.values(), unique.keys(), loc="best", framealpha=0.85)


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


def series_figures(run: Run, figures: Path) -> list[Path]:
    """evaluation.png (every series, like the paper's Fig. 7) and one PNG per series."""
    plt = _plt()
    has_followers = any(v.role == "follower" for v in run.scenario.vessels)
    wanted = [f for f in SERIES_FIGURES if f[0] != "E" or has_followers]
    out = []
    for stem, column, ylabel, title in wanted:
        fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
        draw_series(ax, run, stem, column, ylabel, title)
        out.append(figures / f"{stem}.png")
        fig.savefig(out[-1])
        plt.close(fig)
    rows = math.ceil(len(wanted) / 2)
    fig = plt.figure(figsize=(14, 3.6 * rows), layout="constrained")
    axes = fig.subplots(rows, 2, squeeze=False)
    letters = "abcdefgh"
    for n, (ax, (stem, column, ylabel, title)) in enumerate(zip(axes.flat, wanted)):
        draw_series(ax, run, stem, column, ylabel, f"({letters[n]}) {title}", vessel_legend=False)
    found: dict[str, Any] = {}
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels()):
            found.setdefault(label, h)
    order = [v.id for v in run.scenario.vessels] + ["formation change"]
    shared = {label: found[label] for label in order if label in found}
    spare = list(axes.flat)[len(wanted) :]
    for ax in spare:
        ax.axis("off")
    if spare:  # the shared legend and the outcome in the spare panel
        spare[0].legend(
            shared.values(), shared.keys(), loc="upper left", ncol=1 if len(shared) <= 4 else 2, frameon=False, fontsize=11
        )
        spare[0].text(
            0.02,
            0.55 if len(shared) <= 4 else 0.62,
            summary_text(run),
            va="top",
            ha="left",
            fontsize=10.5,
            family="monospace",
            transform=spare[0].transAxes,
        )
    else:
        fig.legend(shared.values(), shared.keys(), loc="outside lower center", ncol=len(shared), frameon=False)
    fig.suptitle(f"{run.scenario.run.name}: evaluation results", fontsize=13)
    out.insert(0, figures / "evaluation.png")
    fig.savefig(out[0])
    plt.close(fig)
    return out


# --- the report --------------------------------------------------------------------------


def report(run_dir: Path) -> Path:
    """Write report.md and figures/*.png for a finished run; return report.md's path."""
    run = load_run(Path(run_dir))
    figures = run.directory / "figures"
    figures.mkdir(exist_ok=True)
    times = snapshot_times(run)
    motion = motion_figure(run, figures / "motion.png", times)
    series = series_figures(run, figures)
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
        "## Events",
        "",
        *events(run),
        "",
    ]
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

"""The figures of `fleet report`: the motion sequence and the time series of a finished run.

They follow the paper's Figures 6-12: motion sequence snapshots of the map, and the time
series of V, psi, n, delta, T, D and E, in the viewer's colours (`fleet.viewer.styles`).
Matplotlib runs headless (Agg).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fleet.core import formation, groups, metrics
from fleet.viewer.styles import DYNAMIC_OBSTACLE_COLOR, PLAN_COLOR, STATIC_OBSTACLE_COLOR, vessel_colors
from world_sim import obstacles as obstacle_field

if TYPE_CHECKING:
    from fleet.tools.report import Run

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


def _rgb(color: tuple[int, ...]) -> tuple[float, ...]:
    return tuple(c / 255.0 for c in color)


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
    """Each vessel's end area centre: its formation leader's goal; a follower's slot when that leader arrived."""
    out: dict[str, np.ndarray] = {}
    for name in groups.names(run.scenario.vessels):
        out |= _end_areas(run, name)
    return out


def _end_areas(run: Run, name: str) -> dict[str, np.ndarray]:
    """`end_areas` of formation `name`."""
    sc = run.scenario
    lead = groups.leader_of(sc.vessels, name)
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
    for f in groups.members(sc.vessels, name):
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
    from matplotlib.patches import Circle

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
        _draw_obstacles(ax, field_, moving, t)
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
        _draw_environment(ax, sc)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_title(f"({letters[n]}) t = {t:.0f} s")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(True, lw=0.3, alpha=0.5)
    for ax in list(axes.flat)[len(times) :]:
        ax.axis("off")
    handles = _motion_legend(run, colors, moving)
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 8), frameon=False)
    fig.suptitle(f"{sc.run.name}: motion sequence" + ("" if run.plans else " (predicted trajectories not recorded)"), fontsize=13)
    fig.savefig(path)
    plt.close(fig)
    return path


CURRENT_COLOR = (0.1, 0.35, 0.85)
WIND_COLOR = (0.45, 0.45, 0.45)


def environment_arrows(sc: Any) -> list[tuple[str, float, float, tuple[float, ...]]]:
    """The disturbance field as (label, direction rad, length share, colour) arrows: the
    current's constant part and the wind, each where it moves towards; [] without either."""
    env = sc.environment
    out = []
    if env.current_speed > 0.0 or env.current_sigma > 0.0:
        spread = f" ± {env.current_sigma:.2g} (τ {env.current_tau:.0f} s)" if env.current_sigma > 0.0 else ""
        out.append((f"current {env.current_speed:.2g} m/s{spread}", env.current_direction, 1.0, CURRENT_COLOR))
    if env.wind_speed > 0.0:
        out.append((f"wind {env.wind_speed:.3g} m/s", env.wind_direction, 1.0, WIND_COLOR))
    return out


def _draw_environment(ax: Any, sc: Any) -> None:
    """Arrows for the current and the wind in the panel's upper left corner (axes fraction)."""
    for n, (_, direction, share, color) in enumerate(environment_arrows(sc)):
        cx, cy = 0.1 + 0.17 * n, 0.9
        dx, dy = 0.06 * share * math.cos(direction), 0.06 * share * math.sin(direction)
        ax.annotate(
            "",
            xy=(cx + dx, cy + dy),
            xytext=(cx - dx, cy - dy),
            xycoords="axes fraction",
            arrowprops={"arrowstyle": "-|>", "color": color, "lw": 2.2, "mutation_scale": 14},
            zorder=8,
        )


def _draw_obstacles(ax: Any, field_: obstacle_field.Field, moving: np.ndarray, t: float) -> None:
    """The obstacles at time t: fixed ones grey, moving ones cyan, labelled, with a dotted track from their start."""
    from matplotlib.patches import Circle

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


def _motion_legend(run: Run, colors: dict[str, tuple[float, ...]], moving: np.ndarray) -> list[Any]:
    """The motion figure's legend: the vessels, plans (if recorded), starts, end areas, obstacles."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    sc = run.scenario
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
    for label, _, _, color in environment_arrows(sc):
        handles.append(Line2D([], [], color=color, lw=2.2, marker=">", ms=7, label=f"{label} (arrow: towards)"))
    return handles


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


def series_figures(run: Run, figures: Path, summary: str) -> list[Path]:
    """evaluation.png (every series, like the paper's Fig. 7, the summary text in its spare panel) and one PNG per series."""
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
            summary,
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


def formation_figure(run: Run, path: Path) -> Path | None:
    """The formation measures of metrics.json (issue 10) as bars: each follower's share of
    open-water ticks within 10 m of its slot, labelled with its E_open, loops and stuck
    stretches; the leader's loops and stuck stretches in the title. None without metrics."""
    vessels = (run.metrics or {}).get("vessels", {})
    followers = [(vid, v) for vid, v in vessels.items() if v.get("role") == "follower"]
    if not followers:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(followers) + 2.0), 3.6))
    shares = [v.get("in_formation") if v.get("in_formation") is not None else 0.0 for _, v in followers]
    bars = ax.bar(range(len(followers)), shares, color=_rgb((70, 110, 200)))
    for bar, (_, v) in zip(bars, followers, strict=True):
        eo = v.get("E_open")
        label = (f"E {eo['mean']:.1f} m" if eo else "no open water") + f"\nloops {v.get('loops', 0)}\nstuck {len(v.get('stuck', []))}"
        ax.text(bar.get_x() + bar.get_width() / 2.0, min(bar.get_height(), 0.78) + 0.02, label, ha="center", va="bottom", fontsize=8)
    ax.axhline(0.9, color="grey", linestyle="--", linewidth=1.0)
    ax.set_xticks(range(len(followers)), [vid for vid, _ in followers], rotation=45 if len(followers) > 6 else 0)
    ax.set_ylim(0.0, 1.15)
    ax.set_ylabel("in formation (share)")
    leaders = [(vid, v) for vid, v in vessels.items() if v.get("role") == "leader"]
    title = "open-water ticks with E <= 10 m (dashed: 0.9)"
    if leaders:
        vid, v = leaders[0]
        title += f"\n{vid}: loops {v.get('loops', 0)}, stuck {len(v.get('stuck', []))}"
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path

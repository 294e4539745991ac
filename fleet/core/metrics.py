"""The paper's evaluation indices and the run's outcome, from the recorded series.

Input rows follow `world_sim.world.COLUMNS`; nothing here reads files or clocks.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from fleet.core import formation, groups
from fleet.core.params import Scenario

COLUMNS = ("t", "vessel", "x", "y", "psi_deg", "u", "v", "r", "V", "n_rpm", "delta_deg", "D", "E", "target_x", "target_y")
OPEN_WATER_QUIET = 30.0  # s with no obstacle within d_r of any vessel (docs/spec.md, "Metrics")
OPEN_WATER_GOAL_GAP = 150.0  # m the leader must still be from its goal
IN_FORMATION = 10.0  # m: a follower within this E of its slot is in formation (issue 10)
LOOP = 360.0  # deg one way that make a loop
LOOP_SLACK = 45.0  # deg a turn may go back and still be the same one-way turn
STUCK_SPEED = 1.0  # m/s: slower than this (a tenth of cruising speed) ...
STUCK_HOLD = 20.0  # s: ... for this long, short of its end area, is a vessel stuck
STUCK_START = 30.0  # s: the start from rest is not stuck


def spread(values: np.ndarray, digits: int = 4) -> dict[str, float] | None:
    """max / min / mean of the finite values, or None when there are none."""
    finite = values[np.isfinite(values)]
    if len(finite) == 0:
        return None
    return {"max": round(float(finite.max()), digits), "min": round(float(finite.min()), digits), "mean": round(float(finite.mean()), digits)}


def open_water(scenario: Scenario, times: np.ndarray, d_by_tick: np.ndarray, leader_gap: np.ndarray) -> np.ndarray:
    """Which ticks are open water (docs/spec.md, "Metrics"): quiet for 30 s, leader far from its goal, and
    with `formation = "paper"` no formation change (eq. 21's 20 s exchange cannot be sailed; "track"
    stretches a change to what the followers can do, and E follows that slot, so a change is judged
    like any tick). times: (T,); d_by_tick: (T,) the least D over vessels; leader_gap: (T,) m."""
    d_r = scenario.controller.safety_range
    busy = d_by_tick < d_r - 1e-9
    last_busy = -math.inf
    quiet = np.zeros(len(times), dtype=bool)
    for n, t in enumerate(times):
        if busy[n]:
            last_busy = t
        quiet[n] = t - last_busy >= OPEN_WATER_QUIET and t >= OPEN_WATER_QUIET
    steady = ~changing(scenario, times) if scenario.controller.formation == "paper" else True
    return quiet & steady & (leader_gap > OPEN_WATER_GOAL_GAP)


def changing(scenario: Scenario, times: np.ndarray) -> np.ndarray:
    """Which ticks a formation change is under way: from a task's `at` to the end of the
    slowest follower's window, `at + duration` or longer where "track" stretches the
    change to what the slot's move needs (`fleet.core.formation.change_window`). (T,) bool."""
    out = np.zeros(len(times), dtype=bool)
    c = scenario.controller
    for task in scenario.tasks:
        end = task.at + task.duration
        for v in scenario.vessels:
            if v.slot is not None and v.id in task.slots:
                end = max(end, formation.active_slots(v.id, v.slot, scenario.tasks, task.at, c)[3])
        out |= (times >= task.at) & (times <= end)
    return out


def in_formation(e_open: np.ndarray, bound: float = IN_FORMATION) -> float | None:
    """The share of open-water ticks with E <= bound, or None with no such tick. e_open: (T,) m."""
    finite = e_open[np.isfinite(e_open)]
    if len(finite) == 0:
        return None
    return round(float((finite <= bound).mean()), 4)


def loops(psi_deg: np.ndarray, slack: float = LOOP_SLACK) -> int:
    """How many full circles a heading series turns one way. psi_deg: (T,) deg, one a tick.

    A one-way turn runs while the heading never goes back more than `slack` from its
    furthest point; every LOOP (360 deg) it sweeps is one loop (a 750 deg spiral is two).
    Small weaves do not end a turn; a zig-zag of any length is none.
    """
    return sum(int(sweep // LOOP) for _, _, sweep in turns(psi_deg, slack))


def turns(psi_deg: np.ndarray, slack: float = LOOP_SLACK) -> list[tuple[int, int, float]]:
    """Every one-way turn of a heading series as (first tick, last tick, degrees swept), in
    either direction (`loops` counts the full circles among them). psi_deg: (T,) deg."""
    if len(psi_deg) < 2:
        return []
    heading = np.degrees(np.unwrap(np.radians(np.asarray(psi_deg, dtype=float))))
    out = []
    for way in (heading, -heading):
        start = peak = float(way[0])
        first = top = 0
        for n, h in enumerate(way[1:], start=1):
            if h < peak - slack or h < start:
                out.append((first, top, peak - start))
                start = peak = float(h)  # turned back: a new turn starts here
                first = top = n
            if h > peak:
                peak, top = float(h), n
        out.append((first, top, peak - start))
    return out


def stuck(times: np.ndarray, speed: np.ndarray, reached_at: float | None) -> list[dict[str, float]]:
    """Every stretch a vessel spent wedged: at least STUCK_HOLD s below STUCK_SPEED m/s after
    STUCK_START s and before it reached its end area. times, speed: (T,) s, m/s -> a list of
    {"from": s, "to": s} (the last tick of a stretch still running at the end is its "to")."""
    end = math.inf if reached_at is None else reached_at
    slow = (speed < STUCK_SPEED) & (times >= STUCK_START) & (times < end)
    out = []
    first = None
    for n, is_slow in enumerate(slow):
        if is_slow and first is None:
            first = n
        if first is not None and (not is_slow or n == len(slow) - 1):
            last = n if is_slow else n - 1
            if times[last] - times[first] >= STUCK_HOLD:
                out.append({"from": float(times[first]), "to": float(times[last])})
            first = None
    return out


def last_arrival(vessels: dict[str, dict]) -> float | None:
    """The run's last vessel's time_to_goal, s; None when some vessel never arrived (or none ran)."""
    times = [v.get("time_to_goal") for v in vessels.values()]
    if not times or any(t is None for t in times):
        return None
    return float(max(times))


def formation_open_water(scenario: Scenario, times: np.ndarray, by_vessel: dict[str, np.ndarray], name: str) -> np.ndarray:
    """`open_water` for one formation: quiet over its own vessels, its own leader far from its
    goal (with one formation, the whole scenario's). by_vessel: id -> rows (t, x, y, V, n, delta, D, ...)."""
    lead = groups.leader_of(scenario.vessels, name)
    lead_series = by_vessel[lead.id]
    d_min = np.full(len(times), np.inf)
    for v in groups.members(scenario.vessels, name):
        series = by_vessel[v.id]
        idx = np.searchsorted(times, series[:, 0])
        np.minimum.at(d_min, idx, series[:, 6])
    gap = np.hypot(lead_series[:, 1] - lead.goal[0], lead_series[:, 2] - lead.goal[1]) if lead.goal else np.full(len(times), np.inf)
    ids = {v.id for v in groups.members(scenario.vessels, name)}
    own = dataclasses.replace(scenario, tasks=tuple(k for k in scenario.tasks if set(k.slots) <= ids))  # its own changes
    return open_water(own, times, d_min, gap)


def vessel_indices(scenario: Scenario, rows: list[tuple], timing: list[tuple[float, str, float]], truth: dict) -> dict[str, dict]:
    """Per-vessel indices: Table 2's max/min/mean of V, n, delta, T, D, plus E, E_open,
    in_formation, loops and stuck (docs/spec.md, "Metrics")."""
    cols = {name: i for i, name in enumerate(COLUMNS)}
    ids = [v.id for v in scenario.vessels]
    times = np.array(sorted({r[0] for r in rows}))
    by_vessel = {vid: np.array([[r[cols[c]] for c in ("t", "x", "y", "V", "n_rpm", "delta_deg", "D", "E", "psi_deg")] for r in rows if r[1] == vid], dtype=float) for vid in ids}
    open_masks = {name: formation_open_water(scenario, times, by_vessel, name) for name in groups.names(scenario.vessels)}
    out: dict[str, dict] = {}
    for v in scenario.vessels:
        open_mask = open_masks[v.formation]
        s = by_vessel[v.id]
        tr = truth[v.id]
        t_vals = np.array([x[2] for x in timing if x[1] == v.id], dtype=float)
        t_stats = spread(t_vals, 6)
        if t_stats is not None:
            t_stats["p99"] = round(float(np.percentile(t_vals, 99)), 6)
        e = s[:, 7] if v.role == "follower" else np.array([])
        e_open = e[open_mask[np.searchsorted(times, s[:, 0])]] if len(e) else np.array([])
        e_open_stats = spread(e_open)
        if e_open_stats is not None:
            e_open_stats["ticks"] = int(np.isfinite(e_open).sum())
        out[v.id] = {
            "role": v.role,
            "formation": v.formation,
            "reached_goal": tr.reached_at is not None,
            "time_to_goal": tr.reached_at,
            "path_length": round(tr.path_length, 3),
            "min_clearance": round(tr.min_clearance, 4) if math.isfinite(tr.min_clearance) else None,
            "V": spread(s[:, 3]),
            "n_rpm": spread(s[:, 4], 1),
            "delta_deg": spread(s[:, 5], 3),
            "T": t_stats,
            "D": spread(s[:, 6]),
            "E": spread(e) if len(e) else None,
            "E_open": e_open_stats,
            "in_formation": in_formation(e_open) if v.role == "follower" else None,
            "loops": loops(s[:, 8]),
            "stuck": stuck(s[:, 0], s[:, 3], tr.reached_at),
        }
    return out

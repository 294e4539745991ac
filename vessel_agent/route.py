"""The leader's route: a shortest path through what it knows, that keeps clear of narrow gaps.

Not in the paper, whose leader steers for its goal and leaves every obstacle to the 15 s
FCS-MPC. That greedy planner sails into dead ends and squeezes a whole formation through
gaps it can barely pass alone: in paper Test one with other random fields, the leader
crawled at 1 m/s through a 20 m gap for 100 s while its followers queued and wedged behind
it (docs/paper-notes.md, "The leader's route"). Here the leader plans on a grid over the
circles it knows (the scenario's map, and every fixed obstacle it has detected so far):

- a cell closer than `blocked` to a circle's edge cannot be entered (the hull and a margin);
- a cell's cost grows as its clearance falls below `roomy` (the room a formation needs), so
  a wide passage beats a narrow one unless the narrow one is much shorter;
- A* with the straight-line heuristic over an 8-connected grid; the path is then pulled
  tight where a straight segment is as roomy as the cells it replaces.

The MPC still decides every tick: the leader's f1 aims at a point `lookahead` metres along
the route ahead of it (`aim`). Moving obstacles are the MPC's alone. Only numpy and the
standard library; the wake-following geometry of the followers (`blocked`,
`along_trail`) lives here too.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, replace

import numpy as np

_NEIGHBOURS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


@dataclass(frozen=True)
class Grid:
    """How the route is planned: cell size, blocked and roomy clearances (m), the cost of
    tightness (a cell at the edge of `blocked` costs 1 + `penalty` times a free one)."""

    cell: float = 20.0
    blocked: float = 12.0
    roomy: float = 60.0
    penalty: float = 6.0
    margin: float = 300.0  # m around the start and goal that the grid covers
    greed: float = 1.0  # weight of A*'s distance heuristic (> 1 finds a route faster, at most that much longer)


def clearances(xs: np.ndarray, ys: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Edge distance from every grid point to the nearest circle: (W,), (H,), (M, 3) -> (H, W) m."""
    if len(circles) == 0:
        return np.full((len(ys), len(xs)), np.inf)
    out = np.full((len(ys), len(xs)), np.inf)
    for cx, cy, r in circles:  # M is small (tens to a few hundred); (H, W) per circle
        d = np.hypot(xs[None, :] - cx, ys[:, None] - cy) - r
        np.minimum(out, d, out=out)
    return out


def _cost_factor(clear: np.ndarray, g: Grid) -> np.ndarray:
    """Per-cell cost multiplier: 1 in roomy water, up to 1 + penalty at the blocked edge, inf inside."""
    tight = np.clip((g.roomy - clear) / (g.roomy - g.blocked), 0.0, 1.0)
    factor = 1.0 + g.penalty * tight * tight
    return np.where(clear < g.blocked, np.inf, factor)


def _astar(factor: np.ndarray, start: tuple[int, int], goal: tuple[int, int], greed: float = 1.0) -> list[tuple[int, int]] | None:
    """Cheapest 8-connected path of cells (row, col) from start to goal, or None."""
    h_count, w_count = factor.shape
    gy, gx = goal
    best = {start: 0.0}
    came: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(greed * math.hypot(start[0] - gy, start[1] - gx), 0.0, start)]
    while heap:
        _, g_cost, node = heapq.heappop(heap)
        if node == goal:
            path = [node]
            while node in came:
                node = came[node]
                path.append(node)
            return path[::-1]
        if g_cost > best.get(node, math.inf):
            continue
        y, x = node
        here = factor[y, x]
        for dy, dx in _NEIGHBOURS:
            ny, nx = y + dy, x + dx
            if not (0 <= ny < h_count and 0 <= nx < w_count):
                continue
            there = factor[ny, nx]
            if there == math.inf:
                continue
            step = (1.4142135623730951 if dx and dy else 1.0) * 0.5 * (here + there)
            new = g_cost + step
            if new < best.get((ny, nx), math.inf):
                best[(ny, nx)] = new
                came[(ny, nx)] = node
                heapq.heappush(heap, (new + greed * math.hypot(ny - gy, nx - gx), new, (ny, nx)))
    return None


def _pull_tight(points: np.ndarray, circles: np.ndarray, g: Grid) -> np.ndarray:
    """Drop route points where the straight segment that skips them is roomy all along."""
    if len(points) <= 2:
        return points
    out = [points[0]]
    i = 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not _roomy_segment(points[i], points[j], circles, g):
            j -= 1
        out.append(points[j])
        i = j
    return np.array(out)


def _roomy_segment(a: np.ndarray, b: np.ndarray, circles: np.ndarray, g: Grid) -> bool:
    """Whether the segment a-b keeps `roomy` clearance from every circle."""
    return segment_gap(a, b, circles) >= g.roomy


def segment_gap(start: np.ndarray, end: np.ndarray, circles: np.ndarray) -> float:
    """The least edge distance from the segment start-end to the circles (M, 3), m; inf for none."""
    if len(circles) == 0:
        return math.inf
    seg = end - start
    length2 = float(seg @ seg)
    rel = circles[:, :2] - start
    f = np.clip((rel @ seg) / length2, 0.0, 1.0) if length2 > 1e-9 else np.zeros(len(circles))
    return float((np.hypot(*(rel - f[:, None] * seg).T) - circles[:, 2]).min())


def blocked(start: np.ndarray, end: np.ndarray, circles: np.ndarray, inflate: float) -> bool:
    """Whether the straight line from start to end passes through a circle grown by `inflate`."""
    if len(circles) == 0:
        return False
    seg = end - start
    length2 = float(seg @ seg)
    if length2 < 1e-9:
        return False
    rel = circles[:, :2] - start
    f = np.clip((rel @ seg) / length2, 0.0, 1.0)
    gap = np.hypot(*(rel - f[:, None] * seg).T) - circles[:, 2] - inflate
    return bool((gap < 0.0).any())


def along_trail(trail: tuple[tuple[float, float, float], ...], position: np.ndarray, ahead: float | np.ndarray) -> np.ndarray:
    """The point `ahead` metres along a trail of (t, x, y) (the leader's wake) past the trail
    point nearest to `position`, or the trail's newest point: (2,); for (N,) distances, (N, 2)."""
    pts = np.array([(x, y) for _, x, y in trail])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    nearest = int(np.argmin(np.hypot(pts[:, 0] - position[0], pts[:, 1] - position[1])))
    goal = np.minimum(arc[nearest] + np.asarray(ahead, dtype=float), arc[-1])
    return np.stack([np.interp(goal, arc, pts[:, 0]), np.interp(goal, arc, pts[:, 1])], axis=-1)


def plan_route(
    start: np.ndarray,
    goal: np.ndarray,
    circles: np.ndarray,
    area: tuple[tuple[float, float], tuple[float, float]] | None = None,
    g: Grid = Grid(),
) -> np.ndarray | None:
    """A route from start to goal around the circles: (P, 2) points, start first, or None
    when the grid has no way through. circles: (M, 3) x, y, radius; area: ((x0, x1), (y0, y1))
    bounds the grid (the scenario's area), else start and goal plus `margin`."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    lo = np.minimum(start, goal) - g.margin
    hi = np.maximum(start, goal) + g.margin
    if area is not None:
        lo = np.maximum(lo, [area[0][0], area[1][0]])
        hi = np.minimum(hi, [area[0][1], area[1][1]])
        lo, hi = np.minimum(lo, np.minimum(start, goal)), np.maximum(hi, np.maximum(start, goal))
    xs = np.arange(lo[0], hi[0] + g.cell, g.cell)
    ys = np.arange(lo[1], hi[1] + g.cell, g.cell)
    factor = _cost_factor(clearances(xs, ys, circles), g)

    def cell_of(p: np.ndarray) -> tuple[int, int]:
        return int(round((p[1] - lo[1]) / g.cell)), int(round((p[0] - lo[0]) / g.cell))

    s, e = cell_of(start), cell_of(goal)
    factor[s] = min(factor[s], 1.0 + g.penalty)  # the vessel is where it is; the goal is kept clear
    factor[e] = min(factor[e], 1.0 + g.penalty)
    cells = _astar(factor, s, e, g.greed)
    if cells is None and area is not None and math.isfinite(g.margin):
        # The way out may lie beyond the margin (out of a bay deeper than it, from inside):
        # the whole area then.
        return plan_route(start, goal, circles, area, replace(g, margin=math.inf))
    if cells is None:
        return None
    points = np.array([(xs[c], ys[r]) for r, c in cells], dtype=float)
    points[0], points[-1] = start, goal
    return _pull_tight(points, circles, g)


def aim(route: np.ndarray, position: np.ndarray, lookahead: float) -> np.ndarray:
    """The point whoever leads steers for: the end of the route's leg that lies `lookahead`
    metres along the route past its point nearest to `position`: (2,).

    The end of the leg, not the point itself: on a straight leg f1 then measures the angle
    to a far point, as the paper's goal does, so that swerving for a moving obstacle costs
    as little as it did without a route (aimed at a point 150 m ahead on its line, a leader
    met head-on stopped on the line instead of turning away, and was run down).
    """
    seg = np.diff(route, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    rel = position - route[:-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.clip((rel * seg).sum(axis=1) / np.where(lengths > 0, lengths**2, 1.0), 0.0, 1.0)
    foot = route[:-1] + f[:, None] * seg
    k = int(np.argmin(np.hypot(*(foot - position).T)))
    ahead = arc[k] + f[k] * lengths[k] + lookahead
    leg_end = int(np.searchsorted(arc, ahead - 1e-9))
    return route[min(leg_end, len(route) - 1)].copy()


REPLAN = 20.0  # s between plans while circles it did not know keep coming into view
REFRESH = 60.0  # s after which the route is planned again anyway
OFF = 80.0  # m off its route at which whoever leads plans a new one from where it is


@dataclass(frozen=True)
class Plan:
    """A route as whoever leads keeps it: its points (none when no route was found), when it
    was planned, and from how many known circles."""

    points: tuple[tuple[float, float], ...] = ()
    at: float = -1e9
    known: int = -1


def steer(
    plan: Plan,
    t: float,
    here: np.ndarray,
    goal: np.ndarray,
    circles: np.ndarray,
    area: tuple[tuple[float, float], tuple[float, float]] | None,
    lookahead: float,
) -> tuple[np.ndarray, Plan]:
    """The point f1 aims at (`aim` on the route, or the goal without one) and the plan kept.

    The route is planned again when circles it did not know have come into view (at most
    every REPLAN s), when the vessel is more than OFF m from it, every REFRESH s, and at
    once by a vessel that has just taken the lead (its plan is empty). A failed plan is
    tried again after REPLAN s, not every tick. circles: (M, 3) every circle known.
    """
    path = np.array(plan.points) if len(plan.points) >= 2 else None
    age = t - plan.at
    stale = age >= REFRESH or (len(circles) != plan.known and age >= REPLAN)
    failed = path is None and plan.known >= 0 and age < REPLAN
    if not failed and (path is None or stale or off_route(path, here) > OFF):
        path = plan_route(here, goal, circles, area)
        plan = Plan(() if path is None else tuple(map(tuple, path.tolist())), t, len(circles))
    if path is None:
        return goal, plan
    return aim(path, here, lookahead), plan


def off_route(route: np.ndarray, position: np.ndarray) -> float:
    """Distance from `position` to the polyline `route` (J, 2), m (a single point's distance
    for J = 1)."""
    if len(route) == 1:
        return float(np.hypot(*(route[0] - position)))
    seg = np.diff(route, axis=0)
    lengths2 = (seg * seg).sum(axis=1)
    rel = position - route[:-1]
    f = np.clip((rel * seg).sum(axis=1) / np.where(lengths2 > 0, lengths2, 1.0), 0.0, 1.0)
    return float(np.hypot(*(route[:-1] + f[:, None] * seg - position).T).min())

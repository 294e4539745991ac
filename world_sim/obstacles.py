"""Obstacle fields: seeded random circles, fixed circles, a map of circles, straight-line movers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleet.core.params import Scenario

_FIELD_STREAM = 1  # the random field's stream, independent of the comms streams


@dataclass(frozen=True)
class Field:
    """Every obstacle of a scenario at t = 0.

    ids: (M,) names ("obstacle:3", "DO1"); base: (M, 5) of x, y, radius, vx, vy at t = 0.
    """

    ids: tuple[str, ...]
    base: np.ndarray

    def at(self, t: float) -> np.ndarray:
        """Obstacles at time t: (M, 5); movers advanced along their straight lines."""
        out = self.base.copy()
        out[:, 0] += out[:, 3] * t
        out[:, 1] += out[:, 4] * t
        return out


def random_circles(scenario: Scenario) -> np.ndarray:
    """The scenario's seeded random circles, kept `clearance` from every start and goal: (M, 3).

    Rejection sampling from a stream seeded by the scenario's seed; the same scenario always
    gives the same field. Circles may overlap one another (the paper's field does).
    """
    spec = scenario.random_field
    if spec is None or spec.count == 0:
        return np.zeros((0, 3))
    rng = np.random.default_rng([scenario.run.seed, _FIELD_STREAM])
    keep_clear = [v.start for v in scenario.vessels] + [v.goal for v in scenario.vessels if v.goal is not None]
    points = np.array(keep_clear, dtype=float).reshape(-1, 2)
    circles: list[tuple[float, float, float]] = []
    for _ in range(spec.count * 1000):
        if len(circles) == spec.count:
            break
        x = rng.uniform(*spec.x)
        y = rng.uniform(*spec.y)
        r = rng.uniform(*spec.radius)
        if len(points) and (np.hypot(points[:, 0] - x, points[:, 1] - y) - r).min() < spec.clearance:
            continue
        circles.append((x, y, r))
    return np.array(circles).reshape(-1, 3)


def build(scenario: Scenario) -> Field:
    """The whole obstacle field of a scenario: random, static, map, then dynamic."""
    rows: list[tuple[float, float, float, float, float]] = []
    ids: list[str] = []
    fixed = [tuple(c) for c in random_circles(scenario)]
    fixed += [(c.center[0], c.center[1], c.radius) for c in scenario.static]
    fixed += [(c.center[0], c.center[1], c.radius) for c in scenario.map_circles]
    for k, (x, y, r) in enumerate(fixed):
        rows.append((x, y, r, 0.0, 0.0))
        ids.append(f"obstacle:{k}")
    for m in scenario.dynamic:
        rows.append((m.start[0], m.start[1], m.radius, m.speed * np.cos(m.heading), m.speed * np.sin(m.heading)))
        ids.append(m.id)
    return Field(tuple(ids), np.array(rows, dtype=float).reshape(-1, 5))

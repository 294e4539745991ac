"""The truth of a run: every vessel's state, collisions, goals and the recorded series.

The simulator's shell moves messages; this class holds what it knows and decides what
happened. It imports no middleware and reads no clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fleet.core import formation, geometry, groups
from fleet.core.model import PSI, N, R, U, V, X, Y, course, initial_state, speed
from fleet.core.params import Scenario
from world_sim import plant
from world_sim.environment import Weather


@dataclass
class Truth:
    """Running records of one vessel."""

    reached_at: float | None = None
    min_clearance: float = float("inf")
    path_length: float = 0.0
    command: tuple[float, float] = (0.0, 0.0)
    command_t: float = 0.0


@dataclass
class World:
    """Every vessel's true state and what has happened to it."""

    scenario: Scenario
    t: float = 0.0
    k: int = 0
    states: np.ndarray = field(init=False)
    truth: dict[str, Truth] = field(init=False)
    rows: list[tuple] = field(default_factory=list)
    collisions: list[dict] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    min_separation: float = float("inf")
    leaders: dict[str, str] = field(init=False)  # who leads each formation now, by its name
    _touching: set[tuple[str, str]] = field(default_factory=set)

    def __post_init__(self) -> None:
        vs = self.scenario.vessels
        self.ids = [v.id for v in vs]
        self.states = np.array([initial_state(v.start[0], v.start[1], v.heading) for v in vs])
        self.truth = {v.id: Truth() for v in vs}
        self.models = [v.model for v in vs]
        self.leaders = {name: groups.leader_of(vs, name).id for name in groups.names(vs)}
        env = self.scenario.environment
        self.weather = Weather(env, self.scenario.run.seed) if env.active else None

    def index(self, vessel: str) -> int:
        return self.ids.index(vessel)

    def contacts(self, vessel: str) -> tuple[list[str], np.ndarray]:
        """Other vessels within the detection range: ids and (C, 4) x, y, course, speed."""
        i = self.index(vessel)
        d_a = self.scenario.controller.detection_range
        ids, rows = [], []
        for j, other in enumerate(self.ids):
            if j != i and np.hypot(*(self.states[j, :2] - self.states[i, :2])) <= d_a:
                ids.append(other)
                rows.append((self.states[j, X], self.states[j, Y], *self.over_ground(j)))
        return ids, np.array(rows).reshape(-1, 4)

    def over_ground(self, j: int) -> tuple[float, float]:
        """Vessel j's course (rad) and speed (m/s) over ground, as a radar tracks it: its
        velocity through the water plus the current (the same numbers without one)."""
        s = self.states[j]
        if self.weather is None:
            return course(s), speed(s)
        heading = course(s)
        vel = speed(s) * np.array([np.cos(heading), np.sin(heading)]) + self.weather.current
        return float(np.arctan2(vel[1], vel[0])), float(np.hypot(*vel))

    def desired(self, vessel: str) -> np.ndarray | None:
        """A follower's desired position around its own formation's leader's true pose now
        (eq. 13, 21): its position and its course over ground."""
        v = self.scenario.vessel(vessel)
        leader = self.leaders[v.formation]
        if v.slot is None or vessel == leader:
            return None
        i = self.index(leader)
        lead = self.states[i]
        # around the leader's course over ground (its course through the water, undisturbed)
        heading = course(lead) if self.weather is None else self.over_ground(i)[0]
        return formation.desired_position(vessel, v.slot, self.scenario.tasks, self.t, lead[:2], heading, self.scenario.controller)

    def record(self, obstacles: np.ndarray, targets: dict[str, tuple[float, float]]) -> None:
        """Append this tick's rows (t then vessel order; columns as `fleet.core.metrics.COLUMNS`)
        and update the goals."""
        d_r = self.scenario.controller.safety_range
        circles = geometry.move(obstacles, 0.0)
        for vessel in sorted(self.ids):
            s = self.states[self.index(vessel)]
            near = float(geometry.clearance(s[:2], circles)[0])
            desired = self.desired(vessel)
            e = float(np.hypot(*(s[:2] - desired))) if desired is not None else float("nan")
            tx, ty = targets.get(vessel, (float("nan"), float("nan")))
            cmd = self.truth[vessel].command
            self.rows.append(
                (self.t, vessel, s[X], s[Y], np.degrees(s[PSI]), s[U], s[V], s[R], speed(s), s[N], np.degrees(cmd[0]), min(near, d_r), e, tx, ty)
            )
        self._update_goals()

    def _update_goals(self) -> None:
        radius = self.scenario.controller.goal_radius
        for v in self.scenario.vessels:
            tr = self.truth[v.id]
            if tr.reached_at is not None:
                continue
            pos = self.states[self.index(v.id)][:2]
            leader = self.leaders[v.formation]
            if v.id == leader:
                end = np.asarray(groups.leader_of(self.scenario.vessels, v.formation).goal)
            elif self.truth[leader].reached_at is not None:
                end = self.desired(v.id)
            else:
                continue
            if end is not None and np.hypot(*(pos - end)) <= radius:
                tr.reached_at = self.t
                self.events.append({"t": self.t, "kind": "goal", "vessel": v.id})

    def command(self, vessel: str, cmd: tuple[float, float]) -> None:
        """An agent's command for this tick."""
        tr = self.truth[vessel]
        tr.command, tr.command_t = cmd, self.t

    def advance(self, obstacles: np.ndarray, obstacle_ids: tuple[str, ...]) -> None:
        """Integrate one control interval; check collisions and clearance at every physics step."""
        run, c = self.scenario.run, self.scenario.controller
        cmds = np.array(
            [plant.effective_command(self.truth[v].command, self.t - self.truth[v].command_t, c.command_timeout) for v in self.ids]
        )
        if self.weather is None:
            new, fine = plant.advance(self.states, cmds, self.models, run.control_interval, run.physics_step)
        else:
            weather = self.weather
            new, fine = plant.advance(self.states, cmds, self.models, run.control_interval, run.physics_step, weather.current, weather.wind)
            weather.advance(run.control_interval)
        times = np.linspace(0.0, run.control_interval, fine.shape[1])
        moving = geometry.move(obstacles, times)  # (F+1, M, 3)
        for i, vessel in enumerate(self.ids):
            tr = self.truth[vessel]
            steps = np.diff(fine[i], axis=0)
            tr.path_length += float(np.hypot(steps[:, 0], steps[:, 1]).sum())
            if moving.shape[1]:
                d = np.hypot(fine[i, :, None, 0] - moving[:, :, 0], fine[i, :, None, 1] - moving[:, :, 1]) - moving[:, :, 2]
                tr.min_clearance = min(tr.min_clearance, float(d.min()))
                hit_step, hit_obs = np.nonzero(d < self.models[i].length / 2.0)
                for j in sorted(set(hit_obs.tolist())):
                    self._collide((vessel, obstacle_ids[j]), hit_step[hit_obs == j], times)
        for a in range(len(self.ids)):
            for b in range(a + 1, len(self.ids)):
                sep = np.hypot(fine[a, :, 0] - fine[b, :, 0], fine[a, :, 1] - fine[b, :, 1])
                self.min_separation = min(self.min_separation, float(sep.min()))
                limit = (self.models[a].length + self.models[b].length) / 2.0
                hits = np.nonzero(sep < limit)[0]
                if len(hits):
                    self._collide((self.ids[a], f"vessel:{self.ids[b]}"), hits, times)
        self.states = new
        self.t = round(self.t + run.control_interval, 9)
        self.k += 1

    def _collide(self, pair: tuple[str, str], steps: np.ndarray, times: np.ndarray) -> None:
        """Record a collision the first time a pair touches."""
        if pair in self._touching:
            return
        self._touching.add(pair)
        t = round(self.t + float(times[int(steps.min())]), 3)
        self.collisions.append({"t": t, "vessel": pair[0], "with": pair[1]})
        self.events.append({"t": t, "kind": "collision", "vessel": pair[0], "with": pair[1]})

    def done(self, live: set[str] | None = None) -> bool:
        """Every vessel that still has an agent in its end area, or the duration is up."""
        deciding = [v for v in self.ids if live is None or v in live]
        if deciding and all(self.truth[v].reached_at is not None for v in deciding):
            return True
        return self.t >= self.scenario.run.duration - 1e-9

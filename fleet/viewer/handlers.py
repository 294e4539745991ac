"""What the viewer does with each message of the run: dispatched by its type, logged at its time.

Per vessel the map shows its hull at true size, a marker with its name and heading, its
trail, its predicted trajectory (green, from its report's plan), its sub-target and its
detection and safety ranges; the series V, psi and n come from the states, delta and T
from the commands. A complete tick goes on to `TickBook` (D, E, goals, collisions).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fleet.core.model import PSI, N, X, Y, speed
from fleet.core.params import Scenario
from fleet.viewer.comms import Comms
from fleet.viewer.event_log import EventLog
from fleet.viewer.recording import entity_name
from fleet.viewer.scene import hull_outline
from fleet.viewer.stream import Stream
from fleet.viewer.styles import DYNAMIC_OBSTACLE_COLOR, STATIC_OBSTACLE_COLOR
from fleet.viewer.ticks import TickBook
from fleet.wire import messages
from fleet.wire.inbox import Liveliness


class Handlers:
    """The viewer's state between messages, and a handler per message type."""

    def __init__(self, stream: Stream, scenario: Scenario) -> None:
        self.stream, self.scenario = stream, scenario
        self.events = EventLog(stream, scenario.tasks)
        self.comms = Comms(stream, [v.id for v in scenario.vessels])
        self.ticks = TickBook(stream, scenario, self.events)
        self.movers: set[str] = set()  # obstacles whose style is logged (static)
        self.trails: dict[str, list[tuple[float, float]]] = {v.id: [] for v in scenario.vessels}
        self.headings: dict[str, tuple[float, float]] = {}  # vessel -> (last psi, unwrapped), rad
        self.static_obstacles: dict[str, tuple[float, float, float]] = {}
        self.sim_seen = False
        self.last_tick = 0.0
        self.done = False  # the clock said done, or the simulator left
        self.newest: dict[tuple[type, str], int] = {}  # (message type, vessel) -> newest tick k handled

    def fresh(self, kind: type, vessel: str, k: int) -> bool:
        """Whether this state, command or report of tick k is newer than any logged: each
        series moves forward in time, one point per tick.

        A resend (the simulator's states, an agent's reports and command, byte for byte under
        load) is already dropped by the bus's validator as a duplicate; this keeps out what
        the validator lets through by design: a message of an older tick than one logged (an
        overtaken delivery), or a second, different message for one tick.
        """
        if self.newest.get((kind, vessel), -1) >= k:
            return False
        self.newest[(kind, vessel)] = k
        return True

    def take(self, msg: Any) -> None:
        """Handle one message of the run (or a token coming or going)."""
        match msg:
            case Liveliness(role="world-sim", alive=alive):
                self.on_sim(alive)
            case messages.Tick():
                if msg.done:
                    self.done = True
                self.on_tick(msg)
            case _ if self.stream.rec is None:
                pass  # nothing to log to
            case messages.State() | messages.Command() | messages.Report() if not self.fresh(
                type(msg), msg.vessel if isinstance(msg, messages.State) else msg.sender, msg.k
            ):
                pass  # a resend, already logged
            case messages.State():
                self.on_state(msg)
            case messages.Obstacles():
                self.on_obstacles(msg)
            case messages.Command():
                self.on_command(msg)
            case messages.Report():
                self.on_report(msg)
            case messages.Event():
                self.events.heard(msg)
            case messages.Stats():
                self.comms.counters(msg)
            case Liveliness(role="agent", name=vessel, alive=False) if not self.done:
                self.events.agent_left(self.last_tick, vessel)

    def on_sim(self, alive: bool) -> None:
        """The simulator's token: its going away ends the run."""
        if alive:
            self.sim_seen = True
        elif self.sim_seen and not self.done:
            self.stream.event(None, "the simulator is gone", "WARN")
            self.done = True

    def on_tick(self, tick: messages.Tick) -> None:
        """Staleness of every vessel's newest report; formation changes that start now."""
        if self.stream.rec is None:
            return
        self.last_tick = tick.t
        self.events.lost_agents(tick)
        self.comms.staleness(tick.t)
        self.events.formation_changes(tick.t)
        if tick.done:
            self.stream.event(tick.t, "run done", "INFO")
        self.ticks.finish_before(tick.k - 2)
        self.stream.flush_columns(force=tick.done)

    def on_state(self, st: messages.State) -> None:
        """Pose, hull, trail, ranges; V, psi, n; D and E once the tick is complete."""
        import rerun as rr

        rec = self.stream.at(st.t)
        vid, x = st.vessel, st.x
        base = f"map/world/vessels/{entity_name(vid)}"
        px, py, psi = float(x[X]), float(x[Y]), float(x[PSI])
        here = np.array([[px, py]])
        length = self.scenario.vessel(vid).model.length
        rec.log(f"{base}/hull", rr.LineStrips2D.from_fields(strips=[hull_outline(px, py, psi, length)]))
        rec.log(f"{base}/marker", rr.Points2D.from_fields(positions=here))
        rec.log(f"{base}/heading", rr.Arrows2D.from_fields(vectors=[[40.0 * math.cos(psi), 40.0 * math.sin(psi)]], origins=here))
        trail = self.trails.setdefault(vid, [])
        trail.append((px, py))
        rec.log(f"{base}/trail", rr.LineStrips2D.from_fields(strips=[decimate(trail)]))
        rec.log(f"{base}/ranges", rr.Ellipses2D.from_fields(centers=np.repeat(here, 2, axis=0)))
        name = entity_name(vid)
        self.stream.scalar(f"series/V/{name}", st.t, speed(x))
        raw, unwrapped = self.headings.get(vid, (psi, psi))
        unwrapped += math.remainder(psi - raw, math.tau)  # no jumps at +-180 deg: a full turn is 360 more
        self.headings[vid] = (psi, unwrapped)
        self.stream.scalar(f"series/psi/{name}", st.t, math.degrees(unwrapped))
        self.stream.scalar(f"series/n/{name}", st.t, float(x[N]))
        self.ticks.add_state(st)

    def on_obstacles(self, ob: messages.Obstacles) -> None:
        """Fixed obstacles once (static), moving ones at this tick."""
        import rerun as rr

        rec = self.stream.at(ob.t)
        for ident, row in zip(ob.ids, ob.circles):
            x, y, r, vx, vy = (float(v) for v in row)
            path = f"map/world/obstacles/{entity_name(ident)}"
            if vx == 0.0 and vy == 0.0:
                if self.static_obstacles.get(ident) == (x, y, r):
                    continue
                self.static_obstacles[ident] = (x, y, r)
                rec.log(path, _circle(rr, x, y, r, ident, STATIC_OBSTACLE_COLOR, moving=False), static=True)
            elif ident in self.movers:
                rec.log(path, rr.Ellipses2D.from_fields(centers=[[x, y]]))
            else:  # a mover the scenario does not list: style and all
                rec.log(path, _circle(rr, x, y, r, ident, DYNAMIC_OBSTACLE_COLOR, moving=True))
        self.ticks.add_obstacles(ob)

    def on_command(self, cmd: messages.Command) -> None:
        """delta, T, the sub-target, and the modes the vessel used for its peers."""
        import rerun as rr

        vid, t = cmd.sender, cmd.t
        name = entity_name(vid)
        self.stream.scalar(f"series/delta/{name}", t, math.degrees(cmd.delta))
        self.stream.scalar(f"series/T/{name}", t, cmd.T)
        target = np.asarray(cmd.target, dtype=float)
        if target.shape == (2,) and np.all(np.isfinite(target)):
            self.stream.at(t).log(f"map/world/vessels/{name}/target", rr.Points2D.from_fields(positions=target[None, :]))
        self.comms.command(cmd)

    def on_report(self, rep: messages.Report) -> None:
        """The vessel's predicted trajectory, in green."""
        import rerun as rr

        self.comms.report(rep)
        plan = np.asarray(rep.plan, dtype=float)
        if plan.ndim != 2 or plan.shape[1] != 2 or len(plan) < 2:
            return
        rec = self.stream.at(rep.t)
        rec.log(f"map/world/vessels/{entity_name(rep.sender)}/plan", rr.LineStrips2D.from_fields(strips=[plan]))


def _circle(rr: Any, x: float, y: float, r: float, ident: str, color: tuple[int, int, int], moving: bool) -> Any:
    """An obstacle with its style: moving ones labelled on the map, fixed ones not."""
    return rr.Ellipses2D(
        centers=[[x, y]],
        half_sizes=[[r, r]],
        colors=[color],
        labels=[ident],
        show_labels=moving,
        line_radii=rr.Radius.ui_points(1.5 if moving else 1.0),
    )


def decimate(points: list[tuple[float, float]], limit: int = 2000) -> np.ndarray:
    """At most `limit` points of a trail, always with the newest: (<= limit + 1, 2)."""
    arr = np.asarray(points, dtype=float)
    if len(arr) <= limit:
        return arr
    stride = math.ceil(len(arr) / limit)
    return np.vstack([arr[::stride], arr[-1:]])

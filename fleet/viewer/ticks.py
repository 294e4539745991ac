"""A control tick, once complete: D and E as the simulator computes them, slots, goals, collisions.

A tick k is complete when every vessel's state and the obstacle report of k are in; one
that stays incomplete is finished anyway two ticks later, with what came.
"""

from __future__ import annotations

import numpy as np

from fleet.core import formation, geometry, groups
from fleet.core.model import course
from fleet.core.params import Scenario
from fleet.viewer.collisions import Contacts, obstacle_contacts, vessel_contacts
from fleet.viewer.event_log import EventLog
from fleet.viewer.recording import entity_name
from fleet.viewer.stream import Stream
from fleet.wire import messages


class TickBook:
    """The states and obstacle reports of the ticks not yet finished, by tick number k."""

    def __init__(self, stream: Stream, scenario: Scenario, events: EventLog) -> None:
        self.stream, self.scenario, self.events = stream, scenario, events
        self.ids = [v.id for v in scenario.vessels]
        self.leaders = {name: groups.leader_of(scenario.vessels, name).id for name in groups.names(scenario.vessels)}  # per formation
        self.states: dict[int, dict[str, messages.State]] = {}
        self.obstacles: dict[int, messages.Obstacles] = {}
        self.reached: set[str] = set()
        self.contacts = Contacts()

    def add_state(self, st: messages.State) -> None:
        """A vessel's state at tick k; the tick is finished once complete."""
        self.states.setdefault(st.k, {})[st.vessel] = st
        self._try_finish(st.k)

    def add_obstacles(self, ob: messages.Obstacles) -> None:
        """The obstacle report of tick k; the tick is finished once complete."""
        self.obstacles[ob.k] = ob
        self._try_finish(ob.k)

    def finish_before(self, k: int) -> None:
        """Finish every tick before k, complete or not."""
        for j in [j for j in self.states if j < k]:
            self.finish(j)

    def _try_finish(self, k: int) -> None:
        if k in self.obstacles and len(self.states.get(k, {})) == len(self.ids):
            self.finish(k)

    def finish(self, k: int) -> None:
        """D and E for tick k (as `World.record` computes them), goals and collisions."""
        import rerun as rr

        states = self.states.pop(k, {})
        ob = self.obstacles.pop(k, None)
        for old in [j for j in self.obstacles if j < k]:
            del self.obstacles[old]
        if not states or self.stream.rec is None:
            return
        t = next(iter(states.values())).t
        rec = self.stream.at(t)
        circles = geometry.move(ob.circles, 0.0) if ob is not None else None
        d_r, goal_radius = self.scenario.controller.safety_range, self.scenario.controller.goal_radius
        for vid, st in states.items():
            v = self.scenario.vessel(vid)
            leader = self.leaders[v.formation]  # its own formation's
            lead, lead_done = states.get(leader), leader in self.reached
            pos = np.asarray(st.x[:2], dtype=float)
            if ob is not None and circles is not None:
                near = float(geometry.clearance(pos, circles)[0])
                self.stream.scalar(f"series/D/{entity_name(vid)}", t, min(near, d_r))
                for j in obstacle_contacts(pos, circles, v.model.length):
                    self._collision(t, vid, str(ob.ids[j]))
            desired = None
            if v.slot is not None and lead is not None and vid != leader:
                desired = formation.desired_position(
                    vid, v.slot, self.scenario.tasks, t, np.asarray(lead.x[:2]), course(lead.x), self.scenario.controller
                )
                self.stream.scalar(f"series/E/{entity_name(vid)}", t, float(np.hypot(*(pos - desired))))
                rec.log(f"map/world/vessels/{entity_name(vid)}/slot", rr.Points2D.from_fields(positions=desired[None, :]))
            end = (
                np.asarray(v.goal, dtype=float) if vid == leader and v.goal is not None else (desired if lead_done else None)
            )
            if vid not in self.reached and end is not None and np.hypot(*(pos - end)) <= goal_radius:
                self.reached.add(vid)
                self.events.inferred("goal", vid, t, f"goal: {vid} in its end area", "INFO")
        ids = sorted(states)
        lengths = [self.scenario.vessel(i).model.length for i in ids]
        for a, b in vessel_contacts(ids, [states[i].x[:2] for i in ids], lengths):
            self._collision(t, a, f"vessel:{b}")

    def _collision(self, t: float, vessel: str, other: str) -> None:
        if self.contacts.new(vessel, other):
            self.events.inferred("collision", vessel, t, f"collision: {vessel} with {other}", "ERROR")

"""The ``events`` entity: what the bus reports, and what the viewer infers when it does not.

Goals, collisions and formation changes are inferred at the ticks only while the bus has
not reported them itself, so that each shows once.
"""

from __future__ import annotations

from fleet.core.params import Task
from fleet.viewer.stream import Stream
from fleet.wire import messages


class EventLog:
    """The event log of a run: bus events as text, lost agents, inferred goals and collisions."""

    def __init__(self, stream: Stream, tasks: tuple[Task, ...]) -> None:
        self.stream = stream
        self.tasks = tasks
        self.bus_events: set[tuple[str, str]] = set()  # (kind, vessel) the bus has reported
        self.tasks_started: set[int] = set()
        self.lost: list[tuple[float, str]] = []  # agents whose token dropped: (t, vessel)
        self.told: set[str] = set()  # every event logged, as (t, kind, data): the simulator repeats a fault's

    def heard(self, ev: messages.Event) -> None:
        """An event on the bus, as text; the same event again (a fault announced until it
        takes effect) is logged once."""
        said = repr((ev.t, ev.kind, sorted(ev.data.items())))
        if said in self.told:
            return
        self.told.add(said)
        vessel = str(ev.data.get("vessel", ""))
        self.bus_events.add((ev.kind, vessel))
        if ev.kind == "formation_change":
            self.bus_events.add((ev.kind, ""))
        details = ", ".join(f"{k}={v}" for k, v in ev.data.items())
        self.stream.event(
            ev.t, f"{ev.kind}" + (f": {details}" if details else ""), "WARN" if ev.kind in ("collision", "fault") else "INFO"
        )

    def agent_left(self, t: float, vessel: str) -> None:
        """An agent's token dropped at about t: told at the next tick that is not the last."""
        # At the end every agent leaves, which is not news, and its token may drop before
        # the last tick reaches this node.
        self.lost.append((t, vessel))

    def lost_agents(self, tick: messages.Tick) -> None:
        """The agents lost since the last tick (none at the last tick: every agent leaves then)."""
        if not tick.done:
            for t, vessel in self.lost:
                self.stream.event(t, f"agent {vessel} lost (its liveliness token dropped)", "WARN")
        self.lost.clear()

    def formation_changes(self, t: float) -> None:
        """Formation changes scheduled to start by time t (unless the bus told of them)."""
        for i, task in enumerate(self.tasks):
            if i not in self.tasks_started and t >= task.at:
                self.tasks_started.add(i)
                if ("formation_change", "") not in self.bus_events:
                    self.stream.event(task.at, f"formation change starts (scheduled, over {task.duration:.0f} s)", "INFO")

    def inferred(self, kind: str, vessel: str, t: float, text: str, level: str) -> None:
        """An event seen at a tick; logged unless the bus has reported one of its kind for the vessel."""
        if (kind, vessel) not in self.bus_events:
            self.stream.event(t, f"{text} (inferred at the tick)", level)

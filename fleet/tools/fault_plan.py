"""The process faults a launcher plays: the scenario's own [[faults]], never a message's say-so.

The simulator announces each fault when its clock reaches it (so a lockstep run repeats
exactly); the announcement is only a trigger. It is played when it names a fault of the
scenario (same vessel, kind and time), not played before, at a time the clock has reached;
anything else is dropped and counted (metrics.json `rejected.launcher`). The simulator
announces a fault again until it has taken effect (an announcement can be lost on the
way): a repeat of one already played is ignored, and not counted.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from fleet.core.params import Fault

SIMULATOR = "world-sim"  # world_sim.sim_node.NAME: the only sender of the clock and its faults
CLOCK_SLACK = 5  # control intervals the launcher's view of the clock may lag the announcement


class FaultPlan:
    """The scenario's process faults as actions (vessel, what, t): kill, pause, resume, restart, rejoin."""

    def __init__(self, faults: tuple[Fault, ...], interval: float) -> None:
        self.interval = interval
        self.pending: list[tuple[str, str, float]] = []
        for f in faults:
            self.pending.append((f.vessel, f.kind, f.at))
            if f.kind in ("pause", "restart"):
                self.pending.append((f.vessel, "resume" if f.kind == "pause" else "rejoin", f.at + f.duration))
        self.clock = 0.0  # the newest simulated time the simulator's clock has shown
        self.rejected: Counter[str] = Counter()
        self.played: set[tuple[str, str, float]] = set()

    def hear_tick(self, sender: str, t: float) -> None:
        """A tick on the clock: only the simulator's move it."""
        if sender == SIMULATOR:
            self.clock = max(self.clock, t)

    def names(self, at: float, t: float) -> bool:
        """Whether an announcement at t is of the fault planned at `at`: the first tick at or after it."""
        return at - 1e-6 <= t < at + self.interval - 1e-9

    def due(self, t: float) -> bool:
        """Whether the simulator's clock, as heard here, has reached an announcement at t."""
        return t <= self.clock + self.interval + 1e-6

    def admit(self, sender: str, t: float, data: dict[str, Any]) -> tuple[str, str] | None:
        """The (vessel, what) to play for a fault announcement, or None (counted) when it is not in the plan."""
        vessel, what = str(data.get("vessel")), str(data.get("fault"))
        if sender != SIMULATOR:
            self.rejected["fault_sender"] += 1
            return None
        for i, (v, w, at) in enumerate(self.pending):
            if (v, w) == (vessel, what) and self.names(at, t):
                if not (self.clock - CLOCK_SLACK * self.interval <= t and self.due(t)):
                    self.rejected["fault_time"] += 1
                    return None
                del self.pending[i]
                self.played.add((v, w, at))
                return vessel, what
        if any((v, w) == (vessel, what) and self.names(at, t) for v, w, at in self.played):
            return None  # announced again while it took effect: played once already
        self.rejected["fault_unplanned"] += 1
        return None

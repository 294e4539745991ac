"""What the simulator lets in: commands within the model's limits from the agent that owns the
vessel, for the tick it waits for; obstacle reports from the generator, judged against its own field.

Nothing here touches the bus: the simulator's shell asks, counts the answer by reason, and
files only what is let in.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from fleet.core.params import Scenario
from fleet.wire.messages import Command, Obstacles
from world_sim.obstacles import Field


class Admission:
    """The simulator's checks on what arrives, and the counts of what they turned away.

    rejected: reason -> count (metrics.json `rejected`); a mismatch episode starts at the
    first tick whose reports differ from the simulator's own field and lasts while they do.
    """

    def __init__(self, scenario: Scenario, field: Field, generator: str) -> None:
        self.models = {v.id: v.model for v in scenario.vessels}
        self.field, self.generator = field, generator
        self.rejected: Counter[str] = Counter()
        self.mismatched: set[int] = set()  # ticks with a report that is not the true field
        self.episode = False

    def command(self, cmd: Command, k: int, live: set[str], newest: Command | None) -> bool:
        """Whether tick k's barrier takes `cmd` (the key's vessel is its sender: the bus checked)."""
        reason = self.command_fault(cmd, k, live, newest)
        if reason is not None:
            self.rejected[reason] += 1
        return reason is None

    def command_fault(self, cmd: Command, k: int, live: set[str], newest: Command | None) -> str | None:
        """Why a command is turned away, or None: owner, tick, duplicate, then actuator limits."""
        model = self.models.get(cmd.sender)
        if model is None:
            return "command_unknown_vessel"
        if cmd.sender not in live:
            return "command_not_live"
        if cmd.k != k:
            return "command_stale" if cmd.k < k else "command_early"
        if newest is not None and newest.k == cmd.k:
            return "command_duplicate"
        if not (np.isfinite(cmd.delta) and np.isfinite(cmd.n)) or np.shape(cmd.target) != (2,):
            return "command_not_finite"
        if abs(cmd.delta) > model.max_delta or not -model.astern_rpm <= cmd.n <= model.max_rpm:
            return "command_out_of_limits"
        return None

    def obstacles(self, report: Obstacles, t: float) -> bool:
        """Whether the barrier takes an obstacle report for lockstep (its content is never used);
        a report from the generator that differs from the field at t marks its tick."""
        if report.sender != self.generator:
            self.rejected["obstacles_sender"] += 1
            return False
        true = self.field.at(t)
        if report.ids != self.field.ids or report.circles.shape != true.shape or not np.array_equal(report.circles, true):
            self.rejected["obstacles_mismatch"] += 1
            self.mismatched.add(report.k)
        return True

    def mismatch_began(self, k: int) -> bool:
        """Whether tick k starts an episode of reports unlike the true field (one event each)."""
        bad = any(j <= k for j in self.mismatched)
        self.mismatched = {j for j in self.mismatched if j > k}
        began = bad and not self.episode
        self.episode = bad
        return began

"""A follower's one-way turn against its leader's course, and when to offer it a way to unwind.

Not in the paper. The control set holds each rudder candidate for the whole horizon within
one interval's rate of the last command (eq. 5), so a follower that has committed its
rudder to one side can only choose among turns to that side: when its sub-target swings
across its bow (the leader gathering way and turning at the start, a slot moving) it
sweeps on round a full circle, because every held candidate turns that way. This module
measures the turn as it develops, the follower's heading relative to its leader's course
(so a turn the formation makes, the leader circling an obstacle, is not one), one way, in
the sense of `fleet.core.metrics.turns` (a turn ends when the heading goes back more than
`SLACK`). Once it has swept `unwind_after` the decision also weighs every rudder step as a
ramp that keeps its rate (`fleet.core.model.steering_ramp`): the rudder unwinding towards
the other side at its rate limit is then a candidate, scored like any other. Measured
(docs/results.md, "Unwinding a follower's turn"): it does not stop a loop once begun (within
the horizon the circle often ends as near the slot), but the follower gets back to its slot
after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SLACK = math.radians(45.0)  # as fleet.core.metrics.LOOP_SLACK: a weave this wide does not end a turn


@dataclass(frozen=True)
class Turn:
    """The relative heading (rad, unwrapped) and the one-way turns to port and to starboard,
    each as (start, peak) in its own sense (starboard's negated); None: not measured yet."""

    heading: float | None = None
    port: tuple[float, float] = (0.0, 0.0)
    starboard: tuple[float, float] = (0.0, 0.0)

    @property
    def sweep(self) -> float:
        """The larger of the two one-way turns so far, rad."""
        if self.heading is None:
            return 0.0
        return max(self.port[1] - self.port[0], self.starboard[1] - self.starboard[0])


def _one_way(turn: tuple[float, float], h: float) -> tuple[float, float]:
    start, peak = turn
    if h < peak - SLACK or h < start:
        return h, h  # turned back: a new turn starts here
    return start, max(peak, h)


def update(turn: Turn, psi: float, course: float | None) -> Turn:
    """The turn after one more tick at heading psi (rad) with the leader's course (None: no
    leader known, or no slot to keep, the measure starts afresh)."""
    if course is None:
        return Turn()
    relative = psi - course
    if turn.heading is None:
        return Turn(relative, (relative, relative), (-relative, -relative))
    h = turn.heading + math.remainder(relative - turn.heading, math.tau)  # unwrapped
    return Turn(h, _one_way(turn.port, h), _one_way(turn.starboard, -h))


def unwinding(turn: Turn, after: float) -> bool:
    """Whether the decision should also weigh ramped rudder candidates: the turn has swept
    `after` rad (2 pi or more: never)."""
    return after < math.tau and turn.sweep >= after

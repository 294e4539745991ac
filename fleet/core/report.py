"""What a vessel tells its peers about itself at one tick: the one report type.

The agent publishes it, the bus carries it (`fleet.wire.messages` encodes it) and the
pilot reads it as received, so sender, codec and controller share a single definition.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class Report:
    """A vessel's pose, thruster and plan at tick k, sent at time t (s).

    x, y m; course rad; speed m/s; n r/min; plan: (J, 2) predicted positions every
    `plan_step` s from t.
    """

    sender: str
    k: int
    t: float
    role: str
    x: float
    y: float
    course: float
    speed: float
    n: float
    arrived: bool
    plan: np.ndarray
    plan_step: float


def usable(report: Report) -> bool:
    """Whether a peer's report can be used: finite numbers, a (J, 2) plan of J >= 2 points
    and a positive step (the bus validates what it delivers; the pilot never trusts it)."""
    plan = report.plan
    numbers = (report.t, report.x, report.y, report.course, report.speed, report.n, report.plan_step)
    if not isinstance(plan, np.ndarray) or plan.ndim != 2 or plan.shape[1] != 2 or len(plan) < 2:
        return False
    return bool(np.isfinite(plan).all()) and all(np.isfinite(numbers)) and report.plan_step > 0.0

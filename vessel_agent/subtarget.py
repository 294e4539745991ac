"""A follower's sub-target from one tick to the next: a filtered hazard, a PD gate with
hysteresis, and a bound on how far the sub-target moves beyond the leader (issue 10, item 2).

Each tick the paper's sub-target (eq. 15-18) is computed afresh from the leader's predicted
pose, the hazard B and the PD correction, and each of those can jump: B is read from the
instantaneous clearance (a circle coming into or leaving range moves the deformed slot by
tens of metres), the PD switches its correction of up to `max_correction` per axis on and
off at `hazard_gate`, and a leader whose plan flips between two ways round an obstacle
moves its predicted pose by as much. Measured before this module on Test one seed 5, Test
two and Test three: 5-15 % of a follower's ticks moved its sub-target more than 20 m beyond
the leader's own motion, up to 150 m in one tick (docs/results.md).

- `hazard`: B falls at once (a hazard is never acted on late) and rises at most
  `hazard_release` per second, so that a circle flickering at the edge of range does not
  flick the formation between its shapes.
- `gate`: the PD goes off below `hazard_gate` and on again only at `hazard_gate + gate_band`.
- `slew`: the sub-target moves, from one tick to the next, by the leader's own motion plus
  at most `target_slew` m/s; further only at the first tick and when the leader changes (a
  failover). The pilot does not bound the end slot (the leader has arrived: arrival is
  judged against it) or the leader's wake behind land (a choice of route, not noise; the
  bound starts afresh after it).

With `formation = "paper"` none of this applies (the pilot does not call it). Pure: no
bus, no clock; the memory is a frozen value the pilot keeps between ticks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Memory:
    """What the sub-target remembers between ticks (None: nothing yet)."""

    hazard: float | None = None  # the filtered B
    pd_on: bool = True  # the PD gate
    target: tuple[float, float] | None = None  # the sub-target last tick, m
    leader: tuple[float, float] | None = None  # the leader's position it was placed around, m
    leader_id: str = ""  # whose; another leader starts afresh
    t: float | None = None  # s, the tick


def hazard(raw: float, memory: Memory, t: float, release: float) -> float:
    """The filtered hazard: `raw` when it is lower than last tick's, else at most `release`
    per second above it (B in [0, 1])."""
    if memory.hazard is None or memory.t is None or raw <= memory.hazard:
        return raw
    return min(raw, memory.hazard + release * max(t - memory.t, 0.0))


def gate(b: float, memory: Memory, threshold: float, band: float) -> bool:
    """Whether the PD corrects this tick: off below `threshold`, on again at `threshold + band`."""
    return b >= (threshold if memory.pd_on else threshold + band)


def slew(target: tuple[float, float], leader: tuple[float, float], leader_id: str, memory: Memory, t: float, rate: float) -> tuple[float, float]:
    """The sub-target moved from last tick's by the leader's motion plus at most `rate` m/s
    towards `target` (m); `target` itself at the first tick or under another leader."""
    if memory.target is None or memory.leader is None or memory.t is None or leader_id != memory.leader_id:
        return target
    base = (memory.target[0] + leader[0] - memory.leader[0], memory.target[1] + leader[1] - memory.leader[1])
    dx, dy = target[0] - base[0], target[1] - base[1]
    gap, room = math.hypot(dx, dy), rate * max(t - memory.t, 0.0)
    if gap <= room:
        return target
    return (base[0] + dx * room / gap, base[1] + dy * room / gap)

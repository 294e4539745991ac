"""A way out of a wedge: a vessel stopped with land ahead backs out astern.

Not in the paper, whose thruster only drives ahead (n >= 0) and whose FCS-MPC, given only
forward candidates, stops a vessel that has sailed into a corner and leaves it there: a lone
leader started at (190, 930) heading 40 deg in the concave bay (scenarios/untuned/) crept
into the north-east corner and sat 3.6 m from the wall from t = 32 s to the end of a 150 s
run (docs/paper-notes.md, "A way out (astern)"). Here:

- **wedged**: not arrived, slower than `WEDGE_SPEED` for `WEDGE_HOLD` s on end, with a
  fixed circle's edge within `WEDGE_NEAR` and ahead (its nearest point within 75 deg of
  the bow), and more room astern than here;
- **backing**: thruster at the model's `-astern_rpm`, the rudder hard over one way or the
  other or amidships, whichever of the three, predicted astern (eq. 1-3), keeps clearest of
  land and ends with the bow towards open water (`backing_rudder`), until
  the vessel has `ESCAPE_CLEAR` of clearance, or `ESCAPE_TIME` s have passed, or (after the
  thruster has reversed) it is closer to land than when it began: then the FCS-MPC decides
  again, from further off and turned away.

Moving obstacles and peers are the MPC's; a vessel is only wedged against what does not
move. Numpy, the standard library and `fleet.core` only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleet.core.geometry import clearance
from fleet.core.model import PSI, X, Y, rollout
from fleet.core.params import VesselModel

WEDGE_SPEED = 0.3  # m/s: slower than this ...
WEDGE_HOLD = 10.0  # s: ... for this long on end ...
WEDGE_NEAR = 20.0  # m: ... with a fixed circle's edge this close, ahead (`AHEAD`): wedged
ESCAPE_CLEAR = 30.0  # m of clearance at which a backing vessel hands back to the MPC
ESCAPE_TIME = 40.0  # s: the longest a vessel backs at one go
OPEN_REACH = 60.0  # m: how far off the open bearing is judged
AHEAD = math.cos(math.radians(75.0))  # land within 75 deg of the bow is ahead
REVERSE_TIME = 8.0  # s: the thruster's reversal, after which backing towards land stops it


@dataclass(frozen=True)
class Wedge:
    """Between ticks: since when the vessel has been slow by land, and its backing."""

    slow_since: float | None = None
    backing_since: float | None = None
    start_clearance: float = 0.0  # m, when the backing began
    rudder: float = 0.0  # rad, the backing's rudder angle
    count: int = 0  # backings so far


def nearest(position: np.ndarray, circles: np.ndarray) -> tuple[float, np.ndarray]:
    """The least edge distance to the circles (M, 3) and the unit vector from the nearest
    circle's centre to `position`."""
    d = float(clearance(position, circles)[0])
    i = int(np.argmin(np.hypot(*(position[None, :] - circles[:, :2]).T) - circles[:, 2]))
    away = position - circles[i, :2]
    return d, away / max(float(np.hypot(*away)), 1e-9)


def wedged(state: np.ndarray, circles: np.ndarray) -> bool:
    """Whether land is within `WEDGE_NEAR`, ahead (`AHEAD`), with more room astern."""
    position = state[[X, Y]]
    d, away = nearest(position, circles)
    if d >= WEDGE_NEAR:
        return False
    bow = np.array([math.cos(state[PSI]), math.sin(state[PSI])])
    astern = float(clearance(position - WEDGE_NEAR * bow, circles)[0])
    return float(bow @ -away) > AHEAD and astern > d


def open_bearing(position: np.ndarray, circles: np.ndarray) -> float:
    """The bearing, rad, of the clearest of 16 points `OPEN_REACH` away: where the water opens."""
    angles = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    ring = position + OPEN_REACH * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return float(angles[int(np.argmax(clearance(ring, circles)))])


def backing_rudder(state: np.ndarray, circles: np.ndarray, p: VesselModel) -> float:
    """The rudder to back with: of five angles from hard over one way to the other, each held
    astern for `ESCAPE_TIME` (eq. 1-3), the one whose track ends clearest of the circles (up
    to `ESCAPE_CLEAR`) with the bow nearest the open bearing, never nearer land than now."""
    rudders = p.max_delta * np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    cmds = np.stack([rudders, np.full(len(rudders), -p.astern_rpm)], axis=1)
    track = rollout(state, cmds, p, ESCAPE_TIME, 1.0)  # (5, S+1, 9)
    edge = np.array([clearance(tr[:, [X, Y]], circles) for tr in track])  # (5, S+1)
    closer = edge.min(axis=1) < edge[0, 0] - 1.0  # the stern swings into land
    bow = np.cos(track[:, -1, PSI] - open_bearing(state[[X, Y]], circles))
    score = np.minimum(edge[:, -1], ESCAPE_CLEAR) / ESCAPE_CLEAR + 0.5 * bow - 2.0 * closer
    return float(rudders[int(np.argmax(score))])


def update(memory: Wedge, t: float, state: np.ndarray, speed: float, circles: np.ndarray, p: VesselModel) -> tuple[Wedge, tuple[float, float] | None]:
    """One tick: the new memory, and the backing command (delta rad, n r/min) or None when
    the MPC decides. circles: the fixed obstacles known (M, 3)."""
    if len(circles) == 0 or p.astern_rpm <= 0.0:
        return Wedge(count=memory.count), None
    position = state[[X, Y]]
    if memory.backing_since is not None:
        d = float(clearance(position, circles)[0])
        elapsed = t - memory.backing_since
        closer = elapsed >= REVERSE_TIME and d < memory.start_clearance
        if d >= ESCAPE_CLEAR or elapsed >= ESCAPE_TIME or closer:
            return Wedge(count=memory.count), None
        return memory, (memory.rudder, -p.astern_rpm)
    if speed >= WEDGE_SPEED or not wedged(state, circles):
        return Wedge(count=memory.count), None
    since = t if memory.slow_since is None else memory.slow_since
    if t - since < WEDGE_HOLD:
        return Wedge(slow_since=since, count=memory.count), None
    rudder = backing_rudder(state, circles, p)
    return Wedge(None, t, float(clearance(position, circles)[0]), rudder, memory.count + 1), (rudder, -p.astern_rpm)

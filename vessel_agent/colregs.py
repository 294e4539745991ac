"""The COLREGs term f6 (not in the paper): what each candidate owes the rules 13-17 against
target ships, the detected moving obstacles (formation peers are never targets).

For each target the situation and the risk come from the present states, once per
decision: the closest point of approach at constant velocities (`fleet.core.colregs.cpa`,
hull to the target's edge) gives the risk, rising linearly to 1 as the CPA distance falls
below `cpa_distance` and its time below `cpa_time` (0 once the two are opening), and
`fleet.core.colregs.classify` the situation. Each candidate's rollout then pays
`risk * violation`, with the violation in [0, 1]:

- **head-on** (rule 14: both turn to starboard, pass port to port): half for a course change
  to port (full at `turn_scale`), half for passing the target on own's starboard side;
- **give-way** (rules 15-16: keep out of the way, do not cross ahead): half for a turn to port,
  half for crossing ahead of the target's bow;
- **stand-on** and **overtaken** (rule 17 (a)): keep course and speed while the CPA is more
  than `act_time` away; a course change pays in full at `turn_scale`, a speed change of 30 %
  half. Closer than that, the target (which here never manoeuvres) has not given way and
  own must act (rule 17 (b)): only a turn to port pays (rule 17 (c));
- **overtaking** (rule 13: keep out of the way): a quarter for passing closer than
  `pass_distance`.

Where a candidate passes the target is judged at its closest approach: along the rollout,
or past its end at the end's velocity when that comes nearer (a 15 s rollout rarely
reaches the CPA of a crossing). The sides are smoothed over `SIDE_SCALE` metres, so that a
wider passage astern scores better than a narrow one. Courses are positive counter-clockwise
in the project's frame, so a turn to port is a positive change of heading.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.core import colregs
from fleet.core.model import PSI, U, V, X, Y
from fleet.core.params import Colregs

SIDE_SCALE = 20.0  # m: how sharply "ahead of the bow" and "on the starboard side" switch
SPEED_SCALE = 0.3  # a relative speed change that costs the stand-on vessel half a violation


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def situation(state: np.ndarray, target: np.ndarray, own_radius: float, s: Colregs) -> tuple[str, float, float]:
    """The situation against one target, its risk in [0, 1] and the time to the CPA, s.

    state: (9,) own; target: (5,) x, y, radius, vx, vy.
    """
    risk, t_cpa = risks(state, target[None, :], own_radius, s)
    return kind_of(state, target), float(risk[0]), float(t_cpa[0])


def kind_of(state: np.ndarray, target: np.ndarray) -> str:
    """`fleet.core.colregs.classify` of own (9,) against one target (5,)."""
    heading = float(state[PSI] + math.atan2(state[V], max(state[U], 1e-9)))
    own = (float(state[X]), float(state[Y]))
    return colregs.classify(own, heading, float(math.hypot(state[U], state[V])), (float(target[0]), float(target[1])), math.atan2(target[4], target[3]), float(math.hypot(target[3], target[4])))


def risks(state: np.ndarray, targets: np.ndarray, own_radius: float, s: Colregs) -> tuple[np.ndarray, np.ndarray]:
    """The risk (T,) in [0, 1] of every target ship and its time to CPA (T,) s, in one pass
    (`situation` does one target): 0 for a target that is opening, or slower than
    `fleet.core.colregs.MOVING`."""
    heading = float(state[PSI] + math.atan2(state[V], max(state[U], 1e-9)))
    own_vel = colregs.velocity(heading, float(math.hypot(state[U], state[V])))
    t_cpa, d_cpa = colregs.cpa(targets[:, :2] - state[[X, Y]], targets[:, 3:5] - own_vel)
    edge = d_cpa - targets[:, 2] - own_radius
    risk = np.clip(1.0 - edge / s.cpa_distance, 0.0, 1.0) * np.maximum(0.0, 1.0 - t_cpa / s.cpa_time)
    moving = np.hypot(targets[:, 3], targets[:, 4]) >= colregs.MOVING
    return np.where((t_cpa > 0.0) & moving, risk, 0.0), t_cpa


def passages(rollouts: np.ndarray, times: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each candidate passes each target: at its closest approach, target minus own
    position (M, K, 2) m, own's heading there (M, K) rad, and the centre distance (M, K) m.

    rollouts: (K, S+1, 9); times: (S+1,) s; targets: (M, 5) at constant velocity.
    """
    xs, ys = rollouts[:, :, X], rollouts[:, :, Y]  # (K, S+1)
    tx = targets[:, None, 0] + times[None, :] * targets[:, None, 3]  # (M, S+1)
    ty = targets[:, None, 1] + times[None, :] * targets[:, None, 4]
    dx = tx[:, None, :] - xs[None, :, :]  # (M, K, S+1)
    dy = ty[:, None, :] - ys[None, :, :]
    d2 = dx * dx + dy * dy
    nearest = d2.argmin(axis=2)  # (M, K)
    m_idx, k_idx = np.indices(nearest.shape)
    at = np.stack([dx[m_idx, k_idx, nearest], dy[m_idx, k_idx, nearest]], axis=2)
    heading = rollouts[k_idx, nearest, PSI]
    closest = np.sqrt(d2[m_idx, k_idx, nearest])
    # past the rollout's end, at the end's velocity over ground
    end = rollouts[:, -1]
    course = end[:, PSI] + np.arctan2(end[:, V], np.maximum(end[:, U], 1e-9))
    speed = np.hypot(end[:, U], end[:, V])
    own_vel = np.stack([speed * np.cos(course), speed * np.sin(course)], axis=1)  # (K, 2)
    rel_end = np.stack([dx[:, :, -1], dy[:, :, -1]], axis=2)  # (M, K, 2)
    rel_vel = targets[:, None, 3:5] - own_vel[None, :, :]
    t_x, d_x = colregs.cpa(rel_end, rel_vel)
    later = (t_x > 0.0) & (d_x < closest)
    at = np.where(later[..., None], rel_end + rel_vel * t_x[..., None], at)
    heading = np.where(later, course[None, :], heading)
    return at, heading, np.where(later, d_x, closest)


def violation(
    kind: str, t_cpa: float, rollouts: np.ndarray, target: np.ndarray, own_radius: float, s: Colregs, passed: tuple[np.ndarray, ...] | None
) -> np.ndarray:
    """How far each candidate breaks the rule of `kind` against one target: (K,) in [0, 1].

    passed: this target's row of `passages` (at (K, 2), heading (K,), distance (K,)),
    needed for head-on, give-way and overtaking."""
    start = rollouts[0, 0]
    turn = _wrap(rollouts[:, -1, PSI] - start[PSI])  # + to port
    port = np.minimum(np.maximum(turn / s.turn_scale, 0.0), 1.0)
    if kind in (colregs.STAND_ON, colregs.OVERTAKEN):
        if t_cpa <= s.act_time:
            return port
        v0 = max(float(math.hypot(start[U], start[V])), 1.0)
        dv = np.abs(np.hypot(rollouts[:, -1, U], rollouts[:, -1, V]) - v0) / v0
        return np.minimum(1.0, np.clip(np.abs(turn) / s.turn_scale, 0.0, 1.0) + 0.5 * np.clip(dv / SPEED_SCALE, 0.0, 1.0))
    if passed is None:
        return np.zeros(len(rollouts))
    at, heading, dist = passed
    if kind == colregs.OVERTAKING:
        edge = dist - float(target[2]) - own_radius
        return 0.25 * np.clip(1.0 - edge / max(s.pass_distance, 1e-9), 0.0, 1.0)
    if kind == colregs.HEAD_ON:
        # the target's side of own's bow at the passage: + is port (counter-clockwise)
        side = np.cos(heading) * at[:, 1] - np.sin(heading) * at[:, 0]
        return 0.5 * port + 0.5 * 0.5 * (1.0 - np.tanh(side / SIDE_SCALE))
    if kind == colregs.GIVE_WAY:
        bow = target[3:5] / max(float(np.hypot(target[3], target[4])), 1e-9)
        ahead = -(at @ bow)  # own minus target, along the target's course: + is ahead of its bow
        return 0.5 * port + 0.5 * 0.5 * (1.0 + np.tanh(ahead / SIDE_SCALE))
    return np.zeros(len(rollouts))


PASSING = (colregs.HEAD_ON, colregs.GIVE_WAY, colregs.OVERTAKING)  # the situations judged by the passage


def score(rollouts: np.ndarray, times: np.ndarray, targets: np.ndarray, own_radius: float, s: Colregs) -> np.ndarray:
    """f6 = 1 - sum over targets of risk * violation: (K,), greater is better, 1 with no risk.

    rollouts: (K, S+1, 9); times: (S+1,) s; targets: (T, 5) x, y, radius, vx, vy now.
    """
    out = np.ones(len(rollouts))
    if len(targets) == 0:
        return out
    risk, t_cpa = risks(rollouts[0, 0], targets, own_radius, s)
    judged = []
    for i in np.flatnonzero(risk > 0.0):
        kind = kind_of(rollouts[0, 0], targets[i])
        if kind != colregs.NONE:
            judged.append((targets[i], kind, float(risk[i]), float(t_cpa[i])))
    passing = [j for j in judged if j[1] in PASSING]
    rows = passages(rollouts, times, np.array([j[0] for j in passing])) if passing else None
    row = 0
    for target, kind, risk, t_cpa in judged:
        passed = None
        if kind in PASSING and rows is not None:
            passed = (rows[0][row], rows[1][row], rows[2][row])
            row += 1
        out -= risk * violation(kind, t_cpa, rollouts, target, own_radius, s, passed)
    return out

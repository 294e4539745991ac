"""The COLREGs term f6 (not in the paper): what each candidate owes the rules 13-17 against
target ships, the detected moving obstacles (formation peers are never targets).

Each vessel remembers, for every target ship it tracks (`Encounter`, matched from tick to
tick by where the target should be now), the situation (`fleet.core.colregs.classify`) and
its own course and speed when it first detected it: the rules apply to the situation as it
arose, not to the one a manoeuvre leads to, and "a course change" means one from the course
held then. The risk comes from the present states, once per decision: the closest point of
approach at constant velocities (`fleet.core.colregs.cpa`, hull to the target's edge),
rising linearly to 1 as the CPA distance falls below `cpa_distance` and its time below
`cpa_time`; 0 once the two are opening. Each candidate's rollout then pays
`risk * violation`, the violation in [0, 1], its end course and speed against the
remembered ones:

- **head-on** (rule 14: both turn to starboard, pass port to port): 0.3 for a course change
  to port (in full at `turn_scale`), 0.5 for less than `alter` to starboard, 0.2 for passing
  the target on own's starboard side;
- **give-way** (rules 15-16: early and substantial action, do not cross ahead): 0.3 for a
  turn to port, 0.4 for less than `alter` to starboard (a slow-down by `slow` makes up
  half of it), 0.3 for crossing ahead of the target's bow, 0.2 for speeding up by `slow`;
- **stand-on** and **overtaken** (rule 17 (a)): a course change pays in full at `alter`,
  a speed change half at `slow`, while the target is farther than `act_range` and the CPA
  more than `act_time` away. Nearer, the target (which here never manoeuvres) has not given
  way and own must act (rule 17 (b)): only a turn to port pays (rule 17 (c));
- **overtaking** (rule 13: keep out of the way): up to 0.25 for passing closer than
  `pass_distance`.

Where a candidate passes the target is judged at its closest approach: along the rollout,
or past its end at the end's velocity when that comes nearer (a 15 s rollout rarely
reaches the CPA of a crossing). The sides are smoothed over `SIDE_SCALE` metres, so that a
wider passage astern scores better than a narrow one. Courses are positive counter-clockwise
in the project's frame, so a turn to port is a positive change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleet.core import colregs, kernels
from fleet.core.model import PSI, U, V, X, Y
from fleet.core.params import Colregs

SIDE_SCALE = 20.0  # m: how sharply "ahead of the bow" and "on the starboard side" switch
MATCH = 15.0  # m: a target found this near where a remembered one should be is that one
AIM_BEYOND = 500.0  # m: a follower holding course aims this far past its held track's end
PASSING = (colregs.HEAD_ON, colregs.GIVE_WAY, colregs.OVERTAKING)  # the situations judged by the passage


@dataclass(frozen=True)
class Encounter:
    """A target ship as one vessel remembers it: where it was at `t` and its velocity, the
    situation then first detected, and own's course (rad) and speed (m/s) at that moment."""

    x: float
    y: float
    vx: float
    vy: float
    t: float
    kind: str
    course: float
    speed: float


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def own_motion(state: np.ndarray) -> tuple[float, float]:
    """Own course (heading plus drift angle, rad) and speed (m/s) from a state (9,)."""
    return float(state[PSI] + math.atan2(state[V], max(state[U], 1e-9))), float(math.hypot(state[U], state[V]))


def kind_of(state: np.ndarray, target: np.ndarray) -> str:
    """`fleet.core.colregs.classify` of own (9,) against one target (5,) now."""
    heading, speed = own_motion(state)
    where = (float(target[0]), float(target[1]))
    return colregs.classify((float(state[X]), float(state[Y])), heading, speed, where, math.atan2(target[4], target[3]), float(math.hypot(target[3], target[4])))


def remember(known: tuple[Encounter, ...], targets: np.ndarray, state: np.ndarray, t: float) -> tuple[Encounter, ...]:
    """Every target ship of this tick (T, 5) as an `Encounter`, in order: a remembered one
    where the target is within `MATCH` of where that one should be now (its situation and
    own's course and speed kept), else a new one classified now."""
    out = []
    for row in targets:
        best, gap = None, MATCH
        for e in known:
            d = math.hypot(e.x + e.vx * (t - e.t) - row[0], e.y + e.vy * (t - e.t) - row[1])
            if d < gap:
                best, gap = e, d
        vx, vy = float(row[3]), float(row[4])
        if best is None:
            course, speed = own_motion(state)
            out.append(Encounter(float(row[0]), float(row[1]), vx, vy, t, kind_of(state, row), course, speed))
        else:
            out.append(Encounter(float(row[0]), float(row[1]), vx, vy, t, best.kind, best.course, best.speed))
    return tuple(out)


def situation(state: np.ndarray, target: np.ndarray, own_radius: float, s: Colregs) -> tuple[str, float, float]:
    """The situation against one target now, its risk in [0, 1] and the time to the CPA, s.

    state: (9,) own; target: (5,) x, y, radius, vx, vy.
    """
    risk, t_cpa = risks(state, target[None, :], own_radius, s)
    return kind_of(state, target), float(risk[0]), float(t_cpa[0])


def risks(state: np.ndarray, targets: np.ndarray, own_radius: float, s: Colregs) -> tuple[np.ndarray, np.ndarray]:
    """The risk (T,) in [0, 1] of every target ship and its time to CPA (T,) s, in one pass:
    0 for a target that is opening, or slower than `fleet.core.colregs.MOVING`."""
    heading, speed = own_motion(state)
    t_cpa, d_cpa = colregs.cpa(targets[:, :2] - state[[X, Y]], targets[:, 3:5] - colregs.velocity(heading, speed))
    edge = d_cpa - targets[:, 2] - own_radius
    risk = np.clip(1.0 - edge / s.cpa_distance, 0.0, 1.0) * np.maximum(0.0, 1.0 - t_cpa / s.cpa_time)
    moving = np.hypot(targets[:, 3], targets[:, 4]) >= colregs.MOVING
    return np.where((t_cpa > 0.0) & moving, risk, 0.0), t_cpa


def _closest_numpy(xs: np.ndarray, ys: np.ndarray, psi: np.ndarray, times: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closest approach along the rollouts in numpy: the reference for
    `fleet.core.kernels.closest_passage` (same arguments and results)."""
    tx = targets[:, None, 0] + times[None, :] * targets[:, None, 3]  # (M, S+1)
    ty = targets[:, None, 1] + times[None, :] * targets[:, None, 4]
    dx = tx[:, None, :] - xs[None, :, :]  # (M, K, S+1)
    dy = ty[:, None, :] - ys[None, :, :]
    d2 = dx * dx + dy * dy
    m_count, k_count, s_total = d2.shape
    nearest = d2.argmin(axis=2).ravel()  # (M K,)
    flat = nearest + s_total * np.arange(m_count * k_count)  # into the (M, K, S+1) arrays, raveled
    at = np.stack([dx.ravel()[flat], dy.ravel()[flat]], axis=1).reshape(m_count, k_count, 2)
    own = nearest + s_total * np.tile(np.arange(k_count), m_count)  # into (K, S+1), raveled
    heading = np.ascontiguousarray(psi).ravel()[own].reshape(m_count, k_count)
    return at, heading, np.sqrt(d2.ravel()[flat]).reshape(m_count, k_count)


def passages(rollouts: np.ndarray, times: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each candidate passes each target: at its closest approach, target minus own
    position (M, K, 2) m, own's heading there (M, K) rad, and the centre distance (M, K) m.

    rollouts: (K, S+1, 9); times: (S+1,) s; targets: (M, 5) at constant velocity.
    """
    xs, ys, psi = (np.ascontiguousarray(rollouts[:, :, i]) for i in (X, Y, PSI))
    scan = kernels.closest_passage if kernels.AVAILABLE else _closest_numpy
    at, heading, closest = scan(xs, ys, psi, np.ascontiguousarray(times, dtype=float), np.ascontiguousarray(targets, dtype=float))
    # past the rollout's end, at the end's velocity over ground
    end = rollouts[:, -1]
    course = end[:, PSI] + np.arctan2(end[:, V], np.maximum(end[:, U], 1e-9))
    speed = np.hypot(end[:, U], end[:, V])
    own_vel = np.stack([speed * np.cos(course), speed * np.sin(course)], axis=1)  # (K, 2)
    end_time = float(times[-1])
    rel_end = np.stack(
        [targets[:, None, 0] + end_time * targets[:, None, 3] - xs[None, :, -1], targets[:, None, 1] + end_time * targets[:, None, 4] - ys[None, :, -1]],
        axis=2,
    )  # (M, K, 2)
    rel_vel = targets[:, None, 3:5] - own_vel[None, :, :]
    t_x, d_x = colregs.cpa(rel_end, rel_vel)
    later = (t_x > 0.0) & (d_x < closest)
    at = np.where(later[..., None], rel_end + rel_vel * t_x[..., None], at)
    heading = np.where(later, course[None, :], heading)
    return at, heading, np.where(later, d_x, closest)


@dataclass(frozen=True)
class Ends:
    """What every violation reads of the candidates' ends, computed once per decision."""

    course: np.ndarray  # (K,) rad, heading plus drift angle
    speed: np.ndarray  # (K,) m/s

    @classmethod
    def of(cls, rollouts: np.ndarray) -> Ends:
        end = rollouts[:, -1]
        return cls(end[:, PSI] + np.arctan2(end[:, V], np.maximum(end[:, U], 1e-9)), np.hypot(end[:, U], end[:, V]))


def violation(e: Encounter, target: np.ndarray, ends: Ends, critical: bool, own_radius: float, s: Colregs, passed: tuple[np.ndarray, ...] | None) -> np.ndarray:
    """How far each candidate breaks the rule of `e.kind` against one target: (K,) in [0, 1].

    critical: the stand-on vessel must act now (rule 17 (b)); passed: this target's row of
    `passages` (at (K, 2), heading (K,), distance (K,)), for head-on, give-way and overtaking."""
    turn = _wrap(ends.course - e.course)  # + to port, from own's course at detection
    port = np.minimum(np.maximum(turn / s.turn_scale, 0.0), 1.0)
    starboard = np.minimum(np.maximum(-turn / s.alter, 0.0), 1.0)  # 1: a clear turn to starboard
    change = (ends.speed - e.speed) / max(e.speed, 1.0)  # + faster
    if e.kind in (colregs.STAND_ON, colregs.OVERTAKEN):
        if critical:
            return port
        return np.minimum(1.0, np.minimum(np.abs(turn) / s.alter, 1.0) + 0.5 * np.minimum(np.abs(change) / s.slow, 1.0))
    if passed is None:
        return np.zeros(len(turn))
    at, heading, dist = passed
    if e.kind == colregs.OVERTAKING:
        edge = dist - float(target[2]) - own_radius
        return 0.25 * np.clip(1.0 - edge / max(s.pass_distance, 1e-9), 0.0, 1.0)
    if e.kind == colregs.HEAD_ON:
        # the target's side of own's bow at the passage: + is port (counter-clockwise)
        side = np.cos(heading) * at[:, 1] - np.sin(heading) * at[:, 0]
        return 0.3 * port + 0.5 * (1.0 - starboard) + 0.2 * 0.5 * (1.0 - np.tanh(side / SIDE_SCALE))
    if e.kind == colregs.GIVE_WAY:
        bow = target[3:5] / max(float(np.hypot(target[3], target[4])), 1e-9)
        ahead = -(at @ bow)  # own minus target, along the target's course: + is ahead of its bow
        # a slow-down counts half: it builds up over the surge time constant (4 s), so it is
        # seldom clear early, and a turn is the more readily apparent action (rule 8 (b))
        action = np.maximum(starboard, 0.5 * np.minimum(np.maximum(-change / s.slow, 0.0), 1.0))
        faster = np.minimum(np.maximum(change / s.slow, 0.0), 1.0)
        return np.minimum(1.0, 0.3 * port + 0.4 * (1.0 - action) + 0.3 * 0.5 * (1.0 + np.tanh(ahead / SIDE_SCALE)) + 0.2 * faster)
    return np.zeros(len(turn))


def holding(known: tuple[Encounter, ...], targets: np.ndarray, state: np.ndarray, own_radius: float, s: Colregs) -> Encounter | None:
    """The stand-on duty own keeps course and speed for now (rule 17 (a) (i)): the target of
    greatest risk, when own stands on for it (stand-on or overtaken) and it is not yet near
    enough to act for (`act_range`, `act_time`); None otherwise. A lesser risk that asks own
    to keep out of the way (a target passing farther off) is left to f6 alone."""
    if not any(e.kind in (colregs.STAND_ON, colregs.OVERTAKEN) for e in known):
        return None
    risk, t_cpa = risks(state, targets, own_radius, s)
    i = int(np.argmax(risk))
    if risk[i] <= 0.0 or known[i].kind not in (colregs.STAND_ON, colregs.OVERTAKEN):
        return None
    if math.hypot(targets[i, 0] - state[X], targets[i, 1] - state[Y]) < s.act_range or t_cpa[i] < s.act_time:
        return None
    return known[i]


def hold(
    ships: tuple[np.ndarray, tuple[Encounter, ...]], state: np.ndarray, own_radius: float, s: Colregs, horizon: float, aim: np.ndarray, reference: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A follower's aim (2,) and reference track (S+1, 2) over `horizon` s; while it holds for
    a stand-on duty (`holding`), its own course and speed of then instead of its slot's: a
    follower is a vessel of its own to a target ship, and a slot that moves as the leader
    acts (or gives way) would take it off the course the rule tells it to keep."""
    e = holding(ships[1], ships[0], state, own_radius, s)
    if e is None:
        return aim, reference
    way = np.array([math.cos(e.course), math.sin(e.course)])
    along = np.linspace(0.0, e.speed * horizon, len(reference))[:, None]
    return state[[X, Y]] + way * (e.speed * horizon + AIM_BEYOND), state[[X, Y]] + along * way


def score(
    rollouts: np.ndarray, times: np.ndarray, targets: np.ndarray, own_radius: float, s: Colregs, known: tuple[Encounter, ...] | None = None
) -> np.ndarray:
    """f6 = 1 - sum over targets of risk * violation: (K,), greater is better, 1 with no risk.

    rollouts: (K, S+1, 9); times: (S+1,) s; targets: (T, 5) x, y, radius, vx, vy now;
    known: the vessel's `Encounter` of each target, in order, or None (each classified now,
    against own's present course and speed).
    """
    out = np.ones(len(rollouts))
    if len(targets) == 0:
        return out
    state = rollouts[0, 0]
    risk, t_cpa = risks(state, targets, own_radius, s)
    if not (risk > 0.0).any():
        return out
    known = known if known is not None else remember((), targets, state, 0.0)
    judged = [i for i in np.flatnonzero(risk > 0.0) if known[i].kind != colregs.NONE]
    passing = [i for i in judged if known[i].kind in PASSING]
    rows = passages(rollouts, times, targets[passing]) if passing else None
    ends = Ends.of(rollouts)
    for i in judged:
        passed = None
        if rows is not None and i in passing:
            j = passing.index(i)
            passed = (rows[0][j], rows[1][j], rows[2][j])
        centres = math.hypot(targets[i, 0] - state[X], targets[i, 1] - state[Y])
        critical = centres < s.act_range or t_cpa[i] < s.act_time
        out -= risk[i] * violation(known[i], targets[i], ends, critical, own_radius, s, passed)
    return out

"""Encounter evaluation after a run: every pair's CPA, rank, COLREGs situation and compliance.

Read from the true tracks only (the rows of timeseries.csv for vessels, the scenario's
straight lines for target ships, i.e. ``[[obstacles.dynamic]]`` movers); nothing here
changes a run. Parameters are the scenario's ``[evaluation]`` (`fleet.core.params.Evaluation`).

Pairs: every vessel against every target ship it detected, and every two vessels that came
within the encounter clearance of each other.

- **CPA**: the least centre distance over the run, between ticks by linear interpolation
  (`colregs.cpa` on each tick interval, the relative velocity constant within it); its time,
  each party's position then, and the CPA predicted at first detection from the two
  velocities then (`colregs.cpa`).
- **Clearance**: the CPA distance less each party's size (a vessel's half length, a target's
  radius). Below 0 is the simulator's collision for both kinds of pair.
- **Rank** by clearance: ``collision`` (< `collision`, 0 m), ``near miss`` (< `near_miss`,
  10 m), ``encounter`` (< `encounter`, 100 m), else ``clear``.
- **Situation** (`colregs.classify`) at first detection: the first tick the centres are
  within the controller's `detection_range`, own's course (heading plus drift angle) and
  speed against the other's.
- **Compliance** with rules 13-17, for a vessel against a target ship it met (rank not
  clear) in a situation: judged from own's track between detection and CPA, against its
  course and speed at detection. A *clear action* is a course change of at least `alter`
  (15 deg) or a speed drop of at least `slow` (25 %); *early* means the range (centres) was
  still at least `action_range` (150 m) when it was made. Every situation also needs the
  pair kept out of near-miss clearance (rules 8(d), 16: "keep well clear").

  - head-on (14): the first course change is to starboard, and early;
  - give-way (15, 16): the first clear action is a starboard turn or a slow-down, early, and
    own does not cross ahead of the target (it crosses the target's course line astern of it);
  - stand-on (17): course and speed kept (no clear action) while the range is above
    `action_range`; after that, action is allowed but not a turn to port (17(c)). A first
    clear action that own's duty to keep out of the way of another target ship asks for
    (a starboard turn, or giving way a slow-down), while that duty lasts, is no breach: rule
    17 (a) (i) is a two-vessel rule, and rules 14-16 come first (docs/spec.md, "Encounters");
  - overtaken (17 via 13): course and speed kept above `action_range`, as stand-on, any side after;
  - overtaking (13): keep out of the way, either side: the near-miss condition alone.

  Vessels of one formation are not judged (``compliant`` null): they share predicted
  tracks and keep slots on purpose; rules 13-17 govern vessels that do not coordinate. Their
  CPA and rank are kept, so that a near miss inside the formation still counts.

Only numpy, the standard library and the core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleet.core import colregs
from fleet.core.metrics import COLUMNS
from fleet.core.params import Evaluation, Scenario

COLLISION, NEAR_MISS, ENCOUNTER, CLEAR = "collision", "near miss", "encounter", "clear"
RANKS = (COLLISION, NEAR_MISS, ENCOUNTER, CLEAR)
VESSEL, TARGET = "vessel", "target"


@dataclass(frozen=True)
class Track:
    """One party's path at the run's ticks: t, x, y (m), course (rad, project frame), speed (m/s),
    each (T,); size, m: what its clearance is measured from (half a vessel's length, a target's radius)."""

    name: str
    kind: str  # VESSEL | TARGET
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    course: np.ndarray
    speed: np.ndarray
    size: float

    def xy(self) -> np.ndarray:
        return np.stack([self.x, self.y], axis=-1)


def tracks(scenario: Scenario, rows: list[tuple]) -> list[Track]:
    """Every vessel's track from the recorded rows, then every target ship's over the same ticks."""
    col = {name: i for i, name in enumerate(COLUMNS)}
    times = np.array(sorted({r[0] for r in rows}), dtype=float)
    out = []
    for v in scenario.vessels:
        a = np.full((len(times), 5), np.nan)
        mine = [r for r in rows if r[1] == v.id]
        idx = np.searchsorted(times, [r[0] for r in mine])
        a[idx] = [[r[col[c]] for c in ("x", "y", "psi_deg", "u", "v")] for r in mine] if mine else np.zeros((0, 5))
        drift = np.arctan2(a[:, 4], a[:, 3])
        course = np.radians(a[:, 2]) + np.where(np.hypot(a[:, 3], a[:, 4]) > 1e-9, drift, 0.0)
        out.append(Track(v.id, VESSEL, times, a[:, 0], a[:, 1], course, np.hypot(a[:, 3], a[:, 4]), v.model.length / 2.0))
    for m in scenario.dynamic:
        vx, vy = m.speed * math.cos(m.heading), m.speed * math.sin(m.heading)
        ones = np.ones(len(times))
        out.append(
            Track(
                m.id, TARGET, times, m.start[0] + vx * times, m.start[1] + vy * times, m.heading * ones, m.speed * ones, m.radius
            )
        )
    return out


def closest(a: Track, b: Track) -> tuple[float, float, int]:
    """The least centre distance of two tracks over the run, interpolating linearly between ticks:
    (t_cpa s, distance m, the index of the tick interval it falls in)."""
    rel = b.xy() - a.xy()
    if len(rel) < 2:
        return (float(a.t[0]), float(np.hypot(*rel[0])), 0) if len(rel) else (0.0, math.inf, 0)
    dt = np.diff(a.t)
    w = np.diff(rel, axis=0) / dt[:, None]
    t_seg, _ = colregs.cpa(rel[:-1], w)
    t_seg = np.minimum(t_seg, dt)
    near = rel[:-1] + w * t_seg[:, None]
    d = np.hypot(near[:, 0], near[:, 1])
    d = np.where(np.isfinite(d), d, np.inf)
    k = int(np.argmin(d))
    return float(a.t[k] + t_seg[k]), float(d[k]), k


def rank(clearance: float, ev: Evaluation) -> str:
    """The pair's rank by its clearance at CPA, m."""
    if clearance < ev.collision:
        return COLLISION
    if clearance < ev.near_miss:
        return NEAR_MISS
    if clearance < ev.encounter:
        return ENCOUNTER
    return CLEAR


def at(track: Track, t: float) -> tuple[float, float]:
    """A track's position at time t, linearly between ticks."""
    return float(np.interp(t, track.t, track.x)), float(np.interp(t, track.t, track.y))


def _turns(own: Track, k0: int) -> tuple[np.ndarray, np.ndarray]:
    """From tick k0 on: the course change to starboard (rad, > 0 starboard) and the speed drop
    as a share of the speed at k0 (> 0 slower), each (T - k0,)."""
    d = own.course[k0:] - own.course[k0]
    to_starboard = -((d + math.pi) % (2.0 * math.pi) - math.pi)  # the frame turns counter-clockwise
    base = own.speed[k0]
    drop = 1.0 - own.speed[k0:] / base if base > colregs.MOVING else np.zeros(len(d))
    return to_starboard, drop


def first_action(own: Track, k0: int, k1: int, ev: Evaluation, turns_only: bool = False) -> tuple[int | None, str | None]:
    """The first tick in [k0, k1] of a clear action and what it was: "starboard", "port", "slow"
    (a speed drop) or "fast" (a speed rise as large); (None, None) when there is none."""
    turn, drop = _turns(own, k0)
    for i in range(0, k1 - k0 + 1):
        if abs(turn[i]) >= ev.alter:
            return k0 + i, "starboard" if turn[i] > 0 else "port"
        if not turns_only and abs(drop[i]) >= ev.slow:
            return k0 + i, "slow" if drop[i] > 0 else "fast"
    return None, None


def crossed_ahead(own: Track, target: Track, k0: int) -> bool:
    """Whether own, after tick k0, first crosses the target's course line ahead of the target."""
    rel = own.xy()[k0:] - target.xy()[k0:]
    c, s = np.cos(target.course[k0:]), np.sin(target.course[k0:])
    side = c * rel[:, 1] - s * rel[:, 0]  # > 0: own is to the target's port (left)
    flips = np.nonzero(np.sign(side[:-1]) * np.sign(side[1:]) < 0)[0]
    if len(flips) == 0:
        return False
    i = int(flips[0]) + 1
    return bool(c[i] * rel[i, 0] + s[i] * rel[i, 1] > 0.0)


# What a duty to keep out of the way asks of own (rules 14, 15-16): the first clear action
# these may be, so that the same action towards a second target is not a stand-on breach.
STANDING = (colregs.STAND_ON, colregs.OVERTAKEN)
DUTY_ACTIONS = {colregs.HEAD_ON: ("starboard",), colregs.GIVE_WAY: ("starboard", "slow")}


@dataclass(frozen=True)
class Duty:
    """Own's duty to act for another target ship, from its detection to its CPA (s)."""

    other: str
    start: float
    end: float
    actions: tuple[str, ...]


def judge(
    own: Track, target: Track, k0: int, t_cpa: float, situation: str, ranked: str, ev: Evaluation, duties: tuple[Duty, ...] = ()
) -> tuple[bool, str]:
    """Did own comply with rules 13-17 against the target (module docstring)? (verdict, why).

    duties: own's duties to keep out of the way of other target ships; a stand-on or
    overtaken vessel's early action is the one such a duty asks for while it lasts (a
    starboard turn, or giving way a slow-down) is no breach of rule 17 (docs/spec.md)."""
    if ranked in (COLLISION, NEAR_MISS):
        return False, f"did not keep clear ({ranked})"
    k1 = max(k0, int(np.searchsorted(own.t, t_cpa, side="right")) - 1)
    dist = np.hypot(*(own.xy() - target.xy()).T)
    if situation == colregs.OVERTAKING:
        return True, "kept out of the way"
    if situation in (colregs.STAND_ON, colregs.OVERTAKEN):
        k, kind = first_action(own, k0, k1, ev)
        why = "held course and speed"
        if k is not None and dist[k] > ev.action_range:
            duty = next((d for d in duties if d.start <= own.t[k] <= d.end and kind in d.actions), None)
            if duty is None:
                return False, f"did not hold course and speed ({kind} at {dist[k]:.0f} m)"
            why = f"held course and speed but for its duty to {duty.other} ({kind} at {dist[k]:.0f} m)"
        if situation == colregs.STAND_ON:
            k, kind = first_action(own, k0, k1, ev, turns_only=True)
            if kind == "port":
                return False, f"turned to port for a vessel on its port side (at {dist[k]:.0f} m)"
        return True, why
    k, kind = first_action(own, k0, k1, ev, turns_only=situation == colregs.HEAD_ON)
    if k is None:
        return False, "no clear action before CPA"
    if kind not in ("starboard", "slow"):
        return False, f"first action {kind} (at {dist[k]:.0f} m)"
    if dist[k] < ev.action_range:
        return False, f"late: {kind} at {dist[k]:.0f} m"
    if situation == colregs.GIVE_WAY and crossed_ahead(own, target, k0):
        return False, "crossed ahead"
    return True, f"{kind} at {dist[k]:.0f} m"


def pair(own: Track, other: Track, detection_range: float, ev: Evaluation, duties: tuple[Duty, ...] = ()) -> dict | None:
    """One pair's record for metrics.json, or None when it is left out (a target never detected,
    vessels that never came within the encounter clearance). duties: own's to other target
    ships (`judge`)."""
    t_cpa, d_cpa, _ = closest(own, other)
    clearance = d_cpa - own.size - other.size
    ranked = rank(clearance, ev)
    dist = np.hypot(own.x - other.x, own.y - other.y)
    seen = np.nonzero(dist <= detection_range)[0]
    if (other.kind == TARGET and len(seen) == 0) or (other.kind == VESSEL and ranked == CLEAR):
        return None
    record: dict = {"own": own.name, "other": other.name, "kind": other.kind, "detected": None, "situation": colregs.NONE}
    if len(seen):
        k0 = int(seen[0])
        mine = (float(own.x[k0]), float(own.y[k0]))
        theirs = (float(other.x[k0]), float(other.y[k0]))
        record["detected"] = float(own.t[k0])
        record["situation"] = colregs.classify(
            mine, float(own.course[k0]), float(own.speed[k0]), theirs, float(other.course[k0]), float(other.speed[k0])
        )
        w = colregs.velocity(float(other.course[k0]), float(other.speed[k0])) - colregs.velocity(
            float(own.course[k0]), float(own.speed[k0])
        )
        t_pred, d_pred = colregs.cpa(np.subtract(theirs, mine), w)
    ox, oy = at(own, t_cpa)
    tx, ty = at(other, t_cpa)
    record["cpa"] = {
        "t": round(t_cpa, 3),
        "distance": round(d_cpa, 3),
        "clearance": round(clearance, 3),
        "own_xy": [round(ox, 2), round(oy, 2)],
        "other_xy": [round(tx, 2), round(ty, 2)],
    }
    if len(seen):
        record["cpa"]["predicted"] = {"t": round(float(t_pred) + record["detected"], 3), "distance": round(float(d_pred), 3)}
    record["rank"] = ranked
    record["compliant"], record["why"] = None, None
    if other.kind == VESSEL:
        record["why"] = "same formation: not judged"
    elif ranked == CLEAR:
        record["why"] = "no encounter"
    elif record["situation"] == colregs.NONE:
        record["why"] = "no rule applies"
    else:
        record["compliant"], record["why"] = judge(own, other, int(seen[0]), t_cpa, record["situation"], ranked, ev, duties)
    return record


def duties_of(records: list[dict]) -> tuple[Duty, ...]:
    """Every duty to keep out of the way among one vessel's judged records of target ships."""
    return tuple(
        Duty(r["other"], float(r["detected"]), float(r["cpa"]["t"]), DUTY_ACTIONS[r["situation"]])
        for r in records
        if r["kind"] == TARGET and r["compliant"] is not None and r["situation"] in DUTY_ACTIONS
    )


def evaluate(scenario: Scenario, rows: list[tuple]) -> tuple[list[dict], dict]:
    """metrics.json's ``encounters`` (one record per pair kept) and ``colregs`` (the counts)."""
    if not rows:
        return [], summary([])
    ev, d_a = scenario.evaluation, scenario.controller.detection_range
    every = tracks(scenario, rows)
    vessels = [t for t in every if t.kind == VESSEL]
    targets = [t for t in every if t.kind == TARGET]
    group = {v.id: v.formation for v in scenario.vessels}
    records = []
    for i, own in enumerate(vessels):
        mine = [r for r in (pair(own, other, d_a, ev) for other in targets) if r is not None]
        duties = duties_of(mine)  # a stand-on pair is judged again knowing own's duties to the others
        mine = [
            pair(own, other, d_a, ev, duties) if r["situation"] in STANDING and duties else r for r, other in _with(mine, targets)
        ]
        peers = [r for r in (pair(own, other, d_a, ev) for other in vessels[i + 1 :]) if r is not None]
        for record, other in _with(peers, vessels[i + 1 :]):
            if group[own.name] != group[other.name]:
                # another formation's vessel: no slot kept, but its predicted track is shared, so not a target ship either
                record["why"] = "another formation: not judged (predicted tracks shared)"
        records.extend(peers + mine)
    return records, summary(records)


def _with(records: list[dict], targets: list[Track]) -> list[tuple[dict, Track]]:
    """Each target record with its target's track."""
    by_name = {t.name: t for t in targets}
    return [(r, by_name[r["other"]]) for r in records]


def summary(records: list[dict]) -> dict:
    """The run's counts: pairs ranked encounter or worse, judged and compliant ones, near misses, collisions."""
    met = [r for r in records if r["rank"] != CLEAR]
    judged = [r for r in met if r["compliant"] is not None]
    return {
        "encounters": len(met),
        "judged": len(judged),
        "compliant": sum(bool(r["compliant"]) for r in judged),
        "near_misses": sum(r["rank"] == NEAR_MISS for r in met),
        "collisions": sum(r["rank"] == COLLISION for r in met),
    }

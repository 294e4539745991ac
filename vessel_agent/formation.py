"""The formation controller of a follower and the leader's wait: PD, hazard deformation, sub-targets, thrust limit (eq. 14-20).

The slot geometry (eq. 12-13, 21) and the leader election live in `fleet.core.formation`,
shared with the simulator; they are re-exported here for the pilot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleet.core.formation import (
    active_slots,
    desired_position,
    elect_leader,
    frame,
    slot_error,
    slot_position,
    stagger,
    transition,
)
from fleet.core.params import PD, Slot

__all__ = [
    "AHEAD_RANGE", "AIM_AHEAD", "PDState", "ahead_of", "active_slots", "along_factor", "desired_position", "elect_leader", "frame", "hazard",
    "leader_rpm_limit", "leader_wait_rpm", "line_at", "line_distance", "line_unit", "pd_correction", "slot_error", "slot_position", "stagger", "sub_target", "transition",
]


@dataclass(frozen=True)
class PDState:
    """The regulator's memory: the last error (e_i, e_j), or None before the first."""

    last_error: tuple[float, float] | None = None


def pd_correction(error: np.ndarray, memory: PDState, pd: PD, hazard: float, on: bool | None = None) -> tuple[np.ndarray, PDState]:
    """Sub-target adjustment (r_i, r_j) from the formation error (eq. 14), clamped.

    Off (zero) when the hazard B is below the gate: near obstacles the formation deforms on
    purpose and correcting the error is meaningless (the paper's B > b reads backwards, since
    B = 1 is safe; see docs/paper-notes.md, "PD gating"). The error memory is kept either way.
    on: the gate's verdict when the caller keeps one with hysteresis (`vessel_agent.subtarget.gate`).
    """
    last = np.asarray(memory.last_error) if memory.last_error is not None else error
    new_memory = PDState((float(error[0]), float(error[1])))
    if not (hazard >= pd.hazard_gate if on is None else on):
        return np.zeros(2), new_memory
    r = pd.kp * error + pd.kd * (error - last)
    return np.clip(r, -pd.max_correction, pd.max_correction), new_memory


def along_factor(priority: int, hazard: float) -> float:
    """How far the along-track slot distance stretches under hazard B (eq. 17).

    Priority 1 keeps d cos(beta); the paper's (k - B)/(k - 1) gives 2 - B for k = 2. For
    k >= 3 the paper's form shrinks again (1.5, 1.33 at B = 0), which would stack followers
    on one another in the line; 1 + (k - 1)(1 - B) agrees with the paper for k = 1 and 2 and
    puts follower k at k d cos(beta) when the formation is a straight line (B = 0).
    """
    return 1.0 + (priority - 1) * (1.0 - hazard)


def sub_target(
    leader: np.ndarray,
    course: float,
    speed: float,
    slot: Slot,
    horizon: float,
    hazard: float,
    correction: np.ndarray,
    spacing: float,
    line: float | None = None,
) -> np.ndarray:
    """The follower's sub-target P_sub (eq. 15-18): (2,) m.

    d_track = V_L * horizon keeps the sub-target ahead of the slot; the deformation applies
    to d cos(beta) only (docs/paper-notes.md, eq. 17-18: scaling the tracking distance too pushes follower 2 ahead
    of the leader); `spacing` is eq. 18's fixed distance d_i. `line`: m astern this slot
    takes when the formation is a line (B = 0), or None for `along_factor`'s form; the
    along-track distance then moves from d cos(beta) at B = 1 to max(d cos(beta), line).
    """
    i, j = frame(course)
    b = float(np.clip(hazard, 0.0, 1.0))
    along = slot.distance * np.cos(slot.angle)
    if slot.priority >= 2 and line is not None:
        along = b * along + (1.0 - b) * (max(along, line) + spacing)
    elif slot.priority >= 2:
        along = along_factor(slot.priority, b) * along + (1.0 - b) * spacing
    d_si = along - speed * horizon + correction[0]
    d_sj = b * slot.distance * np.sin(slot.angle) + correction[1]
    return leader - (d_si * i + d_sj * j)


def line_distance(slot: Slot, fleet_slots: tuple[Slot, ...]) -> float:
    """How far astern a follower sails when the formation is a line (B = 0), m.

    Eq. 17's (k - B)/(k - 1) d cos(beta) puts follower k at k d cos(beta): right when every
    slot has the same d (the paper's three vessels), but a slot that is already far astern
    (a V of nine, d up to 350 m) would go k times as far: 1716 m for fleet-10's f08, whose
    sub-target then lies far behind the field. The line's spacing is instead the
    smallest along-track slot distance of the fleet, and follower k takes rank k in it.
    """
    return line_at(slot, line_unit(fleet_slots))


def line_unit(fleet_slots: tuple[Slot, ...]) -> float | None:
    """The line's spacing: the fleet's smallest along-track slot distance over 1 m, m (None: none is)."""
    alongs = [s.distance * np.cos(s.angle) for s in fleet_slots if s.distance * np.cos(s.angle) > 1.0]
    return min(alongs) if alongs else None


def line_at(slot: Slot, unit: float | None) -> float:
    """`line_distance` with the fleet's `line_unit` worked out already (a pilot keeps it)."""
    return float(slot.priority * (unit if unit is not None else slot.distance * np.cos(slot.angle)))


def hazard(clearance: float, d_r: float) -> float:
    """Xi = do / d_r in [0, 1]: 1 in open water, 0 at an obstacle's edge (sec. IV-B)."""
    return float(np.clip(clearance / d_r, 0.0, 1.0))


# With `formation = "track"`, B is the least of the hazard at the follower and at its slot
# now over d_r, and at its undeformed sub-target over this share of d_r. The sub-target lies
# one horizon (about 140 m) ahead of the slot: judged over the whole d_r, as the paper has it,
# the formation deforms some 15 s before any vessel is within d_r (head-on's follower 2 had
# E_open 22.5 m from it); over 0.7 of it, the term still keeps the sub-target out of an
# obstacle (B = 0 at its edge) and contracts the formation ahead of a field (over half,
# Test one seed 94's follower 2 wedged). docs/paper-notes.md, "Eq. 17-18: deformation under hazard".
AHEAD_RANGE = 0.7


def leader_rpm_limit(follower_rpms: list[float], own_limit: float, margin: float) -> float:
    """The leader's thruster limit min(min_k n_Fk + n_c, n_Lm) (eq. 19-20).

    With no follower to wait for, the leader's own limit.
    """
    if not follower_rpms:
        return own_limit
    return min(min(follower_rpms) + margin, own_limit)


def leader_wait_rpm(lag: float, own_limit: float, tolerance: float, span: float, floor: float) -> float:
    """The leader's thruster limit from its formation's lag (not in the paper): r/min.

    lag: the largest distance, m, a follower counted is astern of its slot. Up to
    `tolerance` the leader keeps its own limit; past it the leader's speed drops linearly to
    `floor` of its own at `tolerance + span` (steady surge grows with n^2, so the limit is
    own_limit sqrt(share)). Eq. 19-20 wait by thrust, which binds only below n_F0 + n_c and
    feeds on itself once followers may slow down (docs/paper-notes.md, "Waiting by lag").
    """
    share = float(np.clip(1.0 - (lag - tolerance) / span, floor, 1.0))
    return own_limit * float(np.sqrt(share))


AIM_AHEAD = 50.0  # m: a follower's f1 aim is kept at least this far ahead of it along the leader's track


def ahead_of(target: np.ndarray, own: np.ndarray, course: float, margin: float) -> np.ndarray:
    """The sub-target moved along the leader's course until it is `margin` ahead of `own`.

    A follower that has run ahead of its sub-target (the leader slowed, or the formation
    deformed to a line behind it) would otherwise score best by turning round for it: f1
    rewards pointing at it, and held candidates cannot express "ease off and let it come".
    Aimed ahead along the track, it keeps the leader's heading and its lateral offset,
    and f5 (the slot's track) and the slower thrust levels drop it back (not in the paper).
    """
    i, _ = frame(course)
    lead = float((own - target) @ i) + margin
    return target + i * lead if lead > 0.0 else target

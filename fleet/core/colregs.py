"""Encounter geometry: the closest point of approach and the COLREGs situation (rules 13-17).

Angles follow the project's frame for positions and courses (rad, from +x, counter-clockwise);
bearings *relative to a bow* are returned in degrees the nautical way, positive to
starboard (clockwise), in (-180, 180].

The situation is classified from one vessel's point of view ("own") against another
("target") with the usual sectors (e.g. Woerner's and colav-simulator's):

- each vessel's bearing from the other's bow: ``beta`` (the target seen from own's bow) and
  ``alpha`` (own seen from the target's bow);
- **head-on** (rule 14): each is within ``head_on`` of the other's bow and their courses
  differ by at least ``180 - head_on``;
- **overtaking** (rule 13): own is abaft the target's beam (``|alpha| >= stern``), the target
  is not abaft own's beam, and own is faster; **overtaken**: the same the other way round;
- **crossing** (rule 15): otherwise, with the target forward of own's stern sector: on
  own's starboard side own is the **give-way** vessel, on its port side the **stand-on**
  vessel;
- **none**: no rule applies (each is abaft the other's beam: they are opening, or the target
  is stationary, for which rules 13-17 say nothing).

Only numpy and the standard library; no state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HEAD_ON = "head-on"
GIVE_WAY = "give-way"
STAND_ON = "stand-on"
OVERTAKING = "overtaking"
OVERTAKEN = "overtaken"
NONE = "none"
SITUATIONS = (HEAD_ON, GIVE_WAY, STAND_ON, OVERTAKING, OVERTAKEN, NONE)

MOVING = 0.2  # m/s: a target slower than this has no course; rules 13-17 do not apply


@dataclass(frozen=True)
class Sectors:
    """Sector half-angles in degrees.

    head_on: the bow sector in which each must see the other for a head-on situation
    (22.5 deg either side of the bow); stern: where the stern sector starts, from the bow
    (112.5 deg: "more than 22.5 degrees abaft the beam", rule 13).
    """

    head_on: float = 22.5
    stern: float = 112.5


def wrap_deg(angle: float) -> float:
    """An angle in degrees wrapped to (-180, 180]."""
    a = math.fmod(angle, 360.0)
    if a <= -180.0:
        a += 360.0
    elif a > 180.0:
        a -= 360.0
    return a


def relative_bearing(own_xy: tuple[float, float], own_course: float, other_xy: tuple[float, float]) -> float:
    """Bearing of `other` from own's bow, degrees, positive to starboard, in (-180, 180].

    own_course: rad in the project's frame (from +x, counter-clockwise).
    """
    absolute = math.atan2(other_xy[1] - own_xy[1], other_xy[0] - own_xy[0])
    return wrap_deg(-math.degrees(absolute - own_course))


def cpa(rel_pos: np.ndarray, rel_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Time and distance of the closest point of approach for constant velocities.

    rel_pos: (..., 2) target minus own position, m; rel_vel: (..., 2) target minus own
    velocity, m/s -> (t_cpa s, d_cpa m), each (...). t_cpa = -p.w / |w|^2, clamped at 0 (a
    pair already opening has its CPA now); with no relative motion t_cpa = 0 and d_cpa is
    the present range.
    """
    p = np.asarray(rel_pos, dtype=float)
    w = np.asarray(rel_vel, dtype=float)
    ww = (w * w).sum(axis=-1)
    pw = (p * w).sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ww > 1e-12, -pw / np.where(ww > 1e-12, ww, 1.0), 0.0)
    t = np.maximum(t, 0.0)
    closest = p + w * t[..., None]
    return t, np.hypot(closest[..., 0], closest[..., 1])


def velocity(course: float, speed: float) -> np.ndarray:
    """(vx, vy) of a course (rad, project frame) and a speed (m/s)."""
    return np.array([speed * math.cos(course), speed * math.sin(course)])


def classify(
    own_xy: tuple[float, float],
    own_course: float,
    own_speed: float,
    target_xy: tuple[float, float],
    target_course: float,
    target_speed: float,
    sectors: Sectors = Sectors(),
) -> str:
    """The COLREGs situation of own against the target (one of `SITUATIONS`).

    Courses in rad (project frame), speeds in m/s. A stationary target (below `MOVING`)
    gives `NONE`; so does a pair each abaft the other's beam.
    """
    if target_speed < MOVING:
        return NONE
    beta = relative_bearing(own_xy, own_course, target_xy)  # target from own's bow
    alpha = relative_bearing(target_xy, target_course, own_xy)  # own from the target's bow
    crossing_angle = abs(wrap_deg(math.degrees(target_course - own_course)))
    if abs(beta) <= sectors.head_on and abs(alpha) <= sectors.head_on and crossing_angle >= 180.0 - sectors.head_on:
        return HEAD_ON
    own_astern_of_target = abs(alpha) >= sectors.stern
    target_astern_of_own = abs(beta) >= sectors.stern
    if own_astern_of_target and target_astern_of_own:
        return NONE
    if own_astern_of_target:
        return OVERTAKING if own_speed > target_speed else NONE
    if target_astern_of_own:
        return OVERTAKEN if target_speed > own_speed else NONE
    return GIVE_WAY if beta > 0.0 else STAND_ON

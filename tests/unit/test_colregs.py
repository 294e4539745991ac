"""The CPA against closed forms and the situation classifier at every sector boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.core import colregs
from fleet.core.colregs import GIVE_WAY, HEAD_ON, NONE, OVERTAKEN, OVERTAKING, STAND_ON, Sectors

NORTH = math.pi / 2  # the project's frame: course from +x, counter-clockwise


def _at(bearing_deg: float, rng: float = 500.0, own_course: float = NORTH) -> tuple[float, float]:
    """A point at a relative bearing (deg, positive to starboard) from a vessel at the origin."""
    absolute = own_course - math.radians(bearing_deg)
    return (rng * math.cos(absolute), rng * math.sin(absolute))


@pytest.mark.parametrize(
    ("bearing", "expected"),
    [(0.0, 0.0), (90.0, 90.0), (-90.0, -90.0), (180.0, 180.0), (45.0, 45.0), (-135.0, -135.0)],
)
def test_relative_bearing_is_positive_to_starboard(bearing: float, expected: float) -> None:
    assert colregs.relative_bearing((0.0, 0.0), NORTH, _at(bearing)) == pytest.approx(expected, abs=1e-9)


def test_relative_bearing_of_a_point_east_of_a_north_going_vessel_is_starboard() -> None:
    assert colregs.relative_bearing((0.0, 0.0), NORTH, (100.0, 0.0)) == pytest.approx(90.0)


@pytest.mark.parametrize(("angle", "wrapped"), [(180.0, 180.0), (-180.0, 180.0), (190.0, -170.0), (-190.0, 170.0), (720.0, 0.0), (359.0, -1.0)])
def test_wrap_deg(angle: float, wrapped: float) -> None:
    assert colregs.wrap_deg(angle) == pytest.approx(wrapped)


def test_cpa_head_on_offset_closed_form() -> None:
    # target 1000 m ahead, 50 m to the side, closing at 10 m/s: CPA after 100 s at 50 m
    t, d = colregs.cpa(np.array([50.0, 1000.0]), np.array([0.0, -10.0]))
    assert float(t) == pytest.approx(100.0)
    assert float(d) == pytest.approx(50.0)


def test_cpa_crossing_at_right_angles_closed_form() -> None:
    # own at the origin going +y at 5 m/s; target at (300, 400) going -x at 5 m/s
    p = np.array([300.0, 400.0])
    w = np.array([-5.0, 0.0]) - np.array([0.0, 5.0])
    t, d = colregs.cpa(p, w)
    t_expected = -(p @ w) / (w @ w)
    assert t_expected == pytest.approx(70.0)
    assert float(t) == pytest.approx(70.0)
    assert float(d) == pytest.approx(math.hypot(-50.0, 50.0))  # at (300, 400) + 70 (-5, -5)


def test_cpa_of_an_opening_pair_is_now() -> None:
    t, d = colregs.cpa(np.array([0.0, 100.0]), np.array([0.0, 3.0]))
    assert float(t) == 0.0
    assert float(d) == pytest.approx(100.0)


def test_cpa_with_no_relative_motion_is_the_present_range() -> None:
    t, d = colregs.cpa(np.array([30.0, 40.0]), np.array([0.0, 0.0]))
    assert (float(t), float(d)) == (0.0, pytest.approx(50.0))


def test_cpa_is_batched() -> None:
    p = np.array([[50.0, 1000.0], [0.0, 100.0]])
    w = np.array([[0.0, -10.0], [0.0, 3.0]])
    t, d = colregs.cpa(p, w)
    assert t.shape == d.shape == (2,)
    assert t.tolist() == pytest.approx([100.0, 0.0])
    assert d.tolist() == pytest.approx([50.0, 100.0])


def _situation(bearing: float, target_course_rel_deg: float, own_speed: float = 8.0, target_speed: float = 8.0) -> str:
    """Own at the origin heading north; the target at `bearing` from own's bow, on a course
    `target_course_rel_deg` from own's course (positive to starboard)."""
    target_course = NORTH - math.radians(target_course_rel_deg)
    return colregs.classify((0.0, 0.0), NORTH, own_speed, _at(bearing), target_course, target_speed)


def test_reciprocal_course_dead_ahead_is_head_on() -> None:
    assert _situation(0.0, 180.0) == HEAD_ON


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_head_on_bow_sector_boundary(side: float) -> None:
    eps = 1e-3
    # the target on a course that points it straight back at own: alpha = 0
    inside, outside = side * (22.5 - eps), side * (22.5 + eps)
    assert _situation(inside, 180.0 + inside) == HEAD_ON
    assert _situation(outside, 180.0 + outside) == (GIVE_WAY if side > 0 else STAND_ON)


def test_head_on_course_difference_boundary() -> None:
    eps = 1e-3
    # dead ahead, the target's course 180 - 22.5 deg from own's, its own bow pointing 22.5 deg
    # off own: alpha is exactly the course offset
    assert _situation(0.0, 180.0 - (22.5 - eps)) == HEAD_ON
    assert _situation(0.0, 180.0 - (22.5 + eps)) != HEAD_ON


@pytest.mark.parametrize(("bearing", "expected"), [(23.0, GIVE_WAY), (60.0, GIVE_WAY), (112.0, GIVE_WAY), (-23.0, STAND_ON), (-60.0, STAND_ON), (-112.0, STAND_ON)])
def test_crossing_side_decides_give_way_or_stand_on(bearing: float, expected: str) -> None:
    # the target heads for own (alpha = 0) from outside the head-on sector
    assert _situation(bearing, 180.0 + bearing) == expected


def test_stern_sector_boundary_for_overtaken() -> None:
    eps = 1e-3
    # a faster target coming up on own's course from astern
    assert _situation(112.5 + eps, 0.0, own_speed=5.0, target_speed=9.0) == OVERTAKEN
    assert _situation(-(112.5 + eps), 0.0, own_speed=5.0, target_speed=9.0) == OVERTAKEN
    # just forward of the stern sector, the same target is a crossing one
    assert _situation(112.5 - eps, 0.0, own_speed=5.0, target_speed=9.0) == GIVE_WAY


def test_overtaking_needs_own_abaft_the_targets_beam_and_faster() -> None:
    # a slower target dead ahead on the same course: own is abaft its beam
    assert _situation(0.0, 0.0, own_speed=9.0, target_speed=5.0) == OVERTAKING
    # the same geometry with own slower: nobody overtakes
    assert _situation(0.0, 0.0, own_speed=4.0, target_speed=5.0) == NONE


def test_overtaking_stern_sector_boundary() -> None:
    eps = 1e-3
    # own dead astern of the target in bearing; the target's course turned so that own is
    # just inside / outside its stern sector
    assert _situation(0.0, 180.0 - 112.5 - eps, own_speed=9.0, target_speed=5.0) == OVERTAKING
    # just outside it the pair is crossing; a target dead ahead (beta = 0) counts as on
    # own's port side, so own stands on
    assert _situation(0.0, 180.0 - 112.5 + eps, own_speed=9.0, target_speed=5.0) == STAND_ON


def test_opening_pair_has_no_situation() -> None:
    # the target astern, heading away: each is abaft the other's beam
    assert _situation(180.0, 180.0) == NONE


def test_stationary_target_has_no_situation() -> None:
    assert _situation(0.0, 180.0, target_speed=0.0) == NONE


def test_sectors_can_be_widened() -> None:
    wide = Sectors(head_on=30.0)
    target_course = NORTH - math.radians(180.0 + 25.0)
    assert colregs.classify((0.0, 0.0), NORTH, 8.0, _at(25.0), target_course, 8.0, wide) == HEAD_ON
    assert colregs.classify((0.0, 0.0), NORTH, 8.0, _at(25.0), target_course, 8.0) == GIVE_WAY

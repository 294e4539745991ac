"""A follower's one-way turn against its leader's course (`vessel_agent.turning`)."""

from __future__ import annotations

import math

import numpy as np

from fleet.core import metrics
from vessel_agent import turning


def sweep_of(headings_deg, courses_deg) -> list[float]:
    turn, out = turning.Turn(), []
    for psi, course in zip(headings_deg, courses_deg, strict=True):
        turn = turning.update(turn, math.radians(psi), None if course is None else math.radians(course))
        out.append(math.degrees(turn.sweep))
    return out


def test_a_circle_sweeps_its_full_turn_whichever_way() -> None:
    left = [(10.0 * i + 180.0) % 360.0 - 180.0 for i in range(40)]  # 390 deg to port, wrapping
    assert abs(sweep_of(left, [0.0] * 40)[-1] - 390.0) < 1e-6
    right = [-h for h in left]
    assert abs(sweep_of(right, [0.0] * 40)[-1] - 390.0) < 1e-6


def test_the_measure_agrees_with_the_metric_on_a_weaving_spiral() -> None:
    rng = np.random.default_rng(3)
    psi = np.cumsum(rng.normal(6.0, 12.0, 120))  # a spiral to port with weaves up to tens of degrees
    wrapped = (psi + 180.0) % 360.0 - 180.0
    measured = sweep_of(wrapped.tolist(), [0.0] * len(psi))
    assert abs(max(measured) - max(s for _, _, s in metrics.turns(psi))) < 1e-6


def test_a_turn_the_formation_makes_too_is_no_turn() -> None:
    # the leader circles an obstacle and the follower keeps its slot: heading and course turn together
    courses = [5.0 * i for i in range(100)]
    headings = [c + 3.0 * math.sin(i / 5.0) for i, c in enumerate(courses)]
    wrap = [(h + 180.0) % 360.0 - 180.0 for h in headings]
    assert max(sweep_of(wrap, [(c + 180.0) % 360.0 - 180.0 for c in courses])) < 10.0


def test_no_leader_course_starts_the_measure_afresh() -> None:
    headings = [10.0 * i for i in range(20)]
    sweeps = sweep_of(headings, [0.0] * 10 + [None] + [0.0] * 9)
    assert np.allclose([sweeps[9], sweeps[10], sweeps[-1]], [90.0, 0.0, 80.0])


def test_unwinding_needs_the_sweep_and_is_off_at_a_full_turn() -> None:
    turn = turning.Turn(0.0, (0.0, math.radians(130.0)), (0.0, 0.0))
    assert turning.unwinding(turn, math.radians(120.0))
    assert not turning.unwinding(turn, math.radians(140.0))
    assert not turning.unwinding(turn, math.tau)

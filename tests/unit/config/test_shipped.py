"""The shipped scenarios: they load, round-trip through their text, and match the paper."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from fleet.config.scenario import load, loads
from fleet.core.params import Weights
from tests.unit.config.cases import SCENARIOS, SHIPPED


def test_the_paper_scenarios_and_the_extras_ship() -> None:
    names = {p.name for p in SHIPPED}
    assert {"paper-test-1.toml", "paper-test-2.toml", "paper-test-3.toml"} <= names
    assert {"four-followers.toml", "head-on.toml", "dense-field.toml", "wide-slots.toml"} <= names


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_a_shipped_scenario_loads_and_round_trips(path: Path) -> None:
    s = load(path)
    assert s.source == str(path)
    assert s.run.name == path.stem
    again = loads(s.text, source=s.source)
    assert again == s
    assert again.text == s.text


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_a_shipped_scenario_has_sane_geometry(path: Path) -> None:
    s = load(path)
    circles = s.static + s.map_circles
    for v in s.vessels:
        for point in [v.start, *([v.goal] if v.goal else [])]:
            for c in circles:
                assert math.dist(point, c.center) - c.radius >= 100.0, (v.id, point, c)
    for m in s.dynamic:
        assert min(math.dist(m.start, v.start) for v in s.vessels) >= 150.0, m
        for c in circles:
            assert math.dist(m.start, c.center) - c.radius >= 100.0, (m, c)
    starts = [v.start for v in s.vessels]
    assert min(math.dist(a, b) for i, a in enumerate(starts) for b in starts[i + 1 :]) > 50.0


def test_paper_test_one_matches_the_paper_and_spec() -> None:
    s = load(SCENARIOS / "paper-test-1.toml")
    assert s.area == ((-200.0, 2200.0), (-200.0, 2000.0))  # 2400 m x 2200 m
    assert s.random_field is not None
    assert (s.random_field.count, s.random_field.radius) == (30, (10.0, 60.0))
    assert s.leader.max_rpm == 3700.0 and s.leader.heading == pytest.approx(math.pi / 2)
    f1, f2 = s.vessel("follower1"), s.vessel("follower2")
    assert f1.slot is not None and f2.slot is not None
    assert f1.slot.angle == pytest.approx(math.radians(55.0))
    assert f1.start[0] > s.leader.start[0] > f2.start[0]  # reversed: +55 belongs on -x
    assert s.controller.weights == Weights(attainability=1.0, safety=2.0, stability=0.3, rapidity=2.0)


def test_paper_test_two_swaps_slots_twice() -> None:
    s = load(SCENARIOS / "paper-test-2.toml")
    assert [m.speed for m in s.dynamic] == [10.0, 10.0, 7.0]
    assert all(m.radius == 20.0 for m in s.dynamic)
    assert [(t.at, t.duration) for t in s.tasks] == [(120.0, 20.0), (200.0, 20.0)]
    first = s.tasks[0].slots
    assert first["follower1"].angle == pytest.approx(math.radians(-55.0))
    assert (first["follower1"].priority, first["follower2"].priority) == (2, 1)


def test_paper_test_three_route_is_blocked_by_the_map() -> None:
    s = load(SCENARIOS / "paper-test-3.toml")
    assert 30 <= len(s.map_circles) <= 150
    assert s.random_field is None
    assert sorted(m.speed for m in s.dynamic) == [4.0, 10.0, 10.0]
    (ax, ay), goal = s.leader.start, s.leader.goal
    assert goal is not None
    dx, dy = goal[0] - ax, goal[1] - ay

    def distance_to_route(p: tuple[float, float]) -> float:
        k = max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)))
        return math.dist(p, (ax + k * dx, ay + k * dy))

    assert any(distance_to_route(c.center) < c.radius for c in s.map_circles)
    assert [t.at for t in s.tasks] == [30.0]


def test_a_written_scenario_loads_from_another_directory(tmp_path: Path) -> None:
    s = load(SCENARIOS / "paper-test-3.toml")
    run_dir = tmp_path / "runs" / "x"
    run_dir.mkdir(parents=True)
    (run_dir / "scenario.toml").write_text(s.text)
    again = load(run_dir / "scenario.toml")
    assert dataclasses.replace(again, source=s.source) == s

"""Scenario loading: shipped files, round trips, overrides, and one test per bad input."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fleet.config import scenario
from fleet.config.scenario import ScenarioError, dumps, load, loads
from fleet.core.params import PD, Comms, Controller, Run, VesselModel, Weights

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SHIPPED = sorted(SCENARIOS.glob("*.toml"))

SLOT = "{ distance = 1.0, angle_deg = 0.0, priority = 1 }"
MOVER = "start = [900.0, 300.0]\nheading_deg = 0\nspeed = 1\n"

BASE = """\
[[vessels]]
id = "leader"
role = "leader"
start = [0.0, 0.0]
goal = [0.0, 1500.0]

[[vessels]]
id = "follower1"
role = "follower"
start = [-98.0, -69.0]
slot = { distance = 120.0, angle_deg = 55.0, priority = 1 }

[[vessels]]
id = "follower2"
role = "follower"
start = [98.0, -69.0]
slot = { distance = 120.0, angle_deg = -55.0, priority = 2 }
"""


def edit(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


# ---------------------------------------------------------------------------------------
# Shipped scenarios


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


# ---------------------------------------------------------------------------------------
# Values, defaults and conversions


def test_an_almost_empty_scenario_takes_every_default() -> None:
    s = loads(BASE)
    assert s.run == Run()
    assert s.controller == Controller()
    assert s.vessel_model == VesselModel()
    assert s.comms == Comms()
    assert s.area == scenario.DEFAULT_AREA
    assert s.leader.heading == pytest.approx(math.pi / 2)
    assert (s.random_field, s.static, s.dynamic, s.map_circles, s.tasks, s.faults) == (
        None,
        (),
        (),
        (),
        (),
        (),
    )


def test_degrees_become_radians() -> None:
    s = loads(
        BASE.replace("start = [0.0, 0.0]", "start = [0.0, 0.0]\nheading_deg = 45.0")
        + "[vessel_model]\nmax_delta_deg = 20.0\ndelta_rate_deg = 4.0\n"
        "[controller]\ndelta_step_deg = 2.0\n"
    )
    assert s.leader.heading == pytest.approx(math.pi / 4)
    assert s.vessel_model.max_delta == pytest.approx(math.radians(20.0))
    assert s.vessel_model.delta_rate == pytest.approx(math.radians(4.0))
    assert s.controller.delta_step == pytest.approx(math.radians(2.0))
    assert s.vessel("follower1").slot.angle == pytest.approx(math.radians(55.0))  # type: ignore[union-attr]


def test_a_vessel_overrides_its_own_model_and_max_rpm_is_the_leaders_limit() -> None:
    text = BASE.replace("goal = [0.0, 1500.0]", "goal = [0.0, 1500.0]\nmax_rpm = 3700.0")
    text = text.replace('id = "follower2"', 'id = "follower2"\nlength = 8.0\nrpm_rate = 300')
    s = loads(text + "[vessel_model]\nm11 = 3000.0\n")
    assert s.leader.max_rpm == 3700.0
    assert s.leader.model.max_rpm == 4000.0
    f2 = s.vessel("follower2")
    assert (f2.model.length, f2.model.rpm_rate, f2.model.m11) == (8.0, 300.0, 3000.0)
    assert s.vessel("follower1").model == s.vessel_model
    assert s.vessel_model.m11 == 3000.0


def test_extra_controller_and_model_keys_are_read() -> None:
    s = loads(
        BASE + "[controller]\nprediction_step = 0.2\ndeform_spacing = 15\npeer_margin = 5\n"
        "report_timeout = 4\ncommand_timeout = 2\npd = { kp = 0.5 }\n"
        "[vessel_model]\nyaw_sign = -1\n"
    )
    c = s.controller
    assert (c.prediction_step, c.deform_spacing, c.peer_margin) == (0.2, 15.0, 5.0)
    assert (c.report_timeout, c.command_timeout) == (4.0, 2.0)
    assert c.pd == PD(kp=0.5)
    assert s.vessel_model.yaw_sign == -1.0


def test_comms_faults_tasks_and_obstacles_map_to_their_fields() -> None:
    s = loads(
        BASE
        + """
[comms]
loss = 0.1
burst = { enter = 0.05, leave = 0.5 }
[[comms.links]]
from = "leader"
to = "follower2"
loss = 0.5
[[comms.partitions]]
vessels = ["follower1"]
start = 100.0
end = 140.0
[[faults]]
vessel = "follower2"
kind = "pause"
at = 150.0
duration = 20.0
[[tasks]]
at = 120.0
duration = 20.0
slots = { follower1 = { distance = 100.0, angle_deg = -55.0, priority = 2 } }
[[obstacles.static]]
center = [500.0, 500.0]
radius = 40.0
[[obstacles.dynamic]]
start = [900.0, 300.0]
heading_deg = 180.0
speed = 10.0
"""
    )
    assert s.comms.burst is not None and s.comms.burst.loss_in_burst == 1.0
    link = s.comms.links[0]
    assert (link.src, link.dst, link.loss, link.latency) == ("leader", "follower2", 0.5, None)
    assert s.comms.partitions[0].vessels == ("follower1",)
    assert (s.faults[0].kind, s.faults[0].duration) == ("pause", 20.0)
    assert s.tasks[0].slots["follower1"].distance == 100.0
    assert s.static[0].radius == 40.0
    mover = s.dynamic[0]
    assert (mover.id, mover.radius) == ("DO1", 20.0)
    assert mover.heading == pytest.approx(math.pi)


def test_a_map_is_read_relative_to_the_file_and_scaled(tmp_path: Path) -> None:
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "m.csv").write_text("# x, y, r\n\n500, 500, 40  # an island\n600 700 10\n")
    path = tmp_path / "s.toml"
    path.write_text(BASE + '[map]\ncircles = "maps/m.csv"\nscale = 0.5\n')
    s = load(path)
    assert [(c.center, c.radius) for c in s.map_circles] == [
        ((250.0, 250.0), 20.0),
        ((300.0, 350.0), 5.0),
    ]
    assert "m.csv" not in s.text  # the circles are in the text: it needs no map file
    assert tomllib.loads(s.text)["map"]["circles"] == [[500.0, 500.0, 40.0], [600.0, 700.0, 10.0]]
    assert loads(s.text, source=s.source) == s


# ---------------------------------------------------------------------------------------
# Overrides


def test_overrides_apply_before_validation_and_land_in_the_text() -> None:
    s = load(
        SCENARIOS / "paper-test-1.toml",
        [
            "controller.horizon=10",
            "comms.loss=0.3",
            "vessels[follower1].slot.angle_deg=-55",
            "run.name=my-run",
        ],
    )
    assert s.controller.horizon == 10.0
    assert s.comms.loss == 0.3
    assert s.vessel("follower1").slot.angle == pytest.approx(math.radians(-55.0))  # type: ignore[union-attr]
    assert s.run.name == "my-run"
    assert loads(s.text, source=s.source) == s
    assert tomllib.loads(s.text)["comms"]["loss"] == 0.3


def test_an_override_by_index_and_of_a_list() -> None:
    s = loads(BASE, overrides=["vessels[0].max_rpm=3500", "controller.weights.rapidity=1"])
    assert s.leader.max_rpm == 3500.0
    assert s.controller.weights == Weights(rapidity=1.0)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("controller.horizon", "controller.horizon"),
        ("controller.horizon=-1", "controller.horizon"),
        ("controller.horzion=10", "controller.horzion"),
        ("vessels[9].max_rpm=3000", "vessels[9].max_rpm"),
        ("vessels[nobody].max_rpm=3000", "vessels[nobody].max_rpm"),
        ("run.name.x=1", "run.name.x"),
        ("=3", "=3"),
    ],
)
def test_a_bad_override_names_its_key(override: str, key: str) -> None:
    with pytest.raises(ScenarioError) as info:
        loads(BASE + '[run]\nname = "x"\n', source="s.toml", overrides=[override])
    assert info.value.key == key
    assert str(info.value).startswith(f"s.toml: {key}: expected ")


def test_a_bad_value_from_an_override_says_so() -> None:
    with pytest.raises(ScenarioError) as info:
        loads(BASE, source="s.toml", overrides=["controller.horizon=-1"])
    assert str(info.value) == (
        "s.toml: controller.horizon: expected a number > 0, got -1 (from the override controller.horizon=-1)"
    )


# ---------------------------------------------------------------------------------------
# Bad input: one case per rule, each a one-line message naming the file and the key

Case = tuple[str, str, str, dict[str, bytes]]

BAD: list[Case] = [
    # (id, scenario text, the key named, extra files)
    ("unknown top-level key", "colour = 1\n" + BASE, "colour", {}),
    ("unknown table", BASE + "[wind]\nspeed = 3\n", "wind", {}),
    (
        "unknown vessel key",
        edit("goal = [0.0, 1500.0]", "goal = [0.0, 1500.0]\nheading = 90"),
        "vessels[0].heading",
        {},
    ),
    ("unknown pd key", BASE + "[controller]\npd = { kq = 1.0 }\n", "controller.pd.kq", {}),
    (
        "unknown slot key",
        edit("priority = 1 }", "priority = 1, beta = 3 }"),
        "vessels[1].slot.beta",
        {},
    ),
    ("bool is not a number", BASE + "[run]\nduration = true\n", "run.duration", {}),
    ("string is not a number", BASE + '[controller]\nhorizon = "15"\n', "controller.horizon", {}),
    ("nan is not a number", BASE + "[controller]\nhorizon = nan\n", "controller.horizon", {}),
    ("seed must be an int", BASE + "[run]\nseed = 1.5\n", "run.seed", {}),
    ("name must be a string", BASE + "[run]\nname = 3\n", "run.name", {}),
    (
        "negative static radius",
        BASE + "[[obstacles.static]]\ncenter = [500.0, 500.0]\nradius = -1.0\n",
        "obstacles.static[0].radius",
        {},
    ),
    (
        "zero dynamic radius",
        BASE + "[[obstacles.dynamic]]\n" + MOVER + "radius = 0\n",
        "obstacles.dynamic[0].radius",
        {},
    ),
    (
        "negative slot distance",
        edit("distance = 120.0, angle_deg = 55.0", "distance = -5, angle_deg = 55.0"),
        "vessels[1].slot.distance",
        {},
    ),
    ("zero duration", BASE + "[run]\nduration = 0\n", "run.duration", {}),
    ("zero control interval", BASE + "[run]\ncontrol_interval = 0.0\n", "run.control_interval", {}),
    ("negative physics step", BASE + "[run]\nphysics_step = -0.05\n", "run.physics_step", {}),
    (
        "interval not a multiple",
        BASE + "[run]\ncontrol_interval = 1.0\nphysics_step = 0.3\n",
        "run.control_interval",
        {},
    ),
    ("zero horizon", BASE + "[controller]\nhorizon = 0\n", "controller.horizon", {}),
    (
        "zero prediction step",
        BASE + "[controller]\nprediction_step = 0\n",
        "controller.prediction_step",
        {},
    ),
    (
        "negative detection range",
        BASE + "[controller]\ndetection_range = -500\n",
        "controller.detection_range",
        {},
    ),
    ("zero safety range", BASE + "[controller]\nsafety_range = 0\n", "controller.safety_range", {}),
    (
        "safety beyond detection",
        BASE + "[controller]\nsafety_range = 600\n",
        "controller.safety_range",
        {},
    ),
    (
        "zero delta step",
        BASE + "[controller]\ndelta_step_deg = 0\n",
        "controller.delta_step_deg",
        {},
    ),
    ("zero rpm step", BASE + "[controller]\nrpm_step = 0\n", "controller.rpm_step", {}),
    ("area min above max", BASE + "[area]\nx = [100.0, 0.0]\n", "area.x", {}),
    ("area not a pair", BASE + "[area]\ny = [0.0]\n", "area.y", {}),
    ("loss above one", BASE + "[comms]\nloss = 1.5\n", "comms.loss", {}),
    ("negative jitter", BASE + "[comms]\njitter = -0.1\n", "comms.jitter", {}),
    ("negative latency", BASE + "[comms]\nlatency = -1\n", "comms.latency", {}),
    ("burst enter above one", BASE + "[comms]\nburst = { enter = 2.0 }\n", "comms.burst.enter", {}),
    (
        "burst leave below zero",
        BASE + "[comms]\nburst = { leave = -0.5 }\n",
        "comms.burst.leave",
        {},
    ),
    (
        "burst loss above one",
        BASE + "[comms]\nburst = { loss_in_burst = 1.1 }\n",
        "comms.burst.loss_in_burst",
        {},
    ),
    (
        "link loss above one",
        BASE + '[[comms.links]]\nfrom = "leader"\nto = "follower1"\nloss = 2\n',
        "comms.links[0].loss",
        {},
    ),
    ("no vessels", '[run]\nname = "x"\n', "vessels", {}),
    ("vessels not tables", "vessels = 3\n", "vessels", {}),
    (
        "no leader",
        edit(
            'role = "leader"',
            'role = "follower"\nslot = { distance = 1.0, angle_deg = 0.0, priority = 3 }',
        ).replace("goal = [0.0, 1500.0]\n", ""),
        "vessels",
        {},
    ),
    (
        "two leaders",
        edit('role = "follower"', 'role = "leader"\ngoal = [0.0, 1.0]').replace(
            "slot = { distance = 120.0, angle_deg = 55.0, priority = 1 }\n", ""
        ),
        "vessels",
        {},
    ),
    ("bad role", edit('role = "leader"', 'role = "boss"'), "vessels[0].role", {}),
    ("duplicate ids", edit('id = "follower2"', 'id = "follower1"'), "vessels[2].id", {}),
    ("bad id characters", edit('id = "follower2"', 'id = "f/2"'), "vessels[2].id", {}),
    ("vessel without start", edit("start = [98.0, -69.0]\n", ""), "vessels[2].start", {}),
    ("leader without goal", edit("goal = [0.0, 1500.0]\n", ""), "vessels[0].goal", {}),
    (
        "follower without slot",
        edit("slot = { distance = 120.0, angle_deg = 55.0, priority = 1 }\n", ""),
        "vessels[1].slot",
        {},
    ),
    (
        "follower with a goal",
        edit('id = "follower1"', 'id = "follower1"\ngoal = [1.0, 2.0]'),
        "vessels[1].goal",
        {},
    ),
    (
        "leader with a slot",
        edit(
            "goal = [0.0, 1500.0]",
            "goal = [0.0, 1500.0]\nslot = " + SLOT,
        ),
        "vessels[0].slot",
        {},
    ),
    (
        "follower with max_rpm",
        edit('id = "follower1"', 'id = "follower1"\nmax_rpm = 3000.0'),
        "vessels[1].max_rpm",
        {},
    ),
    (
        "leader max_rpm above the model's",
        edit("goal = [0.0, 1500.0]", "goal = [0.0, 1500.0]\nmax_rpm = 4500.0"),
        "vessels[0].max_rpm",
        {},
    ),
    (
        "bad vessel model override",
        edit('id = "follower1"', 'id = "follower1"\nlength = -1.0'),
        "vessels[1].length",
        {},
    ),
    ("priority zero", edit("priority = 1 }", "priority = 0 }"), "vessels[1].slot.priority", {}),
    (
        "priority not an int",
        edit("priority = 1 }", "priority = 1.5 }"),
        "vessels[1].slot.priority",
        {},
    ),
    ("slot without angle", edit("angle_deg = 55.0, ", ""), "vessels[1].slot.angle_deg", {}),
    (
        "task for an unknown follower",
        BASE + "[[tasks]]\nat = 10.0\nduration = 5.0\nslots = { follower9 = " + SLOT + " }\n",
        "tasks[0].slots.follower9",
        {},
    ),
    (
        "task for the leader",
        BASE + "[[tasks]]\nat = 10.0\nduration = 5.0\nslots = { leader = " + SLOT + " }\n",
        "tasks[0].slots.leader",
        {},
    ),
    (
        "task with zero duration",
        BASE + "[[tasks]]\nat = 10.0\nduration = 0.0\nslots = { follower1 = " + SLOT + " }\n",
        "tasks[0].duration",
        {},
    ),
    (
        "overlapping tasks",
        BASE
        + "[[tasks]]\nat = 10.0\nduration = 20.0\nslots = { follower1 = "
        + SLOT
        + " }\n"
        + "[[tasks]]\nat = 20.0\nduration = 5.0\nslots = { follower1 = "
        + SLOT
        + " }\n",
        "tasks[1].at",
        {},
    ),
    (
        "link from an unknown vessel",
        BASE + '[[comms.links]]\nfrom = "ghost"\nto = "follower1"\n',
        "comms.links[0].from",
        {},
    ),
    (
        "link to itself",
        BASE + '[[comms.links]]\nfrom = "leader"\nto = "leader"\n',
        "comms.links[0].to",
        {},
    ),
    (
        "partition of an unknown vessel",
        BASE + '[[comms.partitions]]\nvessels = ["follower1", "ghost"]\nstart = 1.0\nend = 2.0\n',
        "comms.partitions[0].vessels[1]",
        {},
    ),
    (
        "partition ending before it starts",
        BASE + '[[comms.partitions]]\nvessels = ["follower1"]\nstart = 5.0\nend = 2.0\n',
        "comms.partitions[0].end",
        {},
    ),
    (
        "fault on an unknown vessel",
        BASE + '[[faults]]\nvessel = "ghost"\nkind = "kill"\nat = 1.0\n',
        "faults[0].vessel",
        {},
    ),
    (
        "unknown fault kind",
        BASE + '[[faults]]\nvessel = "follower1"\nkind = "explode"\nat = 1.0\n',
        "faults[0].kind",
        {},
    ),
    (
        "pause without duration",
        BASE + '[[faults]]\nvessel = "follower1"\nkind = "pause"\nat = 1.0\n',
        "faults[0].duration",
        {},
    ),
    (
        "restart with zero duration",
        BASE + '[[faults]]\nvessel = "follower1"\nkind = "restart"\nat = 1.0\nduration = 0.0\n',
        "faults[0].duration",
        {},
    ),
    ("weights as a list", BASE + "[controller]\nweights = [1.0, 2.0, 0.3, 2.0]\n", "controller.weights", {}),
    ("a weight of no term", BASE + "[controller.weights]\nspeed = 1.0\n", "controller.weights.speed", {}),
    (
        "negative weight",
        BASE + "[controller.weights]\nsafety = -2.0\n",
        "controller.weights.safety",
        {},
    ),
    ("all weights zero", BASE + "[controller.weights]\nattainability = 0\nsafety = 0\nstability = 0\nrapidity = 0\n", "controller.weights", {}),
    ("yaw sign not one", BASE + "[vessel_model]\nyaw_sign = 0.5\n", "vessel_model.yaw_sign", {}),
    ("unknown vessel_model key", BASE + "[vessel_model]\nbeam = 2.6\n", "vessel_model.beam", {}),
    (
        "start inside a static circle",
        BASE + "[[obstacles.static]]\ncenter = [0.0, 30.0]\nradius = 40.0\n",
        "vessels[0].start",
        {},
    ),
    (
        "start within half a hull of a circle",
        BASE + "[[obstacles.static]]\ncenter = [0.0, 12.0]\nradius = 10.0\n",
        "vessels[0].start",
        {},
    ),
    (
        "goal inside a static circle",
        BASE + "[[obstacles.static]]\ncenter = [0.0, 1500.0]\nradius = 40.0\n",
        "vessels[0].goal",
        {},
    ),
    ("start outside the area", BASE + "[area]\nx = [10.0, 100.0]\n", "vessels[0].start", {}),
    (
        "dynamic start inside a circle",
        BASE
        + "[[obstacles.static]]\ncenter = [500.0, 500.0]\nradius = 40.0\n"
        + "[[obstacles.dynamic]]\nstart = [520.0, 500.0]\nheading_deg = 0\nspeed = 1\n",
        "obstacles.dynamic[0].start",
        {},
    ),
    (
        "dynamic id taken by a vessel",
        BASE + '[[obstacles.dynamic]]\nid = "leader"\n' + MOVER,
        "obstacles.dynamic[0].id",
        {},
    ),
    (
        "start inside a map circle",
        BASE + '[map]\ncircles = "m.csv"\n',
        "vessels[1].start",
        {"m.csv": b"-100, -70, 20\n"},
    ),
    ("missing map file", BASE + '[map]\ncircles = "nowhere.csv"\n', "map.circles", {}),
    (
        "malformed map line",
        BASE + '[map]\ncircles = "bad.csv"\n',
        "map.circles",
        {"bad.csv": b"# x, y, r\n500, 500, 40\n500, 500\n"},
    ),
    (
        "map line with zero radius",
        BASE + '[map]\ncircles = "bad.csv"\n',
        "map.circles",
        {"bad.csv": b"500, 500, 0\n"},
    ),
    (
        "binary map file",
        BASE + '[map]\ncircles = "bad.csv"\n',
        "map.circles",
        {"bad.csv": b"\xff\xfe\x00\x01"},
    ),
    ("inline map circle without radius", BASE + "[map]\ncircles = [[500.0, 500.0, 40.0], [1.0, 2.0]]\n", "map.circles[1]", {}),
    ("inline map circle of zero radius", BASE + "[map]\ncircles = [[500.0, 500.0, 0]]\n", "map.circles[0]", {}),
    ("map circles neither file nor list", BASE + "[map]\ncircles = 3\n", "map.circles", {}),
    (
        "zero map scale",
        BASE + '[map]\ncircles = "m.csv"\nscale = 0\n',
        "map.scale",
        {"m.csv": b"500, 500, 40\n"},
    ),
    (
        "random count negative",
        BASE + "[obstacles.random]\ncount = -1\n",
        "obstacles.random.count",
        {},
    ),
    (
        "random radius reversed",
        BASE + "[obstacles.random]\nradius = [60.0, 10.0]\n",
        "obstacles.random.radius",
        {},
    ),
    (
        "random radius zero",
        BASE + "[obstacles.random]\nradius = [0.0, 10.0]\n",
        "obstacles.random.radius",
        {},
    ),
    (
        "random x reversed",
        BASE + "[obstacles.random]\nx = [1000.0, 0.0]\n",
        "obstacles.random.x",
        {},
    ),
    ("toml syntax error", BASE + "[run\nname = 1\n", "", {}),
    ("empty file", "", "vessels", {}),
]


@pytest.mark.parametrize(("text", "key", "files"), [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_a_bad_scenario_fails_naming_file_and_key(tmp_path: Path, text: str, key: str, files: dict[str, bytes]) -> None:
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    path = tmp_path / "case.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load(path)
    err = info.value
    message = str(err)
    assert "\n" not in message
    assert err.file == str(path)
    assert err.key == key
    assert message.startswith(f"{path}: {key}: expected " if key else f"{path}: expected ")


@pytest.mark.parametrize(
    ("write", "expected"),
    [
        (lambda p: None, "an existing scenario file"),
        (lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00"), "a UTF-8 text file"),
        (lambda p: p.write_bytes(b'[run]\nname = "a\x00b"\n'), "a UTF-8 text file"),
        (lambda p: p.mkdir(), "a scenario file"),
    ],
    ids=["missing", "binary", "nul byte", "directory"],
)
def test_an_unreadable_file_fails_naming_the_file(tmp_path: Path, write: Callable[[Path], object], expected: str) -> None:
    path = tmp_path / "case.toml"
    write(path)
    with pytest.raises(ScenarioError) as info:
        load(path)
    assert (info.value.file, info.value.key, info.value.expected) == (str(path), "", expected)
    assert "\n" not in str(info.value)


def test_the_message_reads_like_the_spec() -> None:
    text = edit("distance = 120.0, angle_deg = 55.0", "distance = -5, angle_deg = 55.0")
    with pytest.raises(ScenarioError) as info:
        loads(text, source="scenarios/x.toml")
    assert str(info.value) == "scenarios/x.toml: vessels[1].slot.distance: expected a number > 0, got -5"


def test_messages_name_the_detail_a_user_needs(tmp_path: Path) -> None:
    def message(text: str, files: dict[str, bytes] | None = None) -> str:
        for name, data in (files or {}).items():
            (tmp_path / name).write_bytes(data)
        (tmp_path / "s.toml").write_text(text)
        with pytest.raises(ScenarioError) as info:
            load(tmp_path / "s.toml")
        return str(info.value)

    assert "did you mean 'heading_deg'" in message(edit("goal = [0.0, 1500.0]", "goal = [0.0, 1500.0]\nheading = 9"))
    assert "nowhere.csv" in message(BASE + '[map]\ncircles = "nowhere.csv"\n')
    assert "bad.csv:3" in message(BASE + '[map]\ncircles = "bad.csv"\n', {"bad.csv": b"#\n1, 2, 3\nx\n"})
    assert f"line {BASE.count(chr(10)) + 1}," in message(BASE + "[run\n")
    assert "[[vessels]]" in message("")


def test_a_scenario_error_survives_pickling() -> None:
    import pickle

    err = ScenarioError("f.toml", "run.seed", "an integer >= 0", "-1")
    assert str(pickle.loads(pickle.dumps(err))) == str(err)


# ---------------------------------------------------------------------------------------
# The TOML writer

_keys = st.text(st.characters(exclude_categories=["Cs"]), max_size=8)
_scalars = (
    st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**63 - 1)
    | st.floats(allow_nan=False)
    | st.text(st.characters(exclude_categories=["Cs"]), max_size=12)
)
_values = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(_keys, inner, max_size=3),
    max_leaves=12,
)


@given(
    st.dictionaries(
        _keys,
        _values | st.lists(st.dictionaries(_keys, _values, max_size=3), max_size=3),
        max_size=5,
    )
)
def test_dumps_round_trips_through_tomllib(raw: dict[str, object]) -> None:
    assert tomllib.loads(dumps(raw)) == raw


def test_dumps_writes_floats_exactly() -> None:
    raw = {"run": {"x": 0.1 + 0.2, "tiny": 5e-324, "big": 1e300, "inf": math.inf}}
    assert tomllib.loads(dumps(raw)) == raw

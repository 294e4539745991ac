"""Scenario values: defaults, unit conversions, each section into its fields, and overrides."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from fleet.config import scenario
from fleet.config.scenario import ScenarioError, load, loads
from fleet.core.params import PD, Comms, Controller, Run, VesselModel, Weights
from tests.unit.config.cases import BASE, SCENARIOS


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
            "vessels[follower1].slot.angle_deg=-40",
            "run.name=my-run",
        ],
    )
    assert s.controller.horizon == 10.0
    assert s.comms.loss == 0.3
    assert s.vessel("follower1").slot.angle == pytest.approx(math.radians(-40.0))  # type: ignore[union-attr]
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

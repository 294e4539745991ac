"""The field rules: one per dataclass field, units by key suffix, nested dataclasses as sub-tables."""

from __future__ import annotations

import dataclasses
import math
import typing

import pytest

from fleet.config.rules import DEG, ELSEWHERE, RULES, keys, read
from fleet.config.scenario import ScenarioError, loads
from fleet.config.tables import Table
from fleet.core.params import PD, Burst, Comms, Controller, VesselModel, Weights
from tests.unit.config.cases import BASE


@pytest.mark.parametrize("cls", list(RULES), ids=lambda c: c.__name__)
def test_every_field_has_one_rule_and_no_rule_is_stale(cls: type) -> None:
    names = {f.name for f in dataclasses.fields(cls)}
    assert set(RULES[cls]) | set(ELSEWHERE.get(cls, ())) == names
    assert not set(RULES[cls]) & set(ELSEWHERE.get(cls, ()))


def test_a_sub_table_rule_is_on_a_dataclass_field_and_only_there() -> None:
    for cls, by_name in RULES.items():
        hints = typing.get_type_hints(cls)
        for name, rule in by_name.items():
            holds = [t for t in (hints[name], *getattr(hints[name], "__args__", ())) if dataclasses.is_dataclass(t)]
            assert (rule.read is None) == bool(holds), (cls.__name__, name)


def test_radian_fields_are_written_in_degrees_and_keep_their_names_otherwise() -> None:
    assert keys(VesselModel)[14:20] == ["max_delta_deg", "max_rpm", "astern_rpm", "rpm_rate", "delta_rate_deg", "yaw_sign"]
    assert "delta_step_deg" in keys(Controller) and "rpm_step" in keys(Controller)
    assert [k for k in keys(Controller) if k.endswith("_deg")] == [
        "delta_step_deg", "heading_window_deg", "window_slack_deg", "unwind_after_deg", "steer_to_deg"
    ]
    assert DEG.to_field(180.0) == math.pi


def test_a_table_is_read_into_its_dataclass_by_field() -> None:
    t = Table("f.toml", "controller", {"horizon": 10, "delta_step_deg": 2.0, "pd": {"kd": 0.5}, "weights": {"safety": 1}})
    c = read(t, Controller)
    # 2 deg = 2 * pi / 180 rad; the rest keeps its default
    assert c == dataclasses.replace(
        Controller(), horizon=10.0, delta_step=math.radians(2.0), pd=PD(kd=0.5), weights=Weights(safety=1.0)
    )
    assert isinstance(c.horizon, float)


def test_a_base_keeps_what_the_table_leaves_out() -> None:
    base = VesselModel(length=8.0)
    assert read(Table("f.toml", "vessel_model", {"m11": 3000}), VesselModel, base) == dataclasses.replace(base, m11=3000.0)
    assert read(Table("f.toml", "vessel_model", {}), VesselModel, base) == base


def test_an_optional_sub_table_starts_from_its_dataclass_defaults() -> None:
    assert read(Table("f.toml", "comms", {"burst": {"enter": 0.1}}), Comms).burst == Burst(enter=0.1)
    assert read(Table("f.toml", "comms", {}), Comms).burst is None


@pytest.mark.parametrize(
    ("toml", "key", "says"),
    [
        ("[controller]\npd = 3\n", "controller.pd", "a table of PD settings (kp, kd, max_correction, hazard_gate, gate_band, hazard_release, target_slew)"),
        ("[controller.pd]\nmax_corection = 1\n", "controller.pd.max_corection", "did you mean 'max_correction'?"),
        ("[controller.weights]\nsafty = 1\n", "controller.weights.safty", "did you mean 'safety'?"),
        ("[controller]\ndelta_step = 1\n", "controller.delta_step", "did you mean 'delta_step_deg'?"),
        ("[controller.pd]\nhazard_gate = 1.5\n", "controller.pd.hazard_gate", "a number in [0, 1], got 1.5"),
        ("[comms]\nburst = []\n", "comms.burst", "a table of Gilbert-Elliott burst loss (enter, leave, loss_in_burst)"),
        ("[vessel_model]\nmax_delta_deg = 90\n", "vessel_model.max_delta_deg", "a number in (0, 90), got 90"),
        ("[vessel_model]\nthrust_deduction = 1\n", "vessel_model.thrust_deduction", "a number in [0, 1), got 1"),
        ('[controller]\nsteering = "spin"\n', "controller.steering", '"hold" | "ramp", got "spin"'),
        ("[controller]\ndetour = 1\n", "controller.detour", "true or false, got 1"),
    ],
)
def test_a_rule_names_the_key_with_its_unit_and_what_it_expects(toml: str, key: str, says: str) -> None:
    with pytest.raises(ScenarioError) as info:
        loads(BASE + toml, source="s.toml")
    assert info.value.key == key
    assert says in str(info.value)

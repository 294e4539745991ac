"""A rule for every parameter field, and the reader that builds a dataclass from its table.

The reader walks `dataclasses.fields`: the key is the field's name, the default the field's
default, and a field whose type is a frozen dataclass is a sub-table (``[controller.pd]``).
`RULES` adds only what the dataclass cannot say: the check on the value and its unit.

Units: a field held in radians is written in degrees under ``<name>_deg`` (`DEG`). Thruster
speeds are r/min in the file and in the program (`RPM`), and their names say so already
(``max_rpm``, ``rpm_step``), so they keep them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

from fleet.config.tables import ANY, MISSING, NON_NEGATIVE, POSITIVE, PROBABILITY, Check, Table
from fleet.core.params import (
    PD,
    Burst,
    Circle,
    Colregs,
    Comms,
    Controller,
    Environment,
    Evaluation,
    Mover,
    RandomField,
    Run,
    Slot,
    VesselModel,
    Weights,
)

__all__ = ["DEG", "ELSEWHERE", "RPM", "RULES", "SI", "Rule", "Unit", "keys", "read", "read_fields"]

P = TypeVar("P")


@dataclasses.dataclass(frozen=True)
class Unit:
    """How the file spells a field's unit: a suffix on the key, and the conversion into the field."""

    name: str
    suffix: str
    to_field: Callable[[float], float]


SI = Unit("SI", "", lambda x: x)  # metres, seconds, kilograms: the file holds what the field holds
DEG = Unit("deg", "_deg", math.radians)  # degrees in the file, radians in the field
RPM = Unit("r/min", "", lambda x: x)  # r/min in the file and in the field
DEGS = Unit("deg", "_deg", lambda xs: tuple(math.radians(x) for x in xs))  # a list of angles


@dataclasses.dataclass(frozen=True)
class Rule:
    """How one field's key is read and checked (`read` raises naming the key), or a sub-table.

    `read` is None for a field whose type is a dataclass: `what` then says what the sub-table
    holds. `default` is the file's default for a field the dataclass leaves required.
    """

    read: Callable[[Table, str], Any] | None
    unit: Unit = SI
    default: Any = MISSING
    what: str = "a table"


def number(check: Check = ANY, unit: Unit = SI, default: Any = MISSING) -> Rule:
    return Rule(lambda t, key: t.number(key, rule=check), unit, default)


def integer(expected: str, ok: Callable[[int], bool], default: Any = MISSING) -> Rule:
    return Rule(lambda t, key: t.integer(key, MISSING, expected, ok), default=default)


def interval(check: Check = ANY, strict: bool = True, default: Any = MISSING) -> Rule:
    return Rule(lambda t, key: t.interval(key, rule=check, strict=strict), default=default)


def angles(check: Check) -> Rule:
    """A list of angles in degrees (any length, empty too), each passing `check`."""
    return Rule(lambda t, key: t.numbers(key, None, MISSING, check, "a list of angles in degrees"), DEGS)


def choice(*options: str) -> Rule:
    return Rule(lambda t, key: t.string(key, choices=options))


def table(what: str) -> Rule:
    return Rule(None, what=what)


FLAG = Rule(lambda t, key: t.boolean(key))
NAME = Rule(lambda t, key: t.ident(key))
POINT = Rule(lambda t, key: t.point(key))


def _in(low: float, high: float, closed: str) -> Check:
    """A number in an interval written like "[)" for low <= x < high."""
    lo_ok = (lambda x: x >= low) if closed[0] == "[" else (lambda x: x > low)
    hi_ok = (lambda x: x <= high) if closed[1] == "]" else (lambda x: x < high)
    return Check(f"a number in {closed[0]}{low:g}, {high:g}{closed[1]}", lambda x: lo_ok(x) and hi_ok(x))


RULES: dict[type, dict[str, Rule]] = {
    VesselModel: {
        "length": number(POSITIVE),
        "m11": number(POSITIVE),
        "m22": number(POSITIVE),
        "m33": number(POSITIVE),
        "d11": number(POSITIVE),
        "d22": number(POSITIVE),
        "d33": number(POSITIVE),
        "rho": number(POSITIVE),
        "propeller_diameter": number(POSITIVE),
        "k_t": number(POSITIVE),
        "thrust_deduction": number(_in(0, 1, "[)")),
        "steering_zeta": number(POSITIVE),
        "steering_omega": number(POSITIVE),
        "steering_gain": number(POSITIVE),
        "max_delta": number(_in(0, 90, "()"), DEG),
        "max_rpm": number(POSITIVE, RPM),
        "astern_rpm": number(NON_NEGATIVE, RPM),
        "rpm_rate": number(POSITIVE, RPM),
        "delta_rate": number(POSITIVE, DEG),
        "yaw_sign": number(Check("+1 or -1", lambda x: x in (1.0, -1.0))),
        "frontal_area": number(NON_NEGATIVE),
        "lateral_area": number(NON_NEGATIVE),
        "wind_cx": number(NON_NEGATIVE),
        "wind_cy": number(NON_NEGATIVE),
        "wind_cn": number(ANY),
    },
    PD: {
        "kp": number(NON_NEGATIVE),
        "kd": number(NON_NEGATIVE),
        "max_correction": number(NON_NEGATIVE),
        "hazard_gate": number(_in(0, 1, "[]")),
        "gate_band": number(_in(0, 1, "[]")),
        "hazard_release": number(POSITIVE),
        "target_slew": number(POSITIVE),
    },
    Weights: {
        "attainability": number(NON_NEGATIVE),
        "safety": number(NON_NEGATIVE),
        "stability": number(NON_NEGATIVE),
        "rapidity": number(NON_NEGATIVE),
        "tracking": number(NON_NEGATIVE),
        "colregs": number(NON_NEGATIVE),
    },
    Colregs: {
        "cpa_distance": number(POSITIVE),
        "cpa_time": number(POSITIVE),
        "act_range": number(NON_NEGATIVE),
        "act_time": number(NON_NEGATIVE),
        "alter": number(_in(0, 180, "(]"), DEG),
        "slow": number(_in(0, 1, "(]")),
        "turn_scale": number(_in(0, 180, "(]"), DEG),
        "pass_distance": number(NON_NEGATIVE),
    },
    Controller: {
        "horizon": number(POSITIVE),
        "prediction_step": number(POSITIVE),
        "detection_range": number(POSITIVE),
        "safety_range": number(POSITIVE),
        "delta_step": number(POSITIVE, DEG),
        "rpm_step": number(POSITIVE, RPM),
        "weights": table("a table of weights by term name"),
        "rpm_margin": number(NON_NEGATIVE, RPM),
        "pd": table("a table of PD settings"),
        "goal_radius": number(POSITIVE),
        "deform_spacing": number(NON_NEGATIVE),
        "peer_margin": number(NON_NEGATIVE),
        "steering": choice("hold", "ramp"),
        "lag_tolerance": number(NON_NEGATIVE),
        "follow_trail": FLAG,
        "detour": FLAG,
        "detour_margin": number(NON_NEGATIVE),
        "peer_range": number(POSITIVE),
        "report_timeout": number(POSITIVE),
        "command_timeout": number(POSITIVE),
        "formation": choice("track", "paper"),
        "tracking_scale": number(POSITIVE),
        "speed_levels": integer("an integer >= 0", lambda x: x >= 0),
        "wait_span": number(POSITIVE),
        "wait_floor": number(_in(0, 1, "(]")),
        "wait_timeout": number(POSITIVE),
        "wait_budget": number(NON_NEGATIVE),
        "wait_closing": number(NON_NEGATIVE),
        "slot_speed": number(NON_NEGATIVE),
        "slot_slack": number(NON_NEGATIVE),
        "route": FLAG,
        "route_lookahead": number(POSITIVE),
        "change_rate": number(POSITIVE),
        "change_stagger": number(NON_NEGATIVE),
        "change_ahead": number(POSITIVE),
        "heading_window": number(_in(0, 180, "(]"), DEG),
        "window_slack": number(_in(0, 360, "[]"), DEG),
        "window_clear": number(NON_NEGATIVE),
        "unwind_after": number(_in(0, 360, "(]"), DEG),
        "steer_to": angles(_in(-90, 90, "()")),
        "colregs": table("a table of COLREGs term settings"),
        "estimate_current": FLAG,
        "estimate_time": number(POSITIVE),
        "escape": FLAG,
    },
    Environment: {
        "current_speed": number(NON_NEGATIVE),
        "current_direction": number(ANY, DEG),
        "current_sigma": number(NON_NEGATIVE),
        "current_tau": number(POSITIVE),
        "wind_speed": number(NON_NEGATIVE),
        "wind_direction": number(ANY, DEG),
    },
    Run: {
        "name": NAME,
        "duration": number(POSITIVE),
        "seed": integer("an integer >= 0", lambda x: x >= 0),
        "control_interval": number(POSITIVE),
        "physics_step": number(POSITIVE),
    },
    Slot: {
        "distance": number(POSITIVE),
        "angle": number(_in(-180, 180, "[]"), DEG),
        "priority": integer("an integer >= 1", lambda x: x >= 1),
    },
    Circle: {"center": POINT, "radius": number(POSITIVE)},
    Mover: {
        "id": NAME,  # the scenario numbers them: DO1, DO2, ...
        "start": POINT,
        "heading": number(ANY, DEG),
        "speed": number(NON_NEGATIVE),
        "radius": number(POSITIVE, default=20.0),
    },
    RandomField: {
        "count": integer("an integer >= 0", lambda x: x >= 0, default=30),
        "radius": interval(POSITIVE, strict=False, default=(10.0, 60.0)),
        "x": interval(default=(0.0, 1000.0)),
        "y": interval(default=(0.0, 1000.0)),
        "clearance": number(NON_NEGATIVE),
    },
    Burst: {
        "enter": number(PROBABILITY),
        "leave": number(PROBABILITY),
        "loss_in_burst": number(PROBABILITY),
    },
    Comms: {
        "latency": number(NON_NEGATIVE),
        "jitter": number(NON_NEGATIVE),
        "loss": number(PROBABILITY),
        "burst": table("a table of Gilbert-Elliott burst loss"),
    },
    Evaluation: {
        "encounter": number(POSITIVE),
        "near_miss": number(ANY),
        "collision": number(ANY),
        "alter": number(_in(0, 180, "()"), DEG),
        "slow": number(_in(0, 1, "()")),
        "action_range": number(POSITIVE),
    },
}
# fields that refer to vessels by id or hold arrays of tables: the scenario assembles them
ELSEWHERE: dict[type, tuple[str, ...]] = {Comms: ("links", "partitions")}


def _check_run(t: Table, run: Run) -> None:
    steps = run.control_interval / run.physics_step
    if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0) or round(steps) < 1:
        expected = f"a whole multiple of physics_step ({run.physics_step!r} s)"
        raise t.error("control_interval", expected, run.control_interval)


def _check_controller(t: Table, c: Controller) -> None:
    if c.prediction_step > c.horizon:
        raise t.error("prediction_step", f"a number <= horizon ({c.horizon!r})", c.prediction_step)
    if c.safety_range > c.detection_range:
        raise t.error("safety_range", f"a number <= detection_range ({c.detection_range!r})", c.safety_range)


def _check_weights(t: Table, w: Weights) -> None:
    if not any(dataclasses.astuple(w)):
        raise t.whole_error("weights >= 0, not all zero")


def _check_evaluation(t: Table, e: Evaluation) -> None:
    if not e.near_miss < e.encounter:
        raise t.error("near_miss", f"a number < encounter ({e.encounter!r})", e.near_miss)
    if not e.collision < e.near_miss:
        raise t.error("collision", f"a number < near_miss ({e.near_miss!r})", e.collision)


# checks across the fields of one table, run once every field has passed its own rule
CHECKS: dict[type, Callable[[Table, Any], None]] = {
    Run: _check_run,
    Controller: _check_controller,
    Weights: _check_weights,
    Evaluation: _check_evaluation,
}


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _dataclass_in(hint: Any) -> type:
    """The dataclass a field holds (``PD``, or ``Burst`` from ``Burst | None``)."""
    for candidate in (hint, *typing.get_args(hint)):
        if dataclasses.is_dataclass(candidate) and isinstance(candidate, type):
            return candidate
    raise TypeError(f"a sub-table rule on a field of type {hint!r}")


def keys(cls: type) -> list[str]:
    """The keys of `cls`'s table in the file, in field order."""
    rules = RULES[cls]
    return [f.name + rules[f.name].unit.suffix for f in dataclasses.fields(cls) if f.name in rules]


def _default(f: dataclasses.Field[Any], rule: Rule, base: object, defaults: Mapping[str, Any]) -> Any:
    if f.name in defaults:
        return defaults[f.name]
    if base is not None:
        return getattr(base, f.name)
    if rule.default is not MISSING:
        return rule.default
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return MISSING


def read_fields(
    t: Table, cls: type[P], base: P | None = None, skip: Sequence[str] = (), defaults: Mapping[str, Any] | None = None
) -> P:
    """`cls` from the keys of `t`, each by its rule; an absent key keeps `base`'s value or the default.

    Leaves `t` open: the caller may read more keys from it before `Table.done`.
    """
    rules = RULES[cls]
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name in skip or f.name in ELSEWHERE.get(cls, ()):
            continue
        rule = rules[f.name]
        key = f.name + rule.unit.suffix
        default = _default(f, rule, base, defaults or {})
        if rule.read is None:
            values[f.name] = _sub_table(t, key, _dataclass_in(_hints(cls)[f.name]), default, rule.what)
        elif t.has(key) or default is MISSING:
            values[f.name] = rule.unit.to_field(rule.read(t, key))
        else:
            t.read.add(key)
            values[f.name] = default
    if base is None:
        return cls(**values)
    return dataclasses.replace(base, **values)  # type: ignore[type-var]


def _sub_table(t: Table, key: str, cls: type, default: Any, what: str) -> Any:
    if not t.has(key):
        t.read.add(key)
        return default
    sub = t.table(key, expected=f"{what} ({', '.join(keys(cls))})")
    assert sub is not None
    return read(sub, cls, default if isinstance(default, cls) else None)


def read(t: Table, cls: type[P], base: P | None = None, defaults: Mapping[str, Any] | None = None) -> P:
    """`cls` from the whole of `t`: every field by its rule, then no unknown keys, then `CHECKS`."""
    out = read_fields(t, cls, base, defaults=defaults)
    t.done()
    check = CHECKS.get(cls)
    if check is not None:
        check(t, out)
    return out

"""Scenario files: TOML in, a validated frozen `fleet.core.params.Scenario` out.

The file's layout and defaults are in docs/spec.md ("Scenario file"). Degrees are spelled
``*_deg`` in the file and converted to radians into the field without the suffix. Every
failure is a `ScenarioError` whose one-line message names the file, the dotted key (with
indices, ``vessels[2].slot``) and what was expected. `Scenario.text` is `dumps` of the raw
table with overrides applied and the map's circles written inline, so ``loads(s.text)``
rebuilds the same scenario anywhere: in a run directory, or on a node of another machine.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from datetime import date, datetime, time
from pathlib import Path
from typing import Any

from fleet.core.params import (
    PD,
    Burst,
    Circle,
    Comms,
    Controller,
    Fault,
    Link,
    Mover,
    Partition,
    RandomField,
    Run,
    Scenario,
    Slot,
    Task,
    Vessel,
    VesselModel,
    Weights,
)

__all__ = ["ScenarioError", "dumps", "load", "loads"]

DEFAULT_AREA = ((-200.0, 2200.0), (-200.0, 2000.0))
FAULT_KINDS = ("kill", "pause", "restart")
_NAME = re.compile(r"[A-Za-z0-9_-]+")  # ids, run names and TOML bare keys
_OVERRIDE_PART = re.compile(r"([A-Za-z0-9_-]+)((?:\[[^\[\]]+\])*)")
_MISSING: Any = object()


class ScenarioError(Exception):
    """A scenario that cannot be run: names the file, the dotted key and what was expected.

    `key` is "" when the whole file is at fault (missing, not UTF-8, not TOML); `got` is the
    offending value as written in the message, or None.
    """

    def __init__(self, file: str, key: str, expected: str, got: str | None = None) -> None:
        super().__init__(file, key, expected, got)
        self.file = file
        self.key = key
        self.expected = expected
        self.got = got

    def __str__(self) -> str:
        where = f"{self.file}: {self.key}" if self.key else self.file
        text = f"{where}: expected {self.expected}"
        if self.got is not None:
            text += f", got {self.got}"
        return " ".join(text.split())  # one line, whatever the parts held


# ---------------------------------------------------------------------------------------
# Reading one table


@dataclasses.dataclass(frozen=True)
class _Rule:
    """A constraint on a number: what the message says is expected, and the test."""

    expected: str
    ok: Callable[[float], bool]


ANY = _Rule("a number", lambda x: True)
POSITIVE = _Rule("a number > 0", lambda x: x > 0)
NON_NEGATIVE = _Rule("a number >= 0", lambda x: x >= 0)
PROBABILITY = _Rule("a probability in [0, 1]", lambda x: 0 <= x <= 1)


def _is_number(value: object, rule: _Rule) -> bool:
    """A finite int or float (never a bool) that satisfies `rule`."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and rule.ok(float(value))


def _show(value: object) -> str:
    """The value as it would be written in TOML, cut short for a message."""
    text = _value(value) if isinstance(value, (str, int, float, list, tuple, dict)) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _Table:
    """One TOML table being read: its dotted key, its values and which keys were read."""

    def __init__(self, file: str, key: str, data: Mapping[str, Any]) -> None:
        self.file = file
        self.key = key
        self.data = data
        self.read: set[str] = set()

    def path(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def error(self, name: str, expected: str, value: object = _MISSING) -> ScenarioError:
        got = "nothing" if value is _MISSING else _show(value)
        return ScenarioError(self.file, self.path(name), expected, got)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: object = _MISSING, expected: str = "a value") -> Any:
        """The value under `name` (marked read); `default` if absent, an error if required."""
        self.read.add(name)
        if name in self.data:
            return self.data[name]
        if default is _MISSING:
            raise self.error(name, expected)
        return default

    def boolean(self, name: str, default: Any = _MISSING) -> Any:
        """true or false."""
        value = self.raw(name, default, "true or false")
        if not isinstance(value, bool):
            raise self.error(name, "true or false", value)
        return value

    def number(self, name: str, default: Any = _MISSING, rule: _Rule = ANY) -> Any:
        """A finite number (an int is fine, a bool is not) that satisfies `rule`, as float."""
        if name not in self.data:
            return self.raw(name, default, rule.expected)
        value = self.raw(name)
        return self._check_number(name, value, rule)

    def _check_number(self, name: str, value: object, rule: _Rule) -> float:
        if not _is_number(value, rule):
            raise self.error(name, rule.expected, value)
        return float(value)  # type: ignore[arg-type]

    def integer(self, name: str, default: Any, expected: str, ok: Callable[[int], bool]) -> Any:
        """An int (not a bool, not a float) that satisfies `ok`."""
        if name not in self.data:
            return self.raw(name, default, expected)
        value = self.raw(name)
        if isinstance(value, bool) or not isinstance(value, int) or not ok(value):
            raise self.error(name, expected, value)
        return value

    def string(self, name: str, default: Any = _MISSING, choices: Sequence[str] = ()) -> Any:
        """A string, one of `choices` when given."""
        expected = " | ".join(f'"{c}"' for c in choices) if choices else "a string"
        if name not in self.data:
            return self.raw(name, default, expected)
        value = self.raw(name)
        if not isinstance(value, str) or (choices and value not in choices):
            raise self.error(name, expected, value)
        return value

    def ident(self, name: str, default: Any = _MISSING) -> Any:
        """A name of letters, digits, '_' or '-' (it ends up in bus keys and directory names)."""
        expected = "a name of letters, digits, '_' or '-'"
        value = self.raw(name, default, expected)
        if not isinstance(value, str) or not _NAME.fullmatch(value):
            raise self.error(name, expected, value)
        return value

    def numbers(self, name: str, count: int, default: Any, rule: _Rule, what: str) -> Any:
        """A list of `count` numbers, each satisfying `rule`, as a tuple of floats."""
        each = rule.expected.replace("a number", "each", 1)
        expected = what + (f" ({each})" if rule is not ANY else "")
        if name not in self.data:
            return self.raw(name, default, expected)
        value = self.raw(name)
        if not isinstance(value, list) or len(value) != count:
            raise self.error(name, expected, value)
        if not all(_is_number(item, rule) for item in value):
            raise self.error(name, expected, value)
        return tuple(float(item) for item in value)

    def point(self, name: str, default: Any = _MISSING) -> Any:
        """An [x, y] point in metres."""
        return self.numbers(name, 2, default, ANY, "a point [x, y]")

    def interval(self, name: str, default: Any, rule: _Rule = ANY, strict: bool = True) -> Any:
        """A [min, max] pair with min < max (min <= max when not `strict`)."""
        pair = self.numbers(name, 2, default, rule, "a range [min, max]")
        if name in self.data and (pair[0] >= pair[1] if strict else pair[0] > pair[1]):
            order = "min < max" if strict else "min <= max"
            raise self.error(name, f"a range [min, max] with {order}", self.data[name])
        return pair

    def table(self, name: str, required: bool = False) -> _Table | None:
        """The sub-table under `name`, None when absent and not required."""
        if name not in self.data and not required:
            self.read.add(name)
            return None
        value = self.raw(name, expected="a table")
        if not isinstance(value, dict):
            raise self.error(name, "a table", value)
        return _Table(self.file, self.path(name), value)

    def tables(self, name: str) -> list[_Table]:
        """The array of tables under `name`, each keyed ``name[i]``; [] when absent."""
        value = self.raw(name, [])
        if not isinstance(value, list):
            raise self.error(name, "an array of tables", value)
        out = []
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                raise self.error(f"{name}[{i}]", "a table", item)
            out.append(_Table(self.file, f"{self.path(name)}[{i}]", item))
        return out

    def done(self, also: Sequence[str] = ()) -> None:
        """Fail on the first key that was not read (a misspelling, usually)."""
        for name in self.data:
            if name not in self.read:
                known = sorted(self.read | set(also))
                close = difflib.get_close_matches(name, known, n=1)
                if close:
                    expected = f"a known key (did you mean '{close[0]}'?)"
                else:
                    expected = "one of " + ", ".join(known) if known else "no keys here"
                raise ScenarioError(self.file, self.path(name), expected, "an unknown key")


# ---------------------------------------------------------------------------------------
# Sections


def _run(t: _Table | None) -> Run:
    if t is None:
        return Run()
    d = Run()
    run = Run(
        name=t.ident("name", d.name),
        duration=t.number("duration", d.duration, POSITIVE),
        seed=t.integer("seed", d.seed, "an integer >= 0", lambda x: x >= 0),
        control_interval=t.number("control_interval", d.control_interval, POSITIVE),
        physics_step=t.number("physics_step", d.physics_step, POSITIVE),
    )
    t.done()
    steps = run.control_interval / run.physics_step
    if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0) or round(steps) < 1:
        raise t.error(
            "control_interval",
            f"a whole multiple of physics_step ({run.physics_step!r} s)",
            run.control_interval,
        )
    return run


def _area(t: _Table | None) -> tuple[tuple[float, float], tuple[float, float]]:
    if t is None:
        return DEFAULT_AREA
    area = (t.interval("x", DEFAULT_AREA[0]), t.interval("y", DEFAULT_AREA[1]))
    t.done()
    return area


# vessel_model keys in the file -> (field, rule, degrees?)
_MODEL_KEYS: dict[str, tuple[str, _Rule, bool]] = {
    "length": ("length", POSITIVE, False),
    "m11": ("m11", POSITIVE, False),
    "m22": ("m22", POSITIVE, False),
    "m33": ("m33", POSITIVE, False),
    "d11": ("d11", POSITIVE, False),
    "d22": ("d22", POSITIVE, False),
    "d33": ("d33", POSITIVE, False),
    "rho": ("rho", POSITIVE, False),
    "propeller_diameter": ("propeller_diameter", POSITIVE, False),
    "k_t": ("k_t", POSITIVE, False),
    "thrust_deduction": (
        "thrust_deduction",
        _Rule("a number in [0, 1)", lambda x: 0 <= x < 1),
        False,
    ),
    "steering_zeta": ("steering_zeta", POSITIVE, False),
    "steering_omega": ("steering_omega", POSITIVE, False),
    "steering_gain": ("steering_gain", POSITIVE, False),
    "max_delta_deg": ("max_delta", _Rule("a number in (0, 90)", lambda x: 0 < x < 90), True),
    "max_rpm": ("max_rpm", POSITIVE, False),
    "rpm_rate": ("rpm_rate", POSITIVE, False),
    "delta_rate_deg": ("delta_rate", POSITIVE, True),
    "yaw_sign": ("yaw_sign", _Rule("+1 or -1", lambda x: x in (1.0, -1.0)), False),
}


def _model(t: _Table, base: VesselModel, keys: Sequence[str]) -> VesselModel:
    """`base` with the vessel_model keys of `t` (those in `keys`) applied."""
    changes: dict[str, float] = {}
    for key in keys:
        if t.has(key):
            name, rule, degrees = _MODEL_KEYS[key]
            value = t.number(key, rule=rule)
            changes[name] = math.radians(value) if degrees else value
    return dataclasses.replace(base, **changes) if changes else base


def _weights(t: _Table, default: Weights) -> Weights:
    """`[controller.weights]`: one weight per cost term, by name; not all zero."""
    if t.has("weights") and not isinstance(t.data["weights"], Mapping):
        names = ", ".join(f.name for f in dataclasses.fields(Weights))
        raise t.error("weights", f"a table of weights by term name ({names})", t.data["weights"])
    w = t.table("weights")
    if w is None:
        return default
    out = Weights(**{f.name: w.number(f.name, getattr(default, f.name), NON_NEGATIVE) for f in dataclasses.fields(Weights)})
    w.done()
    if not any(dataclasses.astuple(out)):
        raise t.error("weights", "weights >= 0, not all zero", t.data["weights"])
    return out


def _controller(t: _Table | None) -> Controller:
    d = Controller()
    if t is None:
        return d
    pd = t.table("pd")
    dp = PD()
    if pd is not None:
        gate = _Rule("a number in [0, 1]", lambda x: 0 <= x <= 1)
        pd_params = PD(
            kp=pd.number("kp", dp.kp, NON_NEGATIVE),
            kd=pd.number("kd", dp.kd, NON_NEGATIVE),
            max_correction=pd.number("max_correction", dp.max_correction, NON_NEGATIVE),
            hazard_gate=pd.number("hazard_gate", dp.hazard_gate, gate),
        )
        pd.done()
    else:
        pd_params = dp
    delta_step = t.number("delta_step_deg", None, POSITIVE)
    weights = _weights(t, d.weights)
    controller = Controller(
        horizon=t.number("horizon", d.horizon, POSITIVE),
        prediction_step=t.number("prediction_step", d.prediction_step, POSITIVE),
        detection_range=t.number("detection_range", d.detection_range, POSITIVE),
        safety_range=t.number("safety_range", d.safety_range, POSITIVE),
        delta_step=d.delta_step if delta_step is None else math.radians(delta_step),
        rpm_step=t.number("rpm_step", d.rpm_step, POSITIVE),
        weights=weights,
        rpm_margin=t.number("rpm_margin", d.rpm_margin, NON_NEGATIVE),
        pd=pd_params,
        goal_radius=t.number("goal_radius", d.goal_radius, POSITIVE),
        deform_spacing=t.number("deform_spacing", d.deform_spacing, NON_NEGATIVE),
        peer_margin=t.number("peer_margin", d.peer_margin, NON_NEGATIVE),
        peer_range=t.number("peer_range", d.peer_range, POSITIVE),
        detour=t.boolean("detour", d.detour),
        follow_trail=t.boolean("follow_trail", d.follow_trail),
        lag_tolerance=t.number("lag_tolerance", d.lag_tolerance, NON_NEGATIVE),
        detour_margin=t.number("detour_margin", d.detour_margin, NON_NEGATIVE),
        steering=t.string("steering", d.steering, ("hold", "ramp")),
        report_timeout=t.number("report_timeout", d.report_timeout, POSITIVE),
        command_timeout=t.number("command_timeout", d.command_timeout, POSITIVE),
    )
    t.done()
    if controller.prediction_step > controller.horizon:
        raise t.error(
            "prediction_step",
            f"a number <= horizon ({controller.horizon!r})",
            controller.prediction_step,
        )
    if controller.safety_range > controller.detection_range:
        raise t.error(
            "safety_range",
            f"a number <= detection_range ({controller.detection_range!r})",
            controller.safety_range,
        )
    return controller


def _slot(t: _Table | None, parent: _Table, name: str) -> Slot:
    if t is None:
        raise parent.error(name, "a slot table { distance, angle_deg, priority }")
    slot = Slot(
        distance=t.number("distance", rule=POSITIVE),
        angle=math.radians(t.number("angle_deg", rule=_Rule("a number in [-180, 180]", lambda x: -180 <= x <= 180))),
        priority=t.integer("priority", _MISSING, "an integer >= 1", lambda x: x >= 1),
    )
    t.done()
    return slot


_VESSEL_MODEL_KEYS = tuple(k for k in _MODEL_KEYS if k != "max_rpm")


def _vessel(t: _Table, base: VesselModel) -> Vessel:
    vessel_id = t.ident("id")
    role = t.string("role", choices=("leader", "follower"))
    start = t.point("start")
    heading = math.radians(t.number("heading_deg", 90.0))
    model = _model(t, base, _VESSEL_MODEL_KEYS)
    goal = t.point("goal", None)
    max_rpm_rule = _Rule(
        f"a number in (0, {model.max_rpm!r}] (the model's max_rpm)",
        lambda x: 0 < x <= model.max_rpm,
    )
    max_rpm = t.number("max_rpm", None, max_rpm_rule)
    slot_table = t.table("slot")
    if role == "leader":
        if goal is None:
            raise t.error("goal", "a point [x, y] (the leader needs a goal)")
        if slot_table is not None:
            raise t.error("slot", "no slot on the leader (slots place followers)", t.data["slot"])
        slot = None
    else:
        if goal is not None:
            raise t.error("goal", "no goal on a follower (its end area is its slot)", t.data["goal"])
        if max_rpm is not None:
            raise t.error(
                "max_rpm",
                "max_rpm only on the leader (n_Lm); a follower's limit is its model's",
                t.data["max_rpm"],
            )
        slot = _slot(slot_table, t, "slot")
    t.done(also=_VESSEL_MODEL_KEYS)
    return Vessel(
        id=vessel_id,
        role=role,
        start=start,
        heading=heading,
        model=model,
        goal=goal,
        max_rpm=max_rpm,
        slot=slot,
    )


def _vessels(root: _Table, base: VesselModel) -> tuple[Vessel, ...]:
    tables = root.tables("vessels")
    if not tables:
        raise root.error(
            "vessels",
            "a scenario with at least one [[vessels]] table",
            root.data.get("vessels", _MISSING),
        )
    vessels = tuple(_vessel(t, base) for t in tables)
    seen: dict[str, int] = {}
    for i, v in enumerate(vessels):
        if v.id in seen:
            raise ScenarioError(
                root.file,
                f"vessels[{i}].id",
                f"a unique id (vessels[{seen[v.id]}] has it)",
                _show(v.id),
            )
        seen[v.id] = i
    leaders = [i for i, v in enumerate(vessels) if v.role == "leader"]
    if len(leaders) != 1:
        where = ", ".join(f"vessels[{i}]" for i in leaders) or "none"
        raise ScenarioError(root.file, "vessels", 'exactly one vessel with role = "leader"', where)
    return vessels


def _obstacles(
    t: _Table | None,
) -> tuple[RandomField | None, tuple[Circle, ...], tuple[Mover, ...]]:
    if t is None:
        return None, (), ()
    field = None
    r = t.table("random")
    if r is not None:
        field = RandomField(
            count=r.integer("count", 30, "an integer >= 0", lambda x: x >= 0),
            radius=r.interval("radius", (10.0, 60.0), POSITIVE, strict=False),
            x=r.interval("x", (0.0, 1000.0)),
            y=r.interval("y", (0.0, 1000.0)),
            clearance=r.number("clearance", 60.0, NON_NEGATIVE),
        )
        r.done()
    static = []
    for s in t.tables("static"):
        static.append(Circle(center=s.point("center"), radius=s.number("radius", rule=POSITIVE)))
        s.done()
    movers = []
    seen: dict[str, int] = {}
    for i, m in enumerate(t.tables("dynamic")):
        mover = Mover(
            id=m.ident("id", f"DO{i + 1}"),
            start=m.point("start"),
            heading=math.radians(m.number("heading_deg")),
            speed=m.number("speed", rule=NON_NEGATIVE),
            radius=m.number("radius", 20.0, POSITIVE),
        )
        m.done()
        if mover.id in seen:
            raise m.error("id", f"a unique id (obstacles.dynamic[{seen[mover.id]}] has it)", mover.id)
        seen[mover.id] = i
        movers.append(mover)
    t.done()
    return field, tuple(static), tuple(movers)


def _map(t: _Table | None, base_dir: Path) -> tuple[tuple[Circle, ...], list[list[float]] | None]:
    """The map's circles, scaled, and its rows [x, y, radius] as read, for `Scenario.text`.

    ``circles`` is a file of ``x, y, radius`` lines (relative to the scenario) or, as
    `Scenario.text` writes it so a run directory or a remote node needs no map file, the
    list of rows itself.
    """
    if t is None:
        return (), None
    value = t.raw("circles", expected="a map file name or a list of [x, y, radius]")
    scale = t.number("scale", 1.0, POSITIVE)
    t.done()
    key = t.path("circles")
    if isinstance(value, list):
        for i, row in enumerate(value):
            if not (isinstance(row, list) and len(row) == 3 and all(_is_number(v, ANY) for v in row) and row[2] > 0):
                raise t.error(f"circles[{i}]", "a circle [x, y, radius] with radius > 0", row)
        rows = [[float(v) for v in row] for row in value]
    elif isinstance(value, str):
        rows = _map_file(t.file, key, Path(value).expanduser(), base_dir)
    else:
        raise t.error("circles", "a map file name or a list of [x, y, radius]", value)
    circles = tuple(Circle(center=(x * scale, y * scale), radius=r * scale) for x, y, r in rows)
    return circles, rows


def _map_file(file: str, key: str, path: Path, base_dir: Path) -> list[list[float]]:
    """The rows of a map file: ``x, y, radius`` per line, ``#`` comments, blank lines."""
    path = (path if path.is_absolute() else base_dir / path).resolve()
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(file, key, "an existing map file", f"{path} (not found)") from None
    except OSError as exc:
        raise ScenarioError(file, key, "a readable map file", f"{path} ({exc.strerror})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(file, key, "a UTF-8 text map file", f"{path} (byte {exc.start})") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        try:
            x, y, radius = (float(f) for f in re.split(r"[,\s]+", body))
        except ValueError:
            x = y = radius = math.nan
        if not all(math.isfinite(v) for v in (x, y, radius)) or radius <= 0:
            raise ScenarioError(file, key, f'lines of "x, y, radius" (radius > 0) at {path}:{number}', _show(body))
        rows.append([x, y, radius])
    return rows


def _tasks(root: _Table, followers: Sequence[str]) -> tuple[Task, ...]:
    tasks = []
    end = -math.inf
    for t in root.tables("tasks"):
        at = t.number("at", rule=NON_NEGATIVE)
        duration = t.number("duration", rule=POSITIVE)
        slots_table = t.table("slots", required=True)
        assert slots_table is not None
        slots = {}
        for name in slots_table.data:
            if name not in followers:
                raise slots_table.error(name, "a follower id (" + ", ".join(followers) + ")", name)
            slots[name] = _slot(slots_table.table(name, required=True), slots_table, name)
        if not slots:
            raise t.error("slots", "at least one follower's new slot", {})
        t.done()
        if at < end:
            raise t.error("at", f"a time >= {end!r} (the previous task's end)", at)
        end = at + duration
        tasks.append(Task(at=at, duration=duration, slots=slots))
    return tuple(tasks)


def _vessel_ref(t: _Table, name: str, ids: Sequence[str]) -> str:
    value = t.raw(name, expected="a vessel id")
    if value not in ids:
        raise t.error(name, "a vessel id (" + ", ".join(ids) + ")", value)
    return str(value)


def _comms(t: _Table | None, ids: Sequence[str]) -> Comms:
    if t is None:
        return Comms()
    burst = None
    b = t.table("burst")
    if b is not None:
        db = Burst()
        burst = Burst(
            enter=b.number("enter", db.enter, PROBABILITY),
            leave=b.number("leave", db.leave, PROBABILITY),
            loss_in_burst=b.number("loss_in_burst", db.loss_in_burst, PROBABILITY),
        )
        b.done()
    links = []
    for link in t.tables("links"):
        src = _vessel_ref(link, "from", ids)
        dst = _vessel_ref(link, "to", ids)
        if src == dst:
            raise link.error("to", "a vessel other than 'from'", dst)
        links.append(
            Link(
                src=src,
                dst=dst,
                loss=link.number("loss", None, PROBABILITY),
                latency=link.number("latency", None, NON_NEGATIVE),
                jitter=link.number("jitter", None, NON_NEGATIVE),
            )
        )
        link.done()
    partitions = []
    for p in t.tables("partitions"):
        names = p.raw("vessels", expected="a list of vessel ids")
        if not isinstance(names, list) or not names:
            raise p.error("vessels", "a non-empty list of vessel ids", names)
        for i, name in enumerate(names):
            if name not in ids:
                raise p.error(f"vessels[{i}]", "a vessel id (" + ", ".join(ids) + ")", name)
        start = p.number("start", rule=NON_NEGATIVE)
        end = p.number("end", rule=NON_NEGATIVE)
        if end <= start:
            raise p.error("end", f"a number > start ({start!r})", p.data["end"])
        p.done()
        partitions.append(Partition(vessels=tuple(names), start=start, end=end))
    d = Comms()
    comms = Comms(
        latency=t.number("latency", d.latency, NON_NEGATIVE),
        jitter=t.number("jitter", d.jitter, NON_NEGATIVE),
        loss=t.number("loss", d.loss, PROBABILITY),
        burst=burst,
        links=tuple(links),
        partitions=tuple(partitions),
    )
    t.done()
    return comms


def _faults(root: _Table, ids: Sequence[str]) -> tuple[Fault, ...]:
    faults = []
    for t in root.tables("faults"):
        vessel = _vessel_ref(t, "vessel", ids)
        kind = t.string("kind", choices=FAULT_KINDS)
        at = t.number("at", rule=NON_NEGATIVE)
        if kind == "kill":
            duration = t.number("duration", 0.0, NON_NEGATIVE)
        else:
            duration = t.number(
                "duration",
                _MISSING,
                _Rule(f"a number > 0 (a {kind} lasts a while)", lambda x: x > 0),
            )
        t.done()
        faults.append(Fault(vessel=vessel, kind=kind, at=at, duration=duration))
    return tuple(faults)


def _check_clear(file: str, scenario: Scenario) -> None:
    """Starts and goals outside every fixed circle (hull half length included) and in the area."""
    circles = [(f"obstacles.static[{i}]", c) for i, c in enumerate(scenario.static)]
    circles += [(f"map circle {i + 1}", c) for i, c in enumerate(scenario.map_circles)]
    (x0, x1), (y0, y1) = scenario.area

    def check(key: str, point: tuple[float, float], margin: float, in_area: bool) -> None:
        if in_area and not (x0 <= point[0] <= x1 and y0 <= point[1] <= y1):
            raise ScenarioError(file, key, f"a point inside the area x {[x0, x1]}, y {[y0, y1]}", _show(list(point)))
        for name, c in circles:
            if math.dist(point, c.center) < c.radius + margin:
                where = f"{name} at {_show(list(c.center))} radius {c.radius!r}"
                raise ScenarioError(file, key, f"a point clear of {where}", _show(list(point)))

    for i, v in enumerate(scenario.vessels):
        check(f"vessels[{i}].start", v.start, v.model.length / 2, True)
        if v.goal is not None:
            check(f"vessels[{i}].goal", v.goal, v.model.length / 2, True)
    for i, m in enumerate(scenario.dynamic):
        check(f"obstacles.dynamic[{i}].start", m.start, m.radius, False)


def _build(raw: dict[str, Any], file: str, base_dir: Path) -> tuple[Scenario, list[list[float]] | None]:
    """The validated scenario from the raw table, and the map's rows as read."""
    root = _Table(file, "", raw)
    run = _run(root.table("run"))
    area = _area(root.table("area"))
    vm = root.table("vessel_model")
    vessel_model = VesselModel()
    if vm is not None:
        vessel_model = _model(vm, vessel_model, tuple(_MODEL_KEYS))
        vm.done(also=tuple(_MODEL_KEYS))
    controller = _controller(root.table("controller"))
    vessels = _vessels(root, vessel_model)
    ids = [v.id for v in vessels]
    followers = [v.id for v in vessels if v.role == "follower"]
    random_field, static, dynamic = _obstacles(root.table("obstacles"))
    taken = set(ids)
    for i, m in enumerate(dynamic):
        if m.id in taken:
            raise ScenarioError(file, f"obstacles.dynamic[{i}].id", "an id no vessel has", _show(m.id))
    map_circles, map_rows = _map(root.table("map"), base_dir)
    tasks = _tasks(root, followers)
    comms = _comms(root.table("comms"), ids)
    faults = _faults(root, ids)
    root.done()
    scenario = Scenario(
        run=run,
        area=area,
        vessel_model=vessel_model,
        controller=controller,
        vessels=vessels,
        random_field=random_field,
        static=static,
        dynamic=dynamic,
        map_circles=map_circles,
        tasks=tasks,
        comms=comms,
        faults=faults,
        source=file,
    )
    _check_clear(file, scenario)
    return scenario, map_rows


# ---------------------------------------------------------------------------------------
# Overrides


def _override(raw: dict[str, Any], item: str, file: str) -> None:
    """Apply one ``KEY=VALUE`` (dotted KEY, ``name[i]`` or ``name[id]`` into arrays)."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(file, key or item, "an override KEY=VALUE such as controller.horizon=10", _show(item))
    steps: list[str | int] = []
    for part in key.split("."):
        match = _OVERRIDE_PART.fullmatch(part)
        if match is None:
            raise ScenarioError(file, key, "a dotted key such as vessels[1].slot.distance", _show(item))
        steps.append(match.group(1))
        for index in re.findall(r"\[([^\[\]]+)\]", match.group(2)):
            steps.append(int(index) if index.strip().lstrip("-").isdigit() else index.strip())
    text = text.strip()
    try:
        parsed = tomllib.loads(f"v = {text}")
        value: object = parsed["v"] if set(parsed) == {"v"} else text
    except tomllib.TOMLDecodeError:
        value = text
    node: Any = raw
    for step, following in zip(steps, [*steps[1:], None], strict=True):
        last = following is None
        if isinstance(step, int):
            if not isinstance(node, list) or not -len(node) <= step < len(node):
                raise ScenarioError(file, key, f"an index into an existing array (at [{step}])", _show(item))
            if last:
                node[step] = value
            else:
                node = node[step]
        elif isinstance(node, list):
            found = [x for x in node if isinstance(x, dict) and x.get("id") == step]
            if not found or last:
                raise ScenarioError(file, key, f"an element with id = '{step}'", _show(item))
            node = found[0]
        elif isinstance(node, dict):
            if last:
                node[step] = value
            else:
                node = node.setdefault(step, {} if isinstance(following, str) else [])
        else:
            raise ScenarioError(file, key, f"a table or array before '{step}'", _show(item))


# ---------------------------------------------------------------------------------------
# Public API


def loads(
    text: str,
    source: str = "<string>",
    base_dir: Path | None = None,
    overrides: Sequence[str] = (),
) -> Scenario:
    """Parse and validate scenario TOML; `base_dir` resolves a relative map path (default cwd)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "", "valid TOML", str(exc)) from None
    for item in overrides:
        _override(raw, item, source)
    try:
        scenario, map_rows = _build(raw, source, base_dir if base_dir is not None else Path.cwd())
    except ScenarioError as exc:
        for item in overrides:
            if item.partition("=")[0].strip() == exc.key:  # say where the bad value came from
                got = f"{exc.got} (from the override {item})"
                raise ScenarioError(exc.file, exc.key, exc.expected, got) from None
        raise
    if map_rows is not None:
        raw["map"]["circles"] = map_rows  # the text then stands alone, wherever it is loaded
    return dataclasses.replace(scenario, text=dumps(raw))


def load(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Read, parse and validate a scenario file; `overrides` are ``KEY=VALUE`` strings."""
    file = str(path)
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(file, "", "an existing scenario file", "no such file") from None
    except IsADirectoryError:
        raise ScenarioError(file, "", "a scenario file", "a directory") from None
    except OSError as exc:
        raise ScenarioError(file, "", "a readable scenario file", str(exc.strerror)) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(file, "", "a UTF-8 text file", f"binary data (byte {exc.start})") from None
    if "\x00" in text:
        raise ScenarioError(file, "", "a UTF-8 text file", f"binary data (byte {text.index(chr(0))})")
    return loads(text, source=file, base_dir=p.parent.resolve(), overrides=overrides)


# ---------------------------------------------------------------------------------------
# Writing TOML


def _key(name: str) -> str:
    return name if _NAME.fullmatch(name) else _string(name)


def _string(text: str) -> str:
    escapes = {
        '"': '\\"',
        "\\": "\\\\",
        "\n": "\\n",
        "\t": "\\t",
        "\r": "\\r",
        "\b": "\\b",
        "\f": "\\f",
    }
    out = []
    for ch in text:
        if ch in escapes:
            out.append(escapes[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(value: object) -> str:
    """One TOML value, inline (tables as inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # repr round-trips exactly; 'inf' and 'nan' are TOML too
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (datetime, date, time)):
        return value.isoformat()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        if not value:
            return "{}"
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _is_table_array(value: object) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _entry(key: str, value: object) -> list[str]:
    """``key = value``; an array of arrays (a map's circles) one element per line."""
    if isinstance(value, list) and len(value) > 1 and all(isinstance(v, list) for v in value):
        return [f"{_key(key)} = [", *(f"    {_value(v)}," for v in value), "]"]
    return [f"{_key(key)} = {_value(value)}"]


def _write(lines: list[str], path: list[str], table: dict[str, Any]) -> None:
    """A [header] table's body, then its sub-tables and arrays of tables under their own headers."""
    nested = [(k, v) for k, v in table.items() if isinstance(v, dict) or _is_table_array(v)]
    for k, v in table.items():
        if not (isinstance(v, dict) or _is_table_array(v)):
            lines.extend(_entry(k, v))
    for k, v in nested:
        sub = [*path, _key(k)]
        if isinstance(v, dict):
            if not v or any(not (isinstance(x, dict) or _is_table_array(x)) for x in v.values()):
                lines.extend(["", "[" + ".".join(sub) + "]"])  # else its sub-tables define it
            _write(lines, sub, v)
        else:
            for item in v:
                lines.extend(["", "[[" + ".".join(sub) + "]]"])
                # elements of an array hold their nested tables inline: no header ambiguity
                for ik, iv in item.items():
                    lines.extend(_entry(ik, iv))


def dumps(raw: Mapping[str, Any]) -> str:
    """Write a TOML document that `tomllib.loads` reads back as `raw`.

    Tables become ``[headers]``, arrays of tables ``[[headers]]`` whose nested tables are
    inline; floats are written with repr so they come back bit for bit.
    """
    lines: list[str] = []
    _write(lines, [], dict(raw))
    return "\n".join(lines).lstrip("\n") + "\n"

"""The scenario's sections that refer to one another: vessels, obstacles, the map, tasks, comms, faults.

Each reads its tables with `fleet.config.rules` where a dataclass says it all, and checks by
hand what spans tables: vessel ids, roles, references from links, partitions and faults.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Sequence
from pathlib import Path

from fleet.config.rules import DEG, keys, read, read_fields
from fleet.config.tables import ANY, MISSING, NON_NEGATIVE, POSITIVE, PROBABILITY, Check, ScenarioError, Table, is_number, show
from fleet.core.params import (
    DEFAULT_FORMATION,
    Circle,
    Comms,
    Fault,
    Link,
    Mover,
    Partition,
    RandomField,
    Slot,
    Task,
    Vessel,
    VesselModel,
)

__all__ = ["FAULT_KINDS", "comms", "faults", "map_circles", "obstacles", "tasks", "vessels"]

FAULT_KINDS = ("kill", "pause", "restart")
ROLES = ("leader", "follower")
DEFAULT_HEADING_DEG = 90.0


def _slot(t: Table, name: str) -> Slot:
    """The follower's slot under `name` of `t` (required)."""
    slot = t.table(name)
    if slot is None:
        raise t.error(name, "a slot table { " + ", ".join(keys(Slot)) + " }")
    return read(slot, Slot)


def _vessel(t: Table, base: VesselModel) -> Vessel:
    vessel_id = t.ident("id")
    role = t.string("role", choices=ROLES)
    group = t.ident("formation", DEFAULT_FORMATION)
    start = t.point("start")
    heading = DEG.to_field(t.number("heading_deg", DEFAULT_HEADING_DEG))
    model = read_fields(t, VesselModel, base, skip=("max_rpm",))  # max_rpm is the leader's n_Lm
    goal = t.point("goal", None)
    max_rpm_rule = Check(f"a number in (0, {model.max_rpm!r}] (the model's max_rpm)", lambda x: 0 < x <= model.max_rpm)
    max_rpm = t.number("max_rpm", None, max_rpm_rule)
    slot = None
    if role == "leader":
        if goal is None:
            raise t.error("goal", "a point [x, y] (the leader needs a goal)")
        if t.has("slot"):
            raise t.error("slot", "no slot on the leader (slots place followers)", t.data["slot"])
        t.read.add("slot")
    else:
        if goal is not None:
            raise t.error("goal", "no goal on a follower (its end area is its slot)", t.data["goal"])
        if max_rpm is not None:
            expected = "max_rpm only on the leader (n_Lm); a follower's limit is its model's"
            raise t.error("max_rpm", expected, t.data["max_rpm"])
        slot = _slot(t, "slot")
    t.done()
    return Vessel(id=vessel_id, role=role, start=start, heading=heading, model=model, goal=goal, max_rpm=max_rpm, slot=slot, formation=group)


def vessels(root: Table, base: VesselModel) -> tuple[Vessel, ...]:
    """``[[vessels]]``: unique ids, exactly one leader in each formation; each vessel's model is `base` with its own keys."""
    tables = root.tables("vessels")
    if not tables:
        raise root.error("vessels", "a scenario with at least one [[vessels]] table", root.data.get("vessels", MISSING))
    out = tuple(_vessel(t, base) for t in tables)
    seen: dict[str, int] = {}
    for i, v in enumerate(out):
        if v.id in seen:
            raise ScenarioError(root.file, f"vessels[{i}].id", f"a unique id (vessels[{seen[v.id]}] has it)", show(v.id))
        seen[v.id] = i
    groups = list(dict.fromkeys(v.formation for v in out))
    for group in groups:
        leaders = [i for i, v in enumerate(out) if v.role == "leader" and v.formation == group]
        if len(leaders) != 1:
            where = ", ".join(f"vessels[{i}]" for i in leaders) or "none"
            if groups == [DEFAULT_FORMATION]:
                raise ScenarioError(root.file, "vessels", 'exactly one vessel with role = "leader"', where)
            first = next(i for i, v in enumerate(out) if v.formation == group)
            expected = f'exactly one vessel with role = "leader" in formation "{group}"'
            raise ScenarioError(root.file, f"vessels[{first}].formation", expected, where)
    return out


def obstacles(t: Table | None) -> tuple[RandomField | None, tuple[Circle, ...], tuple[Mover, ...]]:
    """``[obstacles]``: the random field, static circles and movers (ids DO1, DO2, ... by default)."""
    if t is None:
        return None, (), ()
    random = t.table("random")
    field = None if random is None else read(random, RandomField)
    static = tuple(read(s, Circle) for s in t.tables("static"))
    movers = []
    seen: dict[str, int] = {}
    for i, m in enumerate(t.tables("dynamic")):
        mover = read(m, Mover, defaults={"id": f"DO{i + 1}"})
        if mover.id in seen:
            raise m.error("id", f"a unique id (obstacles.dynamic[{seen[mover.id]}] has it)", mover.id)
        seen[mover.id] = i
        movers.append(mover)
    t.done()
    return field, static, tuple(movers)


def map_circles(t: Table | None, base_dir: Path) -> tuple[tuple[Circle, ...], list[list[float]] | None]:
    """The map's circles, scaled, and its rows [x, y, radius] as read, for `Scenario.text`.

    ``circles`` is a file of ``x, y, radius`` lines (relative to the scenario) or, as
    `Scenario.text` writes it so a run directory or a remote node needs no map file, the
    list of rows itself.
    """
    if t is None:
        return (), None
    expected = "a map file name or a list of [x, y, radius]"
    item = t.raw("circles", expected=expected)
    scale = t.number("scale", 1.0, POSITIVE)
    t.done()
    if isinstance(item, list):
        for i, row in enumerate(item):
            if not (isinstance(row, list) and len(row) == 3 and all(is_number(v, ANY) for v in row) and row[2] > 0):
                raise t.error(f"circles[{i}]", "a circle [x, y, radius] with radius > 0", row)
        rows = [[float(v) for v in row] for row in item]
    elif isinstance(item, str):
        rows = _map_file(t.file, t.path("circles"), Path(item).expanduser(), base_dir)
    else:
        raise t.error("circles", expected, item)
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
            raise ScenarioError(file, key, f'lines of "x, y, radius" (radius > 0) at {path}:{number}', show(body))
        rows.append([x, y, radius])
    return rows


def tasks(root: Table, followers: Sequence[str], formation_of: dict[str, str] | None = None) -> tuple[Task, ...]:
    """``[[tasks]]``: new slots for followers, one task after another (eq. 21); a task
    changes one formation: the followers it names sail in the same one (`formation_of`,
    follower id -> its formation; None: a single formation)."""
    out = []
    end = -math.inf
    group = formation_of or {}
    for t in root.tables("tasks"):
        at = t.number("at", rule=NON_NEGATIVE)
        duration = t.number("duration", rule=POSITIVE)
        slots_table = t.table("slots", required=True)
        assert slots_table is not None
        slots = {}
        for name in slots_table.data:
            if name not in followers:
                raise slots_table.error(name, "a follower id (" + ", ".join(followers) + ")", name)
            first = next(iter(slots), None)
            if first is not None and group.get(name) != group.get(first):
                expected = f'a follower of formation "{group.get(first)}" (as {first}: a task changes one formation)'
                raise slots_table.error(name, expected, f'{name} of formation "{group.get(name)}"')
            slots[name] = _slot(slots_table, name)
        if not slots:
            raise t.error("slots", "at least one follower's new slot", {})
        t.done()
        if at < end:
            raise t.error("at", f"a time >= {end!r} (the previous task's end)", at)
        end = at + duration
        out.append(Task(at=at, duration=duration, slots=slots))
    return tuple(out)


def _vessel_ref(t: Table, name: str, ids: Sequence[str]) -> str:
    item = t.raw(name, expected="a vessel id")
    if item not in ids:
        raise t.error(name, "a vessel id (" + ", ".join(ids) + ")", item)
    return str(item)


def _link(t: Table, ids: Sequence[str]) -> Link:
    src = _vessel_ref(t, "from", ids)
    dst = _vessel_ref(t, "to", ids)
    if src == dst:
        raise t.error("to", "a vessel other than 'from'", dst)
    link = Link(
        src=src,
        dst=dst,
        loss=t.number("loss", None, PROBABILITY),
        latency=t.number("latency", None, NON_NEGATIVE),
        jitter=t.number("jitter", None, NON_NEGATIVE),
    )
    t.done()
    return link


def _partition(t: Table, ids: Sequence[str]) -> Partition:
    names = t.raw("vessels", expected="a list of vessel ids")
    if not isinstance(names, list) or not names:
        raise t.error("vessels", "a non-empty list of vessel ids", names)
    for i, name in enumerate(names):
        if name not in ids:
            raise t.error(f"vessels[{i}]", "a vessel id (" + ", ".join(ids) + ")", name)
    start = t.number("start", rule=NON_NEGATIVE)
    end = t.number("end", rule=NON_NEGATIVE)
    if end <= start:
        raise t.error("end", f"a number > start ({start!r})", t.data["end"])
    t.done()
    return Partition(vessels=tuple(names), start=start, end=end)


def comms(t: Table | None, ids: Sequence[str]) -> Comms:
    """``[comms]``: defaults for every link, then per-link overrides and partitions by vessel id."""
    if t is None:
        return Comms()
    defaults = read_fields(t, Comms)
    links = tuple(_link(link, ids) for link in t.tables("links"))
    partitions = tuple(_partition(p, ids) for p in t.tables("partitions"))
    t.done()
    return dataclasses.replace(defaults, links=links, partitions=partitions)


def faults(root: Table, ids: Sequence[str]) -> tuple[Fault, ...]:
    """``[[faults]]``: kill, pause or restart a vessel's agent; a pause or restart lasts a while."""
    out = []
    for t in root.tables("faults"):
        vessel = _vessel_ref(t, "vessel", ids)
        kind = t.string("kind", choices=FAULT_KINDS)
        at = t.number("at", rule=NON_NEGATIVE)
        if kind == "kill":
            duration = t.number("duration", 0.0, NON_NEGATIVE)
        else:
            duration = t.number("duration", MISSING, Check(f"a number > 0 (a {kind} lasts a while)", lambda x: x > 0))
        t.done()
        out.append(Fault(vessel=vessel, kind=kind, at=at, duration=duration))
    return tuple(out)

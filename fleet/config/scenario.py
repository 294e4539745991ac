"""Scenario files: TOML in, a validated frozen `fleet.core.params.Scenario` out.

docs/spec.md describes the file's layout and defaults. Degrees are spelled ``*_deg`` in the
file and converted to radians into the field without the suffix (`fleet.config.rules`).
Every failure is a `ScenarioError` whose one-line message names the file, the dotted key
(with indices, ``vessels[2].slot``) and what was expected. `Scenario.text` is `dumps` of the
raw table with overrides applied and the map's circles written inline, so
``loads(s.text)`` rebuilds the same scenario anywhere: in a run directory, or on a node of
another machine.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

from fleet.config import limits as caps
from fleet.config import overrides as override
from fleet.config import sections
from fleet.config.rules import read
from fleet.config.tables import ScenarioError, Table, show
from fleet.config.writer import dumps
from fleet.core.params import Controller, Environment, Evaluation, Run, Scenario, VesselModel

__all__ = ["DEFAULT_AREA", "ScenarioError", "dumps", "load", "loads"]

DEFAULT_AREA = ((-200.0, 2200.0), (-200.0, 2000.0))
P = TypeVar("P")


def _area(t: Table | None) -> tuple[tuple[float, float], tuple[float, float]]:
    if t is None:
        return DEFAULT_AREA
    area = (t.interval("x", DEFAULT_AREA[0]), t.interval("y", DEFAULT_AREA[1]))
    t.done()
    return area


def _section(root: Table, name: str, cls: type[P]) -> P:
    """The section `name` read into `cls`, or every default of `cls` when it is absent."""
    t = root.table(name)
    return cls() if t is None else read(t, cls)


def _check_clear(file: str, scenario: Scenario) -> None:
    """Starts and goals outside every fixed circle (hull half length included) and in the area."""
    circles = [(f"obstacles.static[{i}]", c) for i, c in enumerate(scenario.static)]
    circles += [(f"map circle {i + 1}", c) for i, c in enumerate(scenario.map_circles)]
    (x0, x1), (y0, y1) = scenario.area

    def check(key: str, point: tuple[float, float], margin: float, in_area: bool) -> None:
        if in_area and not (x0 <= point[0] <= x1 and y0 <= point[1] <= y1):
            raise ScenarioError(file, key, f"a point inside the area x {[x0, x1]}, y {[y0, y1]}", show(list(point)))
        for name, c in circles:
            if math.dist(point, c.center) < c.radius + margin:
                where = f"{name} at {show(list(c.center))} radius {c.radius!r}"
                raise ScenarioError(file, key, f"a point clear of {where}", show(list(point)))

    for i, v in enumerate(scenario.vessels):
        check(f"vessels[{i}].start", v.start, v.model.length / 2, True)
        if v.goal is not None:
            check(f"vessels[{i}].goal", v.goal, v.model.length / 2, True)
    for i, m in enumerate(scenario.dynamic):
        check(f"obstacles.dynamic[{i}].start", m.start, m.radius, False)


def _build(raw: dict[str, Any], file: str, base_dir: Path, limits: caps.Limits | None) -> tuple[Scenario, list[list[float]] | None]:
    """The validated scenario from the raw table, and the map's rows as read; counts capped by `limits`."""
    root = Table(file, "", raw)
    run = _section(root, "run", Run)
    area = _area(root.table("area"))
    vessel_model = _section(root, "vessel_model", VesselModel)
    controller = _section(root, "controller", Controller)
    vessels = sections.vessels(root, vessel_model)
    ids = [v.id for v in vessels]
    followers = [v.id for v in vessels if v.role == "follower"]
    random_field, static, dynamic = sections.obstacles(root.table("obstacles"))
    for i, m in enumerate(dynamic):
        if m.id in ids:
            raise ScenarioError(file, f"obstacles.dynamic[{i}].id", "an id no vessel has", show(m.id))
    map_circles, map_rows = sections.map_circles(root.table("map"), base_dir)
    tasks = sections.tasks(root, followers, {v.id: v.formation for v in vessels})
    comms = sections.comms(root.table("comms"), ids)
    faults = sections.faults(root, ids)
    environment = _section(root, "environment", Environment)
    evaluation = _section(root, "evaluation", Evaluation)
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
        environment=environment,
        evaluation=evaluation,
        source=file,
    )
    if limits is not None:
        caps.check_counts(file, scenario, limits)  # before the pairwise checks below
    caps.check_spacing(file, scenario)
    _check_clear(file, scenario)
    return scenario, map_rows


def loads(
    text: str,
    source: str = "<string>",
    base_dir: Path | None = None,
    overrides: Sequence[str] = (),
    limits: caps.Limits | None = None,
) -> Scenario:
    """Parse and validate scenario TOML; `base_dir` resolves a relative map path (default cwd).

    limits: the vessel and obstacle caps to enforce (`fleet run`, `fleet check`); None
    enforces none (a node reading the scenario a checked run serves).
    """
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "", "valid TOML", str(exc)) from None
    for item in overrides:
        override.apply(raw, item, source)
    try:
        scenario, map_rows = _build(raw, source, base_dir if base_dir is not None else Path.cwd(), limits)
    except ScenarioError as exc:
        for item in overrides:
            if item.partition("=")[0].strip() == exc.key:  # say where the bad value came from
                got = f"{exc.got} (from the override {item})"
                raise ScenarioError(exc.file, exc.key, exc.expected, got) from None
        raise
    if map_rows is not None:
        raw["map"]["circles"] = map_rows  # the text then stands alone, wherever it is loaded
    return dataclasses.replace(scenario, text=dumps(raw))


def load(path: str | Path, overrides: Sequence[str] = (), limits: caps.Limits | None = None) -> Scenario:
    """Read, parse and validate a scenario file; `overrides` are ``KEY=VALUE`` strings; `limits` as for `loads`."""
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
    return loads(text, source=file, base_dir=p.parent.resolve(), overrides=overrides, limits=limits)

"""What a scenario may ask: how many vessels and obstacles, how close the starts and slots, how much memory.

The numbers are measured on the development machine (2 cores, 23.5 GiB; docs/spec.md,
"Limits"; ``benchmarks/limits.py``). Every failure is a `ScenarioError` naming the file,
the key and the limit, raised before any process starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from fleet.config.tables import ScenarioError, show
from fleet.core.params import Scenario

__all__ = ["HULL_LENGTHS", "Limits", "available_mib", "check_counts", "check_memory", "check_spacing", "estimate_mib"]

HULL_LENGTHS = 3.0  # starts closer than this many hull lengths are refused
SLOT_HULL_LENGTHS = 1.0  # slots closer than this: the two followers would touch holding them
MAX_VESSELS = 50  # one interpreter each: 50 x 250 MiB = 12 GiB, and 50 decisions per tick on 2 cores
MAX_OBSTACLES = 10_000  # a decision over 10,000 in range took 33 ms, the report 0.5 MB per tick
AGENT_MIB = 250.0  # peak RSS of a vessel-agent (numba loaded), measured 241 MiB
NODES_MIB = 210.0 + 64.0  # world-sim (206 MiB) and obstacle-gen (62 MiB)


@dataclass(frozen=True)
class Limits:
    """The caps `fleet run` and `fleet check` apply (``--max-vessels``, ``--max-obstacles``)."""

    max_vessels: int = MAX_VESSELS
    max_obstacles: int = MAX_OBSTACLES


def obstacle_count(scenario: Scenario) -> int:
    """Every obstacle the field will hold: random, static, map and moving circles."""
    random = scenario.random_field.count if scenario.random_field is not None else 0
    return random + len(scenario.static) + len(scenario.map_circles) + len(scenario.dynamic)


def check_counts(file: str, scenario: Scenario, limits: Limits) -> None:
    """At most `limits.max_vessels` vessels and `limits.max_obstacles` obstacles."""
    n = len(scenario.vessels)
    if n > limits.max_vessels:
        raise ScenarioError(file, "vessels", f"at most {limits.max_vessels} vessels (raise it with --max-vessels)", f"{n}")
    m = obstacle_count(scenario)
    if m > limits.max_obstacles:
        field = scenario.random_field
        key = "obstacles.random.count" if field is not None and field.count > limits.max_obstacles else "obstacles"
        expected = f"at most {limits.max_obstacles} obstacles in all, random + static + map + dynamic (raise it with --max-obstacles)"
        raise ScenarioError(file, key, expected, f"{m}")


def _too_close(points: list[tuple[float, float]], lengths: list[float], hulls: float) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, closer than `hulls` times the longer hull."""
    for j in range(1, len(points)):
        for i in range(j):
            if math.dist(points[i], points[j]) < hulls * max(lengths[i], lengths[j]):
                return i, j
    return None


def check_spacing(file: str, scenario: Scenario) -> None:
    """Starts HULL_LENGTHS hulls apart; the followers' slots (also after each task) SLOT_HULL_LENGTHS apart.

    Two vessels on one start collide at t = 0; two followers on one slot (the same distance
    and angle, or nearly) must collide to hold the formation.
    """
    vessels = scenario.vessels
    lengths = [v.model.length for v in vessels]
    pair = _too_close([v.start for v in vessels], lengths, HULL_LENGTHS)
    if pair is not None:
        i, j = pair
        gap = HULL_LENGTHS * max(lengths[i], lengths[j])
        expected = f"a start at least {HULL_LENGTHS:g} hull lengths ({gap:g} m) from vessels[{i}].start {show(list(vessels[i].start))}"
        raise ScenarioError(file, f"vessels[{j}].start", expected, show(list(vessels[j].start)))
    index = {v.id: k for k, v in enumerate(vessels)}
    for group in dict.fromkeys(v.formation for v in vessels):  # each formation's slots are around its own leader
        _check_slots(file, scenario, index, group)


def _check_slots(file: str, scenario: Scenario, index: dict[str, int], group: str) -> None:
    """One formation's slots, also after each task that changes it, SLOT_HULL_LENGTHS apart."""
    vessels = scenario.vessels
    lengths = [v.model.length for v in vessels]
    followers = [v for v in vessels if v.slot is not None and v.formation == group]
    layouts = [("vessels[{k}].slot", {v.id: v.slot for v in followers})]
    slots = dict(layouts[0][1])
    for t, task in enumerate(scenario.tasks):
        slots = slots | {vid: s for vid, s in task.slots.items() if vessels[index[vid]].formation == group}
        layouts.append((f"tasks[{t}].slots.{{id}}", dict(slots)))
    for key, layout in layouts:
        ids = list(layout)
        points = [(s.distance * math.cos(s.angle), s.distance * math.sin(s.angle)) for s in layout.values()]  # leader frame
        pair = _too_close(points, [lengths[index[i]] for i in ids], SLOT_HULL_LENGTHS)
        if pair is not None:
            a, b = ids[pair[0]], ids[pair[1]]
            gap = SLOT_HULL_LENGTHS * max(lengths[index[a]], lengths[index[b]])
            expected = f"a slot at least {SLOT_HULL_LENGTHS:g} hull length ({gap:g} m) from {a}'s slot (distance, angle_deg)"
            got = f"distance {layout[b].distance!r}, angle_deg {math.degrees(layout[b].angle):g}"
            raise ScenarioError(file, key.format(k=index[b], id=b), expected, got)


def estimate_mib(vessels: int) -> float:
    """Resident memory a run of `vessels` agents over Zenoh needs, MiB."""
    return vessels * AGENT_MIB + NODES_MIB


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().split()[0]
    except (OSError, IndexError):
        return None
    return int(text) if text.isdigit() else None


def available_mib(root: Path = Path("/")) -> float | None:
    """Memory this process may still use, MiB: MemAvailable, capped by its cgroup's limit less its use.

    cgroup v2 (``memory.max``, ``memory.current``) or v1 (``memory.limit_in_bytes``,
    ``memory.usage_in_bytes``); None when /proc/meminfo cannot be read.
    """
    available = None
    try:
        for line in (root / "proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                available = int(line.split()[1]) / 1024.0
    except OSError:
        return None
    if available is None:
        return None
    cgroup = root / "sys/fs/cgroup"
    for limit_file, usage_file in (("memory.max", "memory.current"), ("memory/memory.limit_in_bytes", "memory/memory.usage_in_bytes")):
        limit, usage = _read_int(cgroup / limit_file), _read_int(cgroup / usage_file)
        if limit is not None and limit < 2**60:  # "max", or v1's 2^63 - page: no limit
            available = min(available, (limit - (usage or 0)) / 2**20)
    return available


def check_memory(file: str, scenario: Scenario, available: float | None) -> None:
    """A run whose estimated memory exceeds what is available is refused (None: unknown, allowed)."""
    need = estimate_mib(len(scenario.vessels))
    if available is not None and need > available:
        n = len(scenario.vessels)
        expected = (
            f"a run that fits in memory: {n} vessels x {AGENT_MIB:g} MiB per agent + {NODES_MIB:g} MiB "
            f"= {need:.0f} MiB, but {available:.0f} MiB is available (MemAvailable, cgroup memory limit)"
        )
        raise ScenarioError(file, "vessels", expected, f"{n} vessels")

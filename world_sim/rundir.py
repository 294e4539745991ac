"""The run directory: scenario.toml, metrics.json, timeseries.csv, timing.csv, events.jsonl
(docs/spec.md, "Run directory").

The series are streamed: `Writer` appends each tick's rows and flushes them, so a run that
ends abnormally leaves everything up to its last tick on disk; metrics.json is written once,
at the end, with `completed: false` and a `reason` when the run did not finish. `close_partial`
is the launcher's side: it completes the simulator's metrics.json, or, when the simulator
died, computes one from the streamed files.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fleet.core import encounters, metrics
from fleet.core.params import Scenario
from fleet.wire import secure
from world_sim.world import Truth


def summarise(scenario: Scenario, world: Any, timing: list[tuple[float, str, float]], **extra: Any) -> dict:
    """metrics.json as a dict: outcome, indices per vessel, encounters, comms, events, nodes."""
    meta = extra.get("meta", {})
    vessels = metrics.vessel_indices(scenario, world.rows, timing, world.truth) if world.rows else {}
    for name, counters in extra.get("node_counters", {}).items():
        vessel = name.split(":", 1)[1] if name.startswith("vessel-agent:") else None
        if vessel in vessels:
            # how this vessel knew its peers, decision by decision: fresh, stale, contact, none
            vessels[vessel]["peer_knowledge"] = {k[5:]: v for k, v in sorted(counters.items()) if k.startswith("peer_")}
            vessels[vessel]["fallback_decisions"] = counters.get("fallback", 0)
            vessels[vessel]["rejoins"] = counters.get("rejoins", 0)
            if "warmup_ms" in counters:  # compiling before the clock started: not in T
                vessels[vessel]["warmup_s"] = counters["warmup_ms"] / 1000.0
    pairs, colregs = encounters.evaluate(scenario, world.rows)
    comms = {"sent": 0, "delivered": 0, "dropped": 0, "rejected": 0, "latency_mean": 0.0} | extra.get("comms", {})
    result = {
        "scenario": scenario.run.name,
        "seed": scenario.run.seed,
        "bus": meta.get("bus", "memory"),
        "clock": meta.get("clock", "lockstep"),
        "sim_time": world.t,
        "wall_time": round(extra.get("wall_time", 0.0), 3),
        "completed": extra.get("reason") is None,
        "all_reached": bool(vessels) and all(v["reached_goal"] for v in vessels.values()),
        "last_arrival": metrics.last_arrival(vessels),
        "collisions": world.collisions,
        "min_separation": round(world.min_separation, 4) if math.isfinite(world.min_separation) else None,
        "vessels": vessels,
        "encounters": pairs,  # fleet/core/encounters.py: CPA, rank, situation, compliance per pair
        "colregs": colregs,  # the counts over `encounters`
        "comms": comms,
        "node_counters": extra.get("node_counters", {}),
        "rejected": extra.get("rejected", {}),  # dropped messages: node -> key kind -> reason -> count
        "events": sorted(world.events, key=lambda e: e["t"]),
        "nodes": extra.get("nodes", []),
    }
    if extra.get("reason") is not None:
        result["reason"] = extra["reason"]
    if "topology" in meta:  # `fleet run` over Zenoh: how its nodes met (fleet.tools.topology)
        result["topology"] = meta["topology"]
    if "security" in meta:  # a secure run: each node ran as its certificate's identity
        tls = meta["security"].get("mode") != "none"
        result["nodes"] = [n | {"identity": secure.identity_of(n["name"]) if tls else None} for n in result["nodes"]]
        result["security"] = meta["security"]
    return result


def rejections(by_kind: dict[str, dict[str, dict[str, int]]], flat: dict[str, Any]) -> dict[str, dict[str, dict[str, int]]]:
    """metrics.json `rejected`: node -> kind -> reason -> count, from the buses' drops (already
    by kind) and the nodes' own checks, whose reasons are named ``<kind>_<reason>``
    (``command_out_of_limits``, ``tick_forged``); nodes with nothing dropped are left out."""
    out = {node: {kind: dict(sorted(r.items())) for kind, r in kinds.items()} for node, kinds in by_kind.items()}
    for node, counts in flat.items():
        for name, n in sorted(counts.items()):
            kind, _, reason = name.partition("_")
            bucket = out.setdefault(node, {}).setdefault(kind, {})
            bucket[reason] = bucket.get(reason, 0) + int(n)
    return {node: dict(sorted(kinds.items())) for node, kinds in sorted(out.items()) if kinds}


def comms_of(stats: list[Any], bus_rejected: int) -> dict:
    """metrics.json `comms`: the links' counters summed over every node's end-of-run stats."""
    links: dict[str, dict] = {}
    for s in stats:
        links |= s.counters.get("links", {})
    delivered = sum(v["delivered"] for v in links.values())
    return {
        "sent": sum(v["sent"] for v in links.values()),
        "delivered": delivered,
        "dropped": sum(v["dropped"] for v in links.values()),
        "rejected": bus_rejected + sum(int(s.counters.get("rejected", 0)) for s in stats),
        "latency_mean": round(sum(v["latency_mean"] * v["delivered"] for v in links.values()) / delivered, 6) if delivered else 0.0,
        "links": dict(sorted(links.items())),
    }


def _cell(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return f"{value:.6f}"


def write_json(path: Path, result: dict) -> None:
    """metrics.json in one rename, so no reader (or kill) ever sees half of it."""
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, path)


class Writer:
    """The run directory as the run goes: rows, timings and events appended and flushed per tick."""

    def __init__(self, out: Path, scenario: Scenario) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.out = out
        (out / "scenario.toml").write_text(scenario.text)
        self.series = open(out / "timeseries.csv", "w")
        self.timing = open(out / "timing.csv", "w")
        self.events = open(out / "events.jsonl", "w")
        self.series.write(",".join(metrics.COLUMNS) + "\n")
        self.timing.write("t,vessel,T\n")
        self.written = [0, 0, 0]  # rows, timings, events on disk

    def flush(self, world: Any, timing: list[tuple[float, str, float]]) -> None:
        """Append what the world recorded since the last flush, and hand it to the OS."""
        rows, events = world.rows, world.events
        n_rows, n_timing, n_events = self.written
        self.written = [len(rows), len(timing), len(events)]
        self.series.write("".join(",".join(_cell(v) for v in row) + "\n" for row in rows[n_rows:]))
        self.timing.write("".join(f"{t:.6f},{v},{T:.6f}\n" for t, v, T in timing[n_timing:]))
        self.events.write("".join(json.dumps(e) + "\n" for e in events[n_events:]))
        for f in (self.series, self.timing, self.events):
            f.flush()

    def close(self, world: Any, timing: list[tuple[float, str, float]], result: dict) -> None:
        """The last rows, then metrics.json."""
        self.flush(world, timing)
        for f in (self.series, self.timing, self.events):
            f.close()
        write_json(self.out / "metrics.json", result)


@dataclass
class Recovered:
    """What a run directory's streamed files say of a run whose simulator is gone (a `World`'s fields)."""

    rows: list[tuple]
    events: list[dict]
    truth: dict[str, Truth]
    t: float = 0.0
    collisions: list[dict] = field(default_factory=list)
    min_separation: float = float("inf")


def _read_lines(path: Path) -> list[str]:
    """The complete lines of a streamed file (a kill may cut its last one short)."""
    if not path.is_file():
        return []
    text = path.read_text()
    return text.split("\n")[:-1]  # the part after the last newline is cut short or empty


def _row(line: str) -> tuple | None:
    cells = line.split(",")
    if len(cells) != len(metrics.COLUMNS):
        return None
    try:
        return (float(cells[0]), cells[1], *(float(c) if c else float("nan") for c in cells[2:]))
    except ValueError:
        return None


def recover(out: Path, scenario: Scenario) -> tuple[Recovered, list[tuple[float, str, float]]]:
    """The run so far from timeseries.csv, timing.csv and events.jsonl, to the last whole tick.

    Path lengths and separations are taken tick by tick (the simulator's are per physics step),
    clearance from the D column, which is capped at d_r.
    """
    rows = [r for r in map(_row, _read_lines(out / "timeseries.csv")[1:]) if r is not None]
    ids = sorted(v.id for v in scenario.vessels)
    times = sorted({r[0] for r in rows})
    if times and sum(r[0] == times[-1] for r in rows) < len(ids):
        rows = [r for r in rows if r[0] != times[-1]]  # the last tick was cut short
    events = []
    for line in _read_lines(out / "events.jsonl"):
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    truth = {v: Truth() for v in ids}
    for e in events:
        if e.get("kind") == "goal" and e.get("vessel") in truth and truth[e["vessel"]].reached_at is None:
            truth[e["vessel"]].reached_at = e["t"]
    xy: dict[str, np.ndarray] = {}
    for v in ids:
        s = np.array([(r[2], r[3], r[11]) for r in rows if r[1] == v], dtype=float).reshape(-1, 3)
        xy[v] = s[:, :2]
        truth[v].path_length = float(np.hypot(*np.diff(s[:, :2], axis=0).T).sum()) if len(s) > 1 else 0.0
        truth[v].min_clearance = float(np.nanmin(s[:, 2])) if len(s) and np.isfinite(s[:, 2]).any() else float("inf")
    world = Recovered(rows=rows, events=events, truth=truth, t=rows[-1][0] if rows else 0.0)
    world.collisions = [{k: e[k] for k in ("t", "vessel", "with")} for e in events if e.get("kind") == "collision"]
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            n = min(len(xy[ids[a]]), len(xy[ids[b]]))
            if n:
                world.min_separation = min(world.min_separation, float(np.hypot(*(xy[ids[a]][:n] - xy[ids[b]][:n]).T).min()))
    timing = []
    for line in _read_lines(out / "timing.csv")[1:]:
        cells = line.split(",")
        if len(cells) == 3:
            try:
                timing.append((float(cells[0]), cells[1], float(cells[2])))
            except ValueError:
                pass
    return world, timing


def close_partial(out: Path, scenario: Scenario, reason: str, meta: dict | None = None) -> dict:
    """metrics.json of a run that ended abnormally, as the surviving launcher leaves it.

    The simulator's own (it closes its metrics on SIGTERM) gets the launcher's reason, which
    knows more; without one (the simulator died) the metrics come from the streamed files.
    """
    path = out / "metrics.json"
    if path.is_file():
        try:
            result = json.loads(path.read_text())
        except json.JSONDecodeError:
            result = None
        if result is not None:
            if not result.get("completed", False):
                if result.get("reason") and result["reason"] != reason:
                    result["reason_simulator"] = result["reason"]
                result["reason"] = reason
                write_json(path, result)
            return result
    world, timing = recover(out, scenario)
    result = summarise(scenario, world, timing, reason=reason, meta=meta or {})
    result["recovered_from"] = ["timeseries.csv", "timing.csv", "events.jsonl"]
    write_json(path, result)
    return result


def reason_of(exc: BaseException) -> str:
    """One line on why a run ended early."""
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (SIGINT)"
    if type(exc).__name__ == "Stop":  # fleet.runtime.shell.Stop: SIGTERM or SIGINT
        return f"stopped ({exc})"
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__

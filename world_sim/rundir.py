"""The run directory: scenario.toml, metrics.json, timeseries.csv, timing.csv (docs/spec.md, "Run directory")."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from fleet.core import metrics
from fleet.core.params import Scenario


def summarise(scenario: Scenario, world: Any, timing: list[tuple[float, str, float]], **extra: Any) -> dict:
    """metrics.json as a dict: outcome, indices per vessel, comms, events, nodes."""
    meta = extra.get("meta", {})
    vessels = metrics.vessel_indices(scenario, world.rows, timing, world.truth)
    for name, counters in extra.get("node_counters", {}).items():
        vessel = name.split(":", 1)[1] if name.startswith("vessel-agent:") else None
        if vessel in vessels:
            # how this vessel knew its peers, decision by decision: fresh, stale, contact, none
            vessels[vessel]["peer_knowledge"] = {k[5:]: v for k, v in sorted(counters.items()) if k.startswith("peer_")}
            vessels[vessel]["fallback_decisions"] = counters.get("fallback", 0)
            vessels[vessel]["rejoins"] = counters.get("rejoins", 0)
            if "warmup_ms" in counters:  # compiling before the clock started: not in T
                vessels[vessel]["warmup_s"] = counters["warmup_ms"] / 1000.0
    comms = {"sent": 0, "delivered": 0, "dropped": 0, "rejected": 0, "latency_mean": 0.0} | extra.get("comms", {})
    return {
        "scenario": scenario.run.name,
        "seed": scenario.run.seed,
        "bus": meta.get("bus", "memory"),
        "clock": meta.get("clock", "lockstep"),
        "sim_time": world.t,
        "wall_time": round(extra.get("wall_time", 0.0), 3),
        "completed": True,
        "all_reached": all(v["reached_goal"] for v in vessels.values()),
        "collisions": world.collisions,
        "min_separation": round(world.min_separation, 4) if math.isfinite(world.min_separation) else None,
        "vessels": vessels,
        "comms": comms,
        "node_counters": extra.get("node_counters", {}),
        "rejected": extra.get("rejected", {}),  # dropped messages: node -> key kind -> reason -> count
        "events": sorted(world.events, key=lambda e: e["t"]),
        "nodes": extra.get("nodes", []),
    }


def _cell(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return f"{value:.6f}"


def write(out: Path, scenario: Scenario, world: Any, timing: list[tuple[float, str, float]], result: dict) -> None:
    """Write the run directory."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.toml").write_text(scenario.text)
    lines = [",".join(metrics.COLUMNS)] + [",".join(_cell(v) for v in row) for row in world.rows]
    (out / "timeseries.csv").write_text("\n".join(lines) + "\n")
    timing_lines = ["t,vessel,T"] + [f"{t:.6f},{v},{T:.6f}" for t, v, T in timing]
    (out / "timing.csv").write_text("\n".join(timing_lines) + "\n")
    (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")

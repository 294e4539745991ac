"""A recording's layout and its readers: the timeline, the file name, entity paths.

Every entity is logged on the ``sim_time`` timeline (a duration in seconds of simulation).
The readers use `rerun.chunk.RrdReader`, imported only when a file is read, so this module
imports cheaply where rerun is not installed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RECORDING = "recording.rrd"
TIMELINE = "sim_time"


def entity_name(ident: str) -> str:
    """An id as one entity path part (``obstacle:3`` -> ``obstacle_3``)."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in ident)


def read_plans(path: Path) -> dict[str, list[tuple[float, np.ndarray]]]:
    """The predicted trajectories in a recording: per vessel, (t, (J, 2)) in time order."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    prefix = "/map/world/vessels/"
    out: dict[str, list[tuple[float, np.ndarray]]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        entity = chunk.entity_path
        if not (entity.startswith(prefix) and entity.endswith("/plan")) or TIMELINE not in chunk.timeline_names:
            continue
        vessel = entity[len(prefix) : -len("/plan")]
        batch = chunk.to_record_batch()
        names = batch.schema.names
        strips_col = next((n for n in names if n.endswith(":strips")), None)
        if strips_col is None:
            continue
        times = batch.column(names.index(TIMELINE)).cast(pa.int64()).to_numpy(zero_copy_only=False) / 1e9
        for t, strips in zip(times, batch.column(names.index(strips_col)).to_pylist()):
            if strips:
                out.setdefault(vessel, []).append((float(t), np.asarray(strips[0], dtype=float)))
    for plans in out.values():
        plans.sort(key=lambda p: p[0])
    return out


def read_scalars(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """One time series of a recording: sim times (s) and values, in time order."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    entity = "/" + entity.lstrip("/")
    times: list[np.ndarray] = []
    values: list[np.ndarray] = []
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path != entity or TIMELINE not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        col = next((n for n in names if n.endswith(":scalars")), None)
        if col is None:
            continue
        times.append(batch.column(names.index(TIMELINE)).cast(pa.int64()).to_numpy(zero_copy_only=False) / 1e9)
        values.append(np.array([v[0] if v else np.nan for v in batch.column(names.index(col)).to_pylist()], dtype=float))
    if not times:
        return np.zeros(0), np.zeros(0)
    t, v = np.concatenate(times), np.concatenate(values)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def entities(path: Path) -> dict[str, set[str]]:
    """Entity path -> the timelines it has data on (empty for static data) in a recording."""
    from rerun.chunk import RrdReader

    out: dict[str, set[str]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        out.setdefault(chunk.entity_path, set()).update(n for n in chunk.timeline_names)
    return out

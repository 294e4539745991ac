"""The recording being written: logs at a simulation time, time series in columns, the event log.

A `Stream` with no recording (`rec` None: no sink could be opened) takes everything and
logs nothing.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from fleet.viewer.recording import TIMELINE

if TYPE_CHECKING:
    import rerun as rr

COLUMN_TICKS = 10  # time series go out in columns: every 10 ticks ...
COLUMN_WALL = 0.25  # ... or every 0.25 s of wall time, whichever comes first


class Stream:
    """A Rerun recording stream on the ``sim_time`` timeline, with queued time series."""

    def __init__(self) -> None:
        self.rec: rr.RecordingStream | None = None
        self.columns: dict[str, tuple[list[float], list[float]]] = {}
        self.ticks_queued = 0
        self.columns_sent = time.monotonic()

    def at(self, t: float) -> rr.RecordingStream:
        """The recording, its time set to t (s of simulation)."""
        rec = self.rec
        assert rec is not None
        rec.set_time(TIMELINE, duration=float(t))
        return rec

    def scalar(self, entity: str, t: float, value: float) -> None:
        """Queue one point of a time series (sent in columns, a few ticks at a time)."""
        times, values = self.columns.setdefault(entity, ([], []))
        times.append(float(t))
        values.append(float(value))

    def flush_columns(self, force: bool = False) -> None:
        """Send the queued time series every `COLUMN_TICKS` ticks or `COLUMN_WALL` s, or now."""
        now = time.monotonic()
        self.ticks_queued += 0 if force else 1
        if not force and self.ticks_queued < COLUMN_TICKS and now - self.columns_sent < COLUMN_WALL:
            return
        self.ticks_queued, self.columns_sent = 0, now
        if self.rec is None or not self.columns:
            self.columns.clear()
            return
        import rerun as rr

        for entity, (times, values) in self.columns.items():
            if times:
                self.rec.send_columns(
                    entity,
                    indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times))],
                    columns=rr.Scalars.columns(scalars=np.asarray(values)),
                )
        self.columns.clear()

    def event(self, t: float | None, text: str, level: str) -> None:
        """One line of the event log, at time t (None: the newest time logged)."""
        if self.rec is None:
            return
        import rerun as rr

        rec = self.at(t) if t is not None else self.rec
        rec.log("events", rr.TextLog(text, level=level))

    def close(self) -> None:
        """Flush and disconnect: the file gets its footer."""
        if self.rec is None:
            return
        try:
            self.flush_columns(force=True)
        finally:
            rec, self.rec = self.rec, None
        try:
            rec.flush(timeout_sec=10.0)
        finally:
            rec.disconnect()

"""The ``comms/...`` entities: how fresh each vessel's reports are, and how its peers heard it.

Staleness is the age of each vessel's newest report at every tick; the peer modes are
those each receiver used (`Command.peer_modes`); delivered and dropped count peer reports
as the receivers saw them; the nodes' end-of-run counters make a table.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from fleet.viewer.recording import entity_name
from fleet.viewer.stream import Stream
from fleet.wire import messages

PEER_MODES = {"fresh": 0, "stale": 1, "contact": 2, "none": 3}


class Comms:
    """What the vessels heard of each other, as time series, and the nodes' counters."""

    def __init__(self, stream: Stream, ids: Sequence[str]) -> None:
        self.stream = stream
        self.last_report: dict[str, float] = {}  # vessel -> time of its newest report, s
        self.delivered: dict[str, int] = {v: 0 for v in ids}
        self.dropped: dict[str, int] = {v: 0 for v in ids}
        self.stats: dict[str, dict[str, Any]] = {}

    def report(self, rep: messages.Report) -> None:
        """A vessel's report: its newest time."""
        self.last_report[rep.sender] = max(rep.t, self.last_report.get(rep.sender, -math.inf))

    def staleness(self, t: float) -> None:
        """The age of every vessel's newest report at time t."""
        for peer, last in self.last_report.items():
            self.stream.scalar(f"comms/staleness/{entity_name(peer)}", t, t - last)

    def command(self, cmd: messages.Command) -> None:
        """The mode the sender used for each peer; delivered (fresh) and dropped counts so far."""
        vid, t = cmd.sender, cmd.t
        name = entity_name(vid)
        for peer, mode in cmd.peer_modes.items():
            self.stream.scalar(f"comms/mode/{name}/{entity_name(peer)}", t, float(PEER_MODES.get(mode, 3)))
        if cmd.peer_modes:
            fresh = sum(1 for m in cmd.peer_modes.values() if m == "fresh")
            self.delivered[vid] = self.delivered.get(vid, 0) + fresh
            self.dropped[vid] = self.dropped.get(vid, 0) + len(cmd.peer_modes) - fresh
            self.stream.scalar(f"comms/delivered/{name}", t, self.delivered[vid])
            self.stream.scalar(f"comms/dropped/{name}", t, self.dropped[vid])

    def counters(self, st: messages.Stats) -> None:
        """A node's end-of-run counters (shown once the run is over)."""
        self.stats[st.name] = dict(st.counters)

    def log_stats(self) -> None:
        """The nodes' counters as a table."""
        rec = self.stream.rec
        if rec is None or not self.stats:
            return
        import rerun as rr

        keys = sorted({k for c in self.stats.values() for k in c})
        lines = ["| node | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
        for name in sorted(self.stats):
            lines.append(f"| {name} | " + " | ".join(str(self.stats[name].get(k, "")) for k in keys) + " |")
        lines.append("")
        lines.append(
            "delivered / dropped (the comms plots) count peer reports as the receivers used them: "
            "`fresh` is delivered; `stale`, `contact` or `none` is dropped (late, lost, or out of range)."
        )
        rec.log("comms/stats", rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)

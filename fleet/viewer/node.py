"""The viewer node: a run's bus, logged to Rerun on the simulation-time timeline.

It subscribes to the run's keys like any other node, hands each message to `Handlers`, and
serves until the clock says done or the simulator's liveliness token drops. With an output
directory every viewer also writes ``recording.rrd`` there.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from fleet.core.params import Scenario
from fleet.viewer import scene, sinks
from fleet.viewer.handlers import Handlers
from fleet.viewer.recording import RECORDING
from fleet.viewer.stream import Stream
from fleet.wire import messages
from fleet.wire.bus import Bus, Hub, MemoryBus
from fleet.wire.inbox import Inbox
from fleet.wire.validate import Validator

log = logging.getLogger(__name__)

NAME = "viz"
VIEWERS = ("spawn", "web", "rrd")


class Visualiser:
    """The viewer node: consumes the run's messages from an `Inbox` and logs them to Rerun."""

    def __init__(
        self,
        bus: Bus,
        scenario: Scenario,
        run_name: str,
        viewer: str,
        out_dir: Path | None,
        *,
        viewer_port: int | None = None,
        web_port: int | None = None,
        linger: float = 0.0,
        idle_timeout: float = 120.0,
        announce: bool = True,
        stop: threading.Event | None = None,
    ) -> None:
        if viewer not in VIEWERS:
            raise ValueError(f"viewer {viewer!r}: expected one of {', '.join(VIEWERS)}")
        if viewer == "rrd" and out_dir is None:
            raise ValueError("viewer 'rrd' needs an output directory")
        self.bus, self.scenario, self.viewer, self.out_dir = bus, scenario, viewer, out_dir
        self.keys = messages.Keys(run_name)
        self.run_name = run_name
        self.viewer_port, self.web_port, self.linger, self.idle_timeout = viewer_port, web_port, linger, idle_timeout
        self.announce = announce
        self.stop = stop or threading.Event()  # set it to end the node (and its linger) early
        self.inbox = Inbox()
        self.stream = Stream()
        self.handlers = Handlers(self.stream, scenario)
        self.viewer_proc: subprocess.Popen | None = None
        self.viewer_pid: int | None = None
        self.url: str | None = None
        self.message: str | None = None  # why the viewer did not start, if it did not
        self.counts: dict[str, int] = {}

    def subscribe(self) -> None:
        """Subscribe to every key of the run; then declare the liveliness token.

        Like every other receiver the viewer judges what it hears by the scenario
        (`fleet.wire.validate`): a message that could not have come from the run (a forged
        sender, a vessel the scenario lacks, NaN, out of range or window, the same bytes
        again) is dropped and counted, never drawn or recorded.
        """
        k, box = self.keys, self.inbox
        self.bus.use(Validator(self.scenario))
        self.bus.subscribe(k.clock, messages.Tick, box.put)
        self.bus.subscribe(k.all_states, messages.State, box.put)
        self.bus.subscribe(k.all_commands, messages.Command, box.put)
        self.bus.subscribe(k.all_reports, messages.Report, box.put)
        self.bus.subscribe(k.obstacles, messages.Obstacles, box.put)
        self.bus.subscribe(k.events, messages.Event, box.put)
        self.bus.subscribe(k.stats, messages.Stats, box.put)
        self.bus.watch(k.alive("world-sim", "*"), box.watcher())
        self.bus.watch(k.alive("agent", "*"), box.watcher())
        self.bus.token(k.alive("viz", NAME))

    def _say(self, text: str) -> None:
        """One line for the user, on stderr (and the log)."""
        log.info("%s", text)
        if self.announce:
            print(f"fleet viz: {text}", file=sys.stderr, flush=True)

    def open(self) -> None:
        """Start the recording and its sinks; a viewer that cannot start leaves the file only."""
        import rerun as rr

        rec = rr.RecordingStream("fleet", recording_id=f"{self.run_name}-{os.getpid()}-{id(self):x}", send_properties=False)
        targets: list[Any] = []
        rrd = self.out_dir / RECORDING if self.out_dir is not None else None
        try:
            if self.viewer == "spawn":
                targets.append(rr.GrpcSink(self._spawn()))
            elif self.viewer == "web":
                server = sinks.serve_web(rr, self.viewer_port, self.web_port, self._say)
                self.viewer_port, self.web_port, self.url = server.grpc_port, server.web_port, server.url
                targets.append(server.sink)
        except sinks.ViewerError as exc:
            self.message = str(exc)
            where = f"recording to {rrd} only" if rrd is not None else "nothing will be shown"
            self._say(f"cannot start the {self.viewer} viewer: {exc}; {where}")
        if rrd is not None:
            rrd.parent.mkdir(parents=True, exist_ok=True)
            targets.append(rr.FileSink(rrd))
        if not targets:
            return  # keep consuming, log nothing: a recording with no sink would only grow
        rec.set_sinks(*targets, default_blueprint=scene.blueprint(self.scenario))
        self.stream.rec = rec
        self.handlers.movers = scene.log_static(rec, self.scenario)

    def _spawn(self) -> str:
        """The gRPC address of a native viewer (its log goes to the run's logs/)."""
        log_path = (self.out_dir / "logs" / "rerun-viewer.log") if self.out_dir is not None else Path(os.devnull)
        url, proc = sinks.spawn_viewer(self.viewer_port or sinks.VIEWER_PORT, log_path, self._say)
        if proc is not None:
            self.viewer_proc, self.viewer_pid = proc, proc.pid
        return url

    def serve(self) -> None:
        """Log the run until the clock says done or the simulator's token drops."""
        import rerun  # noqa: F401  (about 1 s: before the token, so not during the run)

        self.subscribe()
        try:
            self.open()
            last = time.monotonic()
            while not self.handlers.done and not self.stop.is_set():
                item = self.inbox.get(0.2)
                if item is None:
                    if time.monotonic() - last > self.idle_timeout:
                        self._say(f"nothing heard for {self.idle_timeout:.0f} s, stopping")
                        break
                    continue
                last = time.monotonic()
                self.take(item)
            self.drain()
            if self.linger > 0 and self.stream.rec is not None and self.viewer in ("web", "spawn"):
                self._say(f"run over; serving the viewer {self.linger:.0f} s more")
                self.stop.wait(self.linger)
        finally:
            self.close()

    def take(self, item: object) -> None:
        """Handle one item of the inbox."""
        kind = type(item).__name__
        self.counts[kind] = self.counts.get(kind, 0) + 1
        self.handlers.take(item)

    def drain(self, quiet: float = 0.3, limit: float = 3.0) -> None:
        """After the end: what is still in flight (last commands, the nodes' counters)."""
        end = time.monotonic() + limit
        while time.monotonic() < end:
            item = self.inbox.get(quiet)
            if item is None:
                break
            self.take(item)
        self.handlers.comms.log_stats()
        dropped = self.bus.rejection_counts()
        if dropped:
            text = f"dropped {sum(self.bus.rejected.values())} messages that could not have come from the run: {dropped}"
            self._say(text)
            self.stream.event(None, text, "WARN")

    def close(self) -> None:
        """Flush and disconnect: the file gets its footer. The spawned viewer stays open."""
        self.stream.close()



def run(bus: Bus, scenario: Scenario, run_name: str, viewer: str, out_dir: Path | None, **options: Any) -> None:
    """Serve the visualiser until the clock says done or the simulator's token drops.

    viewer: "spawn" (a native viewer), "web" (a gRPC server and the web viewer; the address
    is printed) or "rrd" (out_dir/recording.rrd only). With an out_dir every viewer also
    writes recording.rrd. A viewer that cannot start is reported in one line and the node
    goes on recording to the file (or, with no out_dir, just consumes): it never holds
    up the run. options: viewer_port, web_port, linger (s to keep serving a viewer after
    the run), idle_timeout, announce (print one-line notices), stop (a threading.Event).
    """
    Visualiser(bus, scenario, run_name, viewer, out_dir, **options).serve()


def start_memory(
    hub: Hub, scenario: Scenario, run_name: str, viewer: str, out_dir: Path | None, timeout: float = 10.0, **options: Any
) -> threading.Thread:
    """Start the viewer node as a thread on an in-memory hub; return once it has subscribed.

    A failure of the node is logged and never raised: visualisation does not fail a run.
    """
    bus = MemoryBus(hub, NAME)
    ready = threading.Event()
    token = messages.Keys(run_name).alive("viz", NAME)
    watcher = MemoryBus(hub, f"{NAME}-watch")
    watcher.watch(token, lambda key, alive: ready.set() if alive else None)

    def body() -> None:
        try:
            run(bus, scenario, run_name, viewer, out_dir, **options)
        except Exception:
            log.exception("viz node failed; the run goes on")
        finally:
            ready.set()
            bus.close()

    thread = threading.Thread(target=body, name="viz", daemon=True)
    thread.start()
    ready.wait(timeout)
    watcher.close()
    return thread

"""The visualiser node: a run's bus, logged to Rerun on the simulation-time timeline.

It subscribes to the run's keys like any other node and logs, on the ``sim_time`` timeline:

- ``map/world/...``: the area, the leader's goal area, every obstacle (``obstacles/<id>``;
  fixed ones once, moving ones every tick), and per vessel (``vessels/<id>/...``) its hull
  at true size, a marker with its name and heading, its trail, its predicted trajectory
  (green, from its report's plan), its sub-target, its desired slot (followers) and its
  detection and safety ranges. ``map/world`` flips y, so that north is up in the 2D view.
- ``series/<q>/<id>`` for q in V, psi, n, delta, T, D, E: V, psi and n from the state,
  delta and T from the command; D and E computed from the states and obstacle reports with
  the simulator's own functions (`fleet.core.geometry.clearance`, `vessel_agent.formation`), so
  they match ``timeseries.csv``.
- ``comms/...``: the staleness of each vessel's newest report at every tick, the mode each
  receiver used for each peer (`Command.peer_modes`), and counts of delivered and dropped
  peer reports as the receivers saw them; the nodes' end-of-run counters.
- ``events``: the events on the bus, agents lost, formation changes starting, and goals
  and collisions inferred at the control ticks.

This is the only module that imports rerun, and only when a node runs or a recording is
read, so `fleet.viewer.viz` imports cheaply where rerun is not installed.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fleet.core import formation, geometry
from fleet.core.model import PSI, N, X, Y, course, speed
from fleet.core.params import Scenario
from fleet.wire import messages
from fleet.wire.bus import Bus, Hub, Inbox, MemoryBus

if TYPE_CHECKING:
    import rerun as rr

log = logging.getLogger(__name__)

NAME = "viz"
MODES = ("spawn", "web", "rrd")
RECORDING = "recording.rrd"
TIMELINE = "sim_time"
VIEWER_PORT = 9876  # Rerun's default gRPC port (native viewer, or the web mode's server)
WEB_PORT = 9090  # Rerun's default web viewer port

# The paper's colours: leader blue, follower 1 red, follower 2 magenta; then others.
LEADER_COLOR = (31, 64, 230)
FOLLOWER_COLORS = ((220, 30, 30), (210, 0, 210), (255, 140, 0), (120, 70, 200), (140, 90, 30), (110, 110, 0), (60, 60, 60))
PLAN_COLOR = (0, 170, 0)
STATIC_OBSTACLE_COLOR = (90, 90, 90)
DYNAMIC_OBSTACLE_COLOR = (0, 185, 200)
GOAL_COLOR = (0, 120, 0)
AREA_COLOR = (128, 128, 128)  # visible on the viewer's light and dark themes
PEER_MODES = {"fresh": 0, "stale": 1, "contact": 2, "none": 3}
COLUMN_TICKS = 10  # time series go out in columns: every 10 ticks ...
COLUMN_WALL = 0.25  # ... or every 0.25 s of wall time, whichever comes first

SERIES = (  # entity name, view title
    ("V", "V, speed (m/s)"),
    ("psi", "ψ, heading (deg, unwrapped)"),
    ("n", "n, thruster (r/min)"),
    ("delta", "δ, propulsion angle (deg)"),
    ("T", "T, decision time (s)"),
    ("D", "D, distance to obstacles (m)"),
    ("E", "E, formation error (m)"),
)


def vessel_colors(scenario: Scenario) -> dict[str, tuple[int, int, int]]:
    """RGB per vessel id: the leader blue, followers in scenario order red, magenta, ..."""
    out: dict[str, tuple[int, int, int]] = {}
    followers = 0
    for v in scenario.vessels:
        if v.role == "leader":
            out[v.id] = LEADER_COLOR
        else:
            out[v.id] = FOLLOWER_COLORS[followers % len(FOLLOWER_COLORS)]
            followers += 1
    return out


def entity_name(ident: str) -> str:
    """An id as one entity path part (``obstacle:3`` -> ``obstacle_3``)."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in ident)


def web_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    """The address that opens the web viewer on a web-mode node's gRPC server."""
    grpc = f"rerun+http://{host}:{grpc_port}/proxy"
    return f"http://{host}:{web_port}/?url={urllib.parse.quote(grpc, safe='')}"


def viewer_binary() -> Path:
    """The Rerun viewer executable itself (not the pip ``rerun`` wrapper, which forks it)."""
    if os.environ.get("RERUN_CLI_PATH"):
        return Path(os.environ["RERUN_CLI_PATH"])
    import rerun_cli

    return Path(rerun_cli.__file__).resolve().parent / "rerun"


def port_open(port: int, host: str = "127.0.0.1") -> bool:
    """Whether something accepts TCP connections on host:port."""
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


def free_port() -> int:
    """A TCP port that was free a moment ago (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _pick_port(wanted: int | None, default: int) -> int:
    if wanted:
        return wanted
    return default if not port_open(default) else free_port()


def hull_outline(x: float, y: float, psi: float, length: float) -> np.ndarray:
    """The hull's outline at true size, bow forward: (6, 2) closed polygon, m."""
    half, beam = length / 2.0, length * 0.2
    local = np.array([[half, 0.0], [half * 0.4, beam], [-half, beam], [-half, -beam], [half * 0.4, -beam], [half, 0.0]])
    c, s = math.cos(psi), math.sin(psi)
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


class ViewerError(RuntimeError):
    """The requested viewer could not start."""


class Visualiser:
    """The viz node: consumes the run's messages from an `Inbox` and logs them to Rerun."""

    def __init__(
        self,
        bus: Bus,
        scenario: Scenario,
        run_name: str,
        mode: str,
        out_dir: Path | None,
        *,
        viewer_port: int | None = None,
        web_port: int | None = None,
        linger: float = 0.0,
        idle_timeout: float = 120.0,
        announce: bool = True,
        stop: threading.Event | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"viz mode {mode!r}: expected one of {', '.join(MODES)}")
        if mode == "rrd" and out_dir is None:
            raise ValueError("viz mode 'rrd' needs an output directory")
        self.bus, self.scenario, self.mode, self.out_dir = bus, scenario, mode, out_dir
        self.keys = messages.Keys(run_name)
        self.run_name = run_name
        self.viewer_port, self.web_port, self.linger, self.idle_timeout = viewer_port, web_port, linger, idle_timeout
        self.announce = announce
        self.stop = stop or threading.Event()  # set it to end the node (and its linger) early
        self.inbox = Inbox()
        self.rec: rr.RecordingStream | None = None
        self.viewer: subprocess.Popen | None = None
        self.viewer_pid: int | None = None
        self.url: str | None = None
        self.message: str | None = None  # why the viewer did not start, if it did not
        self.colors = vessel_colors(scenario)
        self.ids = [v.id for v in scenario.vessels]
        self.leader = scenario.leader.id
        c = scenario.controller
        self.d_a, self.d_r, self.goal_radius = c.detection_range, c.safety_range, c.goal_radius
        self.trails: dict[str, list[tuple[float, float]]] = {v: [] for v in self.ids}
        self.states: dict[int, dict[str, messages.State]] = {}
        self.obstacles: dict[int, messages.Obstacles] = {}
        self.static_obstacles: dict[str, tuple[float, float, float]] = {}
        self.headings: dict[str, tuple[float, float]] = {}  # vessel -> (last psi, unwrapped), rad
        self.movers: set[str] = set()  # obstacles whose style is logged (static)
        self.columns: dict[str, tuple[list[float], list[float]]] = {}
        self.ticks_queued = 0
        self.columns_sent = time.monotonic()
        self.last_report: dict[str, float] = {}
        self.delivered: dict[str, int] = {v: 0 for v in self.ids}
        self.dropped: dict[str, int] = {v: 0 for v in self.ids}
        self.reached: set[str] = set()
        self.touching: set[tuple[str, str]] = set()
        self.bus_events: set[tuple[str, str]] = set()  # (kind, vessel) the bus has reported
        self.tasks_started: set[int] = set()
        self.stats: dict[str, dict[str, Any]] = {}
        self.sim_seen = False
        self.last_tick = 0.0
        self.lost: list[tuple[float, str]] = []  # agents whose token dropped: (t, vessel)
        self.done = False
        self.counts: dict[str, int] = {}

    # --- setup ---------------------------------------------------------------------------

    def subscribe(self) -> None:
        """Subscribe to every key of the run; then declare the liveliness token."""
        k, box = self.keys, self.inbox
        self.bus.subscribe(k.clock, messages.Tick, box.handler("tick"))
        self.bus.subscribe(f"{k.root}/vessel/*/state", messages.State, box.handler("state"))
        self.bus.subscribe(f"{k.root}/vessel/*/command", messages.Command, box.handler("command"))
        self.bus.subscribe(f"{k.root}/vessel/*/report", messages.Report, box.handler("report"))
        self.bus.subscribe(k.obstacles, messages.Obstacles, box.handler("obstacles"))
        self.bus.subscribe(k.events, messages.Event, box.handler("event"))
        self.bus.subscribe(k.stats, messages.Stats, box.handler("stats"))
        self.bus.watch(k.alive("world-sim", "*"), lambda key, alive: box.put("sim", alive))
        self.bus.watch(k.alive("agent", "*"), lambda key, alive: box.put("agent", (key.rsplit("/", 1)[-1], alive)))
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
        sinks: list[Any] = []
        rrd = self.out_dir / RECORDING if self.out_dir is not None else None
        try:
            if self.mode == "spawn":
                sinks.append(rr.GrpcSink(self._spawn_viewer()))
            elif self.mode == "web":
                sinks.append(self._serve_web(rr))
        except ViewerError as exc:
            self.message = str(exc)
            where = f"recording to {rrd} only" if rrd is not None else "nothing will be shown"
            self._say(f"cannot start the {self.mode} viewer: {exc}; {where}")
        if rrd is not None:
            rrd.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(rrd))
        if not sinks:
            return  # keep consuming, log nothing: a recording with no sink would only grow
        rec.set_sinks(*sinks, default_blueprint=self.blueprint())
        self.rec = rec
        self.log_static()

    def _spawn_viewer(self, wait: float = 15.0) -> str:
        """The gRPC address of a native viewer: one already listening, or one started now."""
        port = self.viewer_port or VIEWER_PORT
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        if port_open(port):
            self._say(f"using the Rerun viewer already listening on port {port}")
            return url
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ViewerError("no DISPLAY or WAYLAND_DISPLAY to open a window on (try --viz web or --viz rrd)")
        exe = viewer_binary()
        if not exe.exists():
            raise ViewerError(f"no viewer binary at {exe}")
        log_path = (self.out_dir / "logs" / "rerun-viewer.log") if self.out_dir is not None else Path(os.devnull)
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, "ab") as stream:
            # Its own session: the window outlives the run (and the launcher's stop signal).
            proc = subprocess.Popen(
                [str(exe), "--port", str(port), "--hide-welcome-screen", "--expect-data-soon"],
                stdout=stream,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            code = proc.poll()
            if code is not None:
                raise ViewerError(f"the viewer exited with status {code}: {_last_line(log_path)}")
            if port_open(port):
                self.viewer, self.viewer_pid = proc, proc.pid
                self._say(f"Rerun viewer started, pid {proc.pid}, port {port}")
                return url
            time.sleep(0.1)
        proc.terminate()
        raise ViewerError(f"the viewer did not open port {port} within {wait:.0f} s")

    def _serve_web(self, rr: Any) -> Any:
        """A gRPC server sink and the web viewer on it; prints the address to open."""
        grpc_port = _pick_port(self.viewer_port, VIEWER_PORT)
        web_port = _pick_port(self.web_port, WEB_PORT)
        try:
            sink = rr.GrpcServerSink(port=grpc_port)
            rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=f"rerun+http://127.0.0.1:{grpc_port}/proxy")
        except Exception as exc:  # a port taken, a bind refused: say so, do not fail the run
            raise ViewerError(f"{type(exc).__name__}: {exc}") from None
        self.viewer_port, self.web_port = grpc_port, web_port
        self.url = web_url(web_port, grpc_port)
        self._say(f"web viewer at {self.url}")
        return sink

    def blueprint(self) -> Any:
        """The layout: the map beside the time series, comms and the event log."""
        import rerun.blueprint as rrb

        (x0, x1), (y0, y1) = self.scenario.area
        pad = 0.04 * max(x1 - x0, y1 - y0)
        bounds = rrb.VisualBounds2D(x_range=[x0 - pad, x1 + pad], y_range=[-y1 - pad, -y0 + pad])  # map/world flips y
        # The vessels' colours are the same in every plot: one legend (on V) is enough.
        series = [
            rrb.TimeSeriesView(
                origin=f"/series/{name}", name=title, plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom, visible=name == "V")
            )
            for name, title in SERIES
        ]
        comms = rrb.Vertical(
            rrb.TimeSeriesView(origin="/comms/staleness", name="Newest report's age (s)"),
            rrb.TimeSeriesView(origin="/comms/mode", name="Peer mode: 0 fresh, 1 stale, 2 contact, 3 none"),
            rrb.TimeSeriesView(
                origin="/comms", contents=["/comms/delivered/**", "/comms/dropped/**"], name="Peer reports delivered / dropped"
            ),
            rrb.TextLogView(origin="/events", name="Events"),
            rrb.TextDocumentView(origin="/comms/stats", name="Node counters"),
            row_shares=[2, 2, 2, 3, 2],
        )
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial2DView(origin="/map", name="Map", visual_bounds=bounds),
                rrb.Grid(*series, grid_columns=2),
                comms,
                column_shares=[5, 4, 2],
            ),
            rrb.TimePanel(timeline=TIMELINE, play_state="following", state="collapsed"),
            collapse_panels=True,
        )

    def log_static(self) -> None:
        """What does not change: the flip, the area, goals, starts, and every entity's style.

        Styles (colours, radii, labels, range sizes) are logged once as static components;
        each tick then logs only the geometry, which costs a fraction of a full archetype.
        """
        import rerun as rr

        rec = self.rec
        assert rec is not None
        ui = rr.Radius.ui_points
        rec.log("map/world", rr.Transform3D(mat3x3=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), static=True)
        (x0, x1), (y0, y1) = self.scenario.area
        rec.log(
            "map/world/area",
            rr.LineStrips2D([[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]], colors=[AREA_COLOR], radii=ui(1.0)),
            static=True,
        )
        for v in self.scenario.vessels:
            color = self.colors[v.id]
            base = f"map/world/vessels/{entity_name(v.id)}"
            rec.log(
                f"{base}/start",
                rr.Points2D([v.start], colors=[color], radii=ui(4.0), labels=[f"{v.id} start"], show_labels=False),
                static=True,
            )
            if v.goal is not None:
                rec.log(
                    f"map/world/goal/{entity_name(v.id)}",
                    rr.Ellipses2D(
                        centers=[v.goal],
                        half_sizes=[[self.goal_radius, self.goal_radius]],
                        colors=[GOAL_COLOR],
                        line_radii=ui(1.5),
                        labels=[f"{v.id} goal"],
                    ),
                    static=True,
                )
            rec.log(f"{base}/hull", rr.LineStrips2D.from_fields(colors=[color], radii=ui(1.5)), static=True)
            rec.log(
                f"{base}/marker",
                rr.Points2D.from_fields(colors=[color], radii=ui(4.0), labels=[v.id], show_labels=True),
                static=True,
            )
            rec.log(f"{base}/heading", rr.Arrows2D.from_fields(colors=[color], radii=ui(1.0)), static=True)
            rec.log(f"{base}/trail", rr.LineStrips2D.from_fields(colors=[color], radii=ui(1.0)), static=True)
            rec.log(
                f"{base}/ranges",
                rr.Ellipses2D.from_fields(
                    half_sizes=[[self.d_a, self.d_a], [self.d_r, self.d_r]],
                    colors=[(*color, 70), (*color, 140)],
                    line_radii=ui(0.75),
                    labels=[f"{v.id} detection range {self.d_a:.0f} m", f"{v.id} safety range {self.d_r:.0f} m"],
                    show_labels=False,
                ),
                static=True,
            )
            rec.log(
                f"{base}/plan",
                rr.LineStrips2D.from_fields(colors=[PLAN_COLOR], radii=ui(1.25), labels=[f"{v.id} predicted"], show_labels=False),
                static=True,
            )
            rec.log(
                f"{base}/target",
                rr.Points2D.from_fields(colors=[color], radii=ui(3.0), labels=[f"{v.id} sub-target"], show_labels=False),
                static=True,
            )
            if v.role == "follower":
                rec.log(
                    f"{base}/slot",
                    rr.Points2D.from_fields(colors=[color], radii=ui(2.0), labels=[f"{v.id} slot"], show_labels=False),
                    static=True,
                )
        for m in self.scenario.dynamic:
            rec.log(
                f"map/world/obstacles/{entity_name(m.id)}",
                rr.Ellipses2D.from_fields(
                    half_sizes=[[m.radius, m.radius]],
                    colors=[DYNAMIC_OBSTACLE_COLOR],
                    labels=[m.id],
                    show_labels=True,
                    line_radii=ui(1.5),
                ),
                static=True,
            )
            self.movers.add(m.id)
        for name, _ in SERIES:
            for v in self.scenario.vessels:
                if name == "E" and v.role != "follower":
                    continue
                rec.log(
                    f"series/{name}/{entity_name(v.id)}",
                    rr.SeriesLines(colors=[self.colors[v.id]], names=[v.id], widths=[1.5]),
                    static=True,
                )
        for v in self.ids:
            rec.log(f"comms/staleness/{entity_name(v)}", rr.SeriesLines(colors=[self.colors[v]], names=[v]), static=True)
            rec.log(
                f"comms/delivered/{entity_name(v)}",
                rr.SeriesLines(colors=[self.colors[v]], names=[f"{v} delivered"]),
                static=True,
            )
            rec.log(
                f"comms/dropped/{entity_name(v)}",
                rr.SeriesLines(colors=[self.colors[v]], names=[f"{v} dropped"], widths=[3.0]),
                static=True,
            )
            for peer in self.ids:
                if peer != v:
                    rec.log(
                        f"comms/mode/{entity_name(v)}/{entity_name(peer)}",
                        rr.SeriesLines(colors=[self.colors[v]], names=[f"{v} ← {peer}"]),
                        static=True,
                    )
        rec.log(
            "comms/stats",
            rr.TextDocument("The nodes report their counters at the end of the run.", media_type="text/markdown"),
            static=True,
        )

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

    # --- the loop ------------------------------------------------------------------------

    def serve(self) -> None:
        """Log the run until the clock says done or the simulator's token drops."""
        import rerun  # noqa: F401  (about 1 s: before the token, so not during the run)

        self.subscribe()
        try:
            self.open()
            last = time.monotonic()
            while not self.done and not self.stop.is_set():
                item = self.inbox.get(0.2)
                if item is None:
                    if time.monotonic() - last > self.idle_timeout:
                        self._say(f"nothing heard for {self.idle_timeout:.0f} s, stopping")
                        break
                    continue
                last = time.monotonic()
                self.take(*item)
            self.drain()
            if self.linger > 0 and self.rec is not None and self.mode in ("web", "spawn"):
                self._say(f"run over; serving the viewer {self.linger:.0f} s more")
                self.stop.wait(self.linger)
        finally:
            self.close()

    def drain(self, quiet: float = 0.3, limit: float = 3.0) -> None:
        """After the end: what is still in flight (last commands, the nodes' counters)."""
        end = time.monotonic() + limit
        while time.monotonic() < end:
            item = self.inbox.get(quiet)
            if item is None:
                break
            self.take(*item)
        self.log_stats()

    def close(self) -> None:
        """Flush and disconnect: the file gets its footer. The spawned viewer stays open."""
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

    def take(self, tag: str, msg: Any) -> None:
        """Handle one message from the inbox."""
        self.counts[tag] = self.counts.get(tag, 0) + 1
        if tag == "sim":
            if msg:
                self.sim_seen = True
            elif self.sim_seen and not self.done:
                self.event_text(None, "the simulator is gone", "WARN")
                self.done = True
            return
        if tag == "tick":
            if msg.done:
                self.done = True
            self.on_tick(msg)
            return
        if self.rec is None:
            return
        handler = getattr(self, f"on_{tag}")
        handler(msg)

    def _at(self, t: float) -> rr.RecordingStream:
        rec = self.rec
        assert rec is not None
        rec.set_time(TIMELINE, duration=float(t))
        return rec

    def on_tick(self, tick: messages.Tick) -> None:
        """Staleness of every vessel's newest report; formation changes that start now."""
        if self.rec is None:
            return
        self.last_tick = tick.t
        if not tick.done:
            for t, vessel in self.lost:
                self.event_text(t, f"agent {vessel} lost (its liveliness token dropped)", "WARN")
        self.lost.clear()
        for peer, t in self.last_report.items():
            self.scalar(f"comms/staleness/{entity_name(peer)}", tick.t, tick.t - t)
        for i, task in enumerate(self.scenario.tasks):
            if i not in self.tasks_started and tick.t >= task.at:
                self.tasks_started.add(i)
                if ("formation_change", "") not in self.bus_events:
                    self.event_text(task.at, f"formation change starts (scheduled, over {task.duration:.0f} s)", "INFO")
        if tick.done:
            self.event_text(tick.t, "run done", "INFO")
        for k in [k for k in self.states if k < tick.k - 2]:
            self.finish_tick(k)
        self.flush_columns(force=tick.done)

    def on_state(self, st: messages.State) -> None:
        """Pose, hull, trail, ranges; V, psi, n; D and E once the tick is complete."""
        import rerun as rr

        rec = self._at(st.t)
        vid, x = st.vessel, st.x
        base = f"map/world/vessels/{entity_name(vid)}"
        px, py, psi = float(x[X]), float(x[Y]), float(x[PSI])
        here = np.array([[px, py]])
        length = self.scenario.vessel(vid).model.length
        rec.log(f"{base}/hull", rr.LineStrips2D.from_fields(strips=[hull_outline(px, py, psi, length)]))
        rec.log(f"{base}/marker", rr.Points2D.from_fields(positions=here))
        rec.log(f"{base}/heading", rr.Arrows2D.from_fields(vectors=[[40.0 * math.cos(psi), 40.0 * math.sin(psi)]], origins=here))
        trail = self.trails.setdefault(vid, [])
        trail.append((px, py))
        rec.log(f"{base}/trail", rr.LineStrips2D.from_fields(strips=[_decimate(trail)]))
        rec.log(f"{base}/ranges", rr.Ellipses2D.from_fields(centers=np.repeat(here, 2, axis=0)))
        name = entity_name(vid)
        self.scalar(f"series/V/{name}", st.t, speed(x))
        raw, unwrapped = self.headings.get(vid, (psi, psi))
        unwrapped += math.remainder(psi - raw, math.tau)  # no jumps at +-180 deg: a full turn is 360 more
        self.headings[vid] = (psi, unwrapped)
        self.scalar(f"series/psi/{name}", st.t, math.degrees(unwrapped))
        self.scalar(f"series/n/{name}", st.t, float(x[N]))
        self.states.setdefault(st.k, {})[vid] = st
        self.try_finish(st.k)

    def on_obstacles(self, ob: messages.Obstacles) -> None:
        """Fixed obstacles once (static), moving ones at this tick."""
        import rerun as rr

        rec = self._at(ob.t)
        for ident, row in zip(ob.ids, ob.circles):
            x, y, r, vx, vy = (float(v) for v in row)
            path = f"map/world/obstacles/{entity_name(ident)}"
            if vx == 0.0 and vy == 0.0:
                if self.static_obstacles.get(ident) == (x, y, r):
                    continue
                self.static_obstacles[ident] = (x, y, r)
                rec.log(
                    path,
                    rr.Ellipses2D(
                        centers=[[x, y]],
                        half_sizes=[[r, r]],
                        colors=[STATIC_OBSTACLE_COLOR],
                        labels=[ident],
                        show_labels=False,
                        line_radii=rr.Radius.ui_points(1.0),
                    ),
                    static=True,
                )
            elif ident in self.movers:
                rec.log(path, rr.Ellipses2D.from_fields(centers=[[x, y]]))
            else:  # a mover the scenario does not list: style and all
                rec.log(
                    path,
                    rr.Ellipses2D(
                        centers=[[x, y]],
                        half_sizes=[[r, r]],
                        colors=[DYNAMIC_OBSTACLE_COLOR],
                        labels=[ident],
                        show_labels=True,
                        line_radii=rr.Radius.ui_points(1.5),
                    ),
                )
        self.obstacles[ob.k] = ob
        self.try_finish(ob.k)

    def on_command(self, cmd: messages.Command) -> None:
        """delta, T, the sub-target, and the modes the vessel used for its peers."""
        import rerun as rr

        vid, t = cmd.sender, cmd.t
        name = entity_name(vid)
        self.scalar(f"series/delta/{name}", t, math.degrees(cmd.delta))
        self.scalar(f"series/T/{name}", t, cmd.T)
        target = np.asarray(cmd.target, dtype=float)
        if target.shape == (2,) and np.all(np.isfinite(target)):
            self._at(t).log(f"map/world/vessels/{name}/target", rr.Points2D.from_fields(positions=target[None, :]))
        for peer, mode in cmd.peer_modes.items():
            self.scalar(f"comms/mode/{name}/{entity_name(peer)}", t, float(PEER_MODES.get(mode, 3)))
        if cmd.peer_modes:
            fresh = sum(1 for m in cmd.peer_modes.values() if m == "fresh")
            self.delivered[vid] = self.delivered.get(vid, 0) + fresh
            self.dropped[vid] = self.dropped.get(vid, 0) + len(cmd.peer_modes) - fresh
            self.scalar(f"comms/delivered/{name}", t, self.delivered[vid])
            self.scalar(f"comms/dropped/{name}", t, self.dropped[vid])

    def on_report(self, rep: messages.Report) -> None:
        """The vessel's predicted trajectory, in green."""
        import rerun as rr

        self.last_report[rep.sender] = max(rep.t, self.last_report.get(rep.sender, -math.inf))
        plan = np.asarray(rep.plan, dtype=float)
        if plan.ndim != 2 or plan.shape[1] != 2 or len(plan) < 2:
            return
        rec = self._at(rep.t)
        rec.log(f"map/world/vessels/{entity_name(rep.sender)}/plan", rr.LineStrips2D.from_fields(strips=[plan]))

    def on_event(self, ev: messages.Event) -> None:
        """An event on the bus, as text."""
        vessel = str(ev.data.get("vessel", ""))
        self.bus_events.add((ev.kind, vessel))
        if ev.kind == "formation_change":
            self.bus_events.add((ev.kind, ""))
        details = ", ".join(f"{k}={v}" for k, v in ev.data.items())
        self.event_text(
            ev.t, f"{ev.kind}" + (f": {details}" if details else ""), "WARN" if ev.kind in ("collision", "fault") else "INFO"
        )

    def on_stats(self, st: messages.Stats) -> None:
        """A node's end-of-run counters (shown once the run is over)."""
        self.stats[st.name] = dict(st.counters)

    def on_agent(self, item: tuple[str, bool]) -> None:
        """An agent's liveliness token came or went."""
        vessel, alive = item
        if not alive and not self.done:
            # Held until the next tick: at the end every agent leaves, which is not news, and
            # its token may drop before the last tick reaches this node.
            self.lost.append((self.last_tick, vessel))

    # --- per tick ------------------------------------------------------------------------

    def try_finish(self, k: int) -> None:
        """Finish tick k when every vessel's state and the obstacle report are in."""
        if k in self.obstacles and len(self.states.get(k, {})) == len(self.ids):
            self.finish_tick(k)

    def finish_tick(self, k: int) -> None:
        """D and E for tick k (as `World.record` computes them), goals and collisions."""
        import rerun as rr

        states = self.states.pop(k, {})
        ob = self.obstacles.pop(k, None)
        for old in [j for j in self.obstacles if j < k]:
            del self.obstacles[old]
        if not states or self.rec is None:
            return
        t = next(iter(states.values())).t
        rec = self._at(t)
        circles = geometry.move(ob.circles, 0.0) if ob is not None else None
        lead = states.get(self.leader)
        lead_done = self.leader in self.reached
        for vid, st in states.items():
            v = self.scenario.vessel(vid)
            pos = np.asarray(st.x[:2], dtype=float)
            if circles is not None:
                near = float(geometry.clearance(pos, circles)[0])
                self.scalar(f"series/D/{entity_name(vid)}", t, min(near, self.d_r))
                self.infer_obstacle_collisions(t, vid, pos, circles, ob.ids, v.model.length)  # type: ignore[union-attr]
            desired = None
            if v.slot is not None and lead is not None and vid != self.leader:
                desired = formation.desired_position(vid, v.slot, self.scenario.tasks, t, np.asarray(lead.x[:2]), course(lead.x), self.scenario.controller)
                self.scalar(f"series/E/{entity_name(vid)}", t, float(np.hypot(*(pos - desired))))
                rec.log(f"map/world/vessels/{entity_name(vid)}/slot", rr.Points2D.from_fields(positions=desired[None, :]))
            end = (
                np.asarray(v.goal, dtype=float) if vid == self.leader and v.goal is not None else (desired if lead_done else None)
            )
            if vid not in self.reached and end is not None and np.hypot(*(pos - end)) <= self.goal_radius:
                self.reached.add(vid)
                if ("goal", vid) not in self.bus_events:
                    self.event_text(t, f"goal: {vid} in its end area (inferred at the tick)", "INFO")
        self.infer_vessel_collisions(t, states)

    def infer_obstacle_collisions(
        self, t: float, vid: str, pos: np.ndarray, circles: np.ndarray, ids: Sequence[str], length: float
    ) -> None:
        """A collision with an obstacle seen at a tick (the simulator checks every physics step)."""
        if len(circles) == 0:
            return
        edge = np.hypot(circles[:, 0] - pos[0], circles[:, 1] - pos[1]) - circles[:, 2]
        for j in np.nonzero(edge < length / 2.0)[0]:
            self._collision(t, vid, str(ids[j]))

    def infer_vessel_collisions(self, t: float, states: dict[str, messages.State]) -> None:
        """Two hulls touching at a tick."""
        ids = sorted(states)
        for a in range(len(ids)):
            for b in range(a + 1, len(ids)):
                pa, pb = states[ids[a]].x[:2], states[ids[b]].x[:2]
                limit = (self.scenario.vessel(ids[a]).model.length + self.scenario.vessel(ids[b]).model.length) / 2.0
                if float(np.hypot(*(pa - pb))) < limit:
                    self._collision(t, ids[a], f"vessel:{ids[b]}")

    def _collision(self, t: float, vessel: str, other: str) -> None:
        if (vessel, other) in self.touching:
            return
        self.touching.add((vessel, other))
        if ("collision", vessel) not in self.bus_events:
            self.event_text(t, f"collision: {vessel} with {other} (inferred at the tick)", "ERROR")

    def event_text(self, t: float | None, text: str, level: str) -> None:
        """One line of the event log, at time t (None: the newest time logged)."""
        if self.rec is None:
            return
        import rerun as rr

        rec = self._at(t) if t is not None else self.rec
        rec.log("events", rr.TextLog(text, level=level))

    def log_stats(self) -> None:
        """The nodes' counters as a table."""
        if self.rec is None or not self.stats:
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
        self.rec.log("comms/stats", rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)


def _decimate(points: list[tuple[float, float]], limit: int = 2000) -> np.ndarray:
    """At most `limit` points of a trail, always with the newest."""
    arr = np.asarray(points, dtype=float)
    if len(arr) <= limit:
        return arr
    stride = math.ceil(len(arr) / limit)
    return np.vstack([arr[::stride], arr[-1:]])


def _last_line(path: Path) -> str:
    try:
        lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return "(no log)"
    return lines[-1][-300:] if lines else "(no output)"


def run(bus: Bus, scenario: Scenario, run_name: str, mode: str, out_dir: Path | None, **options: Any) -> None:
    """Serve the visualiser until the clock says done or the simulator's token drops.

    mode: "spawn" (a native viewer), "web" (a gRPC server and the web viewer; the address
    is printed) or "rrd" (out_dir/recording.rrd only). With an out_dir every mode also
    writes recording.rrd. A viewer that cannot start is reported in one line and the node
    goes on recording to the file (or, with no out_dir, just consumes): it never holds
    up the run. options: viewer_port, web_port, linger (s to keep serving a viewer after
    the run), idle_timeout, announce (print one-line notices), stop (a threading.Event).
    """
    Visualiser(bus, scenario, run_name, mode, out_dir, **options).serve()


def start_memory(
    hub: Hub, scenario: Scenario, run_name: str, mode: str, out_dir: Path | None, timeout: float = 10.0, **options: Any
) -> threading.Thread:
    """Start the viz node as a thread on an in-memory hub; return once it has subscribed.

    A failure of the node is logged and never raised: visualisation does not fail a run.
    """
    bus = MemoryBus(hub, NAME)
    ready = threading.Event()
    token = messages.Keys(run_name).alive("viz", NAME)
    watcher = MemoryBus(hub, f"{NAME}-watch")
    watcher.watch(token, lambda key, alive: ready.set() if alive else None)

    def body() -> None:
        try:
            run(bus, scenario, run_name, mode, out_dir, **options)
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


# --- reading a recording -----------------------------------------------------------------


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


# --- the process -------------------------------------------------------------------------

DESCRIPTION = """The visualiser of a fleet run: logs the run's bus to Rerun on the sim_time timeline.

  python -m fleet.viewer.viz --mode rrd --out DIR --run NAME --connect tcp/SIM_HOST:7447

--mode spawn opens a native viewer (needs a display), --mode web serves the web viewer and
prints its address, --mode rrd writes DIR/recording.rrd; with --out every mode writes it.
"""


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m fleet.viewer.viz`: the viz node as its own process."""
    from fleet.runtime import shell

    ap = argparse.ArgumentParser(
        prog="fleet-viz",
        description=DESCRIPTION,
        epilog=shell.ENDPOINT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        conflict_handler="resolve",
    )
    shell.add_bus_options(ap)
    # --mode is the viz mode here (docs/spec.md, "The nodes, started by hand"); the Zenoh session mode moves to --session-mode.
    ap.add_argument("--mode", choices=MODES, default="rrd", help="spawn | web | rrd (default rrd)")
    ap.add_argument("--session-mode", choices=("peer", "client"), default="peer", help="Zenoh session mode (default peer)")
    ap.add_argument("--out", help="run directory: recording.rrd goes there")
    ap.add_argument(
        "--viewer-port",
        type=int,
        help=f"gRPC port of the native viewer or the web mode's server (default {VIEWER_PORT}, or a free one)",
    )
    ap.add_argument("--web-port", type=int, help=f"HTTP port of the web viewer (default {WEB_PORT}, or a free one)")
    ap.add_argument("--linger", type=float, default=0.0, help="seconds to keep serving a viewer after the run (web, spawn)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(message)s")
    if not args.run:
        ap.error("--run is required")
    if args.mode == "rrd" and not args.out:
        ap.error("--mode rrd needs --out DIR")
    bus_args = argparse.Namespace(**vars(args))
    bus_args.mode = args.session_mode
    out = Path(args.out) if args.out else None

    def body() -> None:
        with shell.open_bus(NAME, bus_args) as bus:
            sc = shell.fetch_scenario(bus, args.run)
            run(bus, sc, args.run, args.mode, out, viewer_port=args.viewer_port, web_port=args.web_port, linger=args.linger)

    return shell.main_guard(body)


if __name__ == "__main__":
    raise SystemExit(main())

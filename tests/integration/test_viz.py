"""The viewer node on the in-memory bus: what it records, that it never holds up a run, and
(where Chromium is installed) that the web viewer draws the map."""

from __future__ import annotations

import base64
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fleet.config import scenario as scenario_io
from fleet.core.params import Scenario
from fleet.viewer import node as viewer_node
from fleet.viewer import sinks, styles
from fleet.viewer.recording import RECORDING, TIMELINE, entity_name, read_plans, read_scalars
from fleet.wire.bus import Hub, MemoryBus
from fleet.wire.messages import Keys
from vessel_agent import node as agent_node
from world_sim import obstacle_node, obstacles, sim_node

pytest.importorskip("rerun")

ROOT = Path(__file__).resolve().parents[2]
SERIES = ("V", "psi", "n", "delta", "T", "D")


def short(name: str, duration: float = 30.0) -> Scenario:
    """A paper scenario cut short."""
    return scenario_io.load(ROOT / "scenarios" / f"{name}.toml", [f"run.duration={duration}"])


def run_with_viz(
    sc: Scenario, out: Path, viewer: str = "rrd", viz_join: float = 20.0, **options: object
) -> tuple[dict, threading.Thread]:
    """Every node of a run on one hub, as `run_memory` does, plus the viewer node in a thread."""
    hub, name = Hub(), sc.run.name
    threads = []

    def node(target, bus: MemoryBus) -> threading.Thread:  # type: ignore[no-untyped-def]
        def body() -> None:
            try:
                target(bus)
            finally:
                bus.close()

        return threading.Thread(target=body, daemon=True)

    threads.append(node(lambda b: obstacle_node.run(b, sc, name), MemoryBus(hub, obstacle_node.NAME)))
    for v in sc.vessels:
        threads.append(node(lambda b, vid=v.id: agent_node.run(b, sc, vid, name), MemoryBus(hub, f"vessel-agent:{v.id}")))
    viz_thread = viewer_node.start_memory(hub, sc, name, viewer, out, **options)
    assert viz_thread.is_alive(), "the viewer node did not come up"
    sim_bus = MemoryBus(hub, sim_node.NAME)
    sim = sim_node.Simulator(sim_bus, sc, name, out)
    for th in threads:
        th.start()
    try:
        result = sim.run()
    finally:
        sim_bus.close()
    for th in threads:
        th.join(timeout=10)
    if viz_join:
        viz_thread.join(timeout=viz_join)
    return result, viz_thread


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Scenario, Path, dict, float]:
    """Paper Test two (static and moving obstacles), 30 s, recorded in rrd mode."""
    sc = short("paper-test-2")
    out = tmp_path_factory.mktemp("viz-rrd")
    started = time.monotonic()
    result, thread = run_with_viz(sc, out, "rrd")
    assert not thread.is_alive(), "the viz node did not stop when the run ended"
    return sc, out, result, time.monotonic() - started


def test_recording_has_every_vessel_and_obstacle_on_sim_time(recorded: tuple[Scenario, Path, dict, float]) -> None:
    sc, out, _, _ = recorded
    rrd = out / RECORDING
    assert rrd.is_file() and rrd.stat().st_size > 0
    from rerun.chunk import RrdReader

    chunks = RrdReader(rrd).stream().to_chunks()
    found: dict[str, set[str]] = {}
    for chunk in chunks:
        found.setdefault(chunk.entity_path, set()).update(chunk.timeline_names)
    RrdReader(rrd).store()  # reads the footer's manifest: fails on a file that was not closed properly

    def on_sim_time(entity: str) -> None:
        assert entity in found, f"no entity {entity}"
        assert TIMELINE in found[entity], f"{entity} has no data on {TIMELINE}: {sorted(found[entity])}"

    for v in sc.vessels:
        base = f"/map/world/vessels/{v.id}"
        for part in ("hull", "marker", "heading", "trail", "plan", "target", "ranges"):
            on_sim_time(f"{base}/{part}")
        assert f"{base}/start" in found
        for q in SERIES:
            on_sim_time(f"/series/{q}/{v.id}")
        if v.role == "follower":
            on_sim_time(f"/series/E/{v.id}")
            on_sim_time(f"{base}/slot")
        on_sim_time(f"/comms/staleness/{v.id}")
        on_sim_time(f"/comms/delivered/{v.id}")
    field = obstacles.build(sc)
    moving = {m.id for m in sc.dynamic}
    assert moving, "the scenario should have moving obstacles"
    for ident in field.ids:
        entity = f"/map/world/obstacles/{entity_name(ident)}"
        assert entity in found, f"no entity for obstacle {ident}"
        if ident in moving:
            on_sim_time(entity)
    assert f"/map/world/goal/{sc.leader.id}" in found
    assert "/map/world/area" in found
    on_sim_time("/events")


def test_recorded_series_match_the_simulator(recorded: tuple[Scenario, Path, dict, float]) -> None:
    """D and E are computed with the simulator's own functions: they match timeseries.csv."""
    sc, out, _, _ = recorded
    rows = list(csv.DictReader(open(out / "timeseries.csv")))
    for v in sc.vessels:
        mine = [r for r in rows if r["vessel"] == v.id]
        for q, col in (("V", "V"), ("n", "n_rpm"), ("delta", "delta_deg"), ("D", "D"), ("E", "E")):
            if q == "E" and v.role != "follower":
                continue
            t, values = read_scalars(out / RECORDING, f"series/{q}/{v.id}")
            assert len(t) == len(mine), f"{q}/{v.id}: {len(t)} points for {len(mine)} ticks"
            np.testing.assert_allclose(t, [float(r["t"]) for r in mine])
            np.testing.assert_allclose(values, [float(r[col]) for r in mine], atol=2e-6, err_msg=f"{q}/{v.id}")


def test_plans_read_back_for_the_report(recorded: tuple[Scenario, Path, dict, float]) -> None:
    sc, out, _, _ = recorded
    plans = read_plans(out / RECORDING)
    assert set(plans) == {v.id for v in sc.vessels}
    t, plan = plans[sc.leader.id][0]
    assert t == 0.0 and plan.ndim == 2 and plan.shape[1] == 2 and len(plan) > 2


def test_report_uses_the_recording(recorded: tuple[Scenario, Path, dict, float]) -> None:
    from fleet.tools.report import report

    _, out, _, _ = recorded
    text = report(out).read_text()
    assert "Predicted trajectories (green) from recording.rrd" in text
    assert (out / "figures" / "motion.png").stat().st_size > 10_000


def test_spawn_without_a_display_records_and_does_not_hang(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    sc = short("paper-test-1", 10.0)
    started = time.monotonic()
    _, thread = run_with_viz(sc, tmp_path, "spawn", viewer_port=sinks.free_port())
    assert not thread.is_alive()
    assert time.monotonic() - started < 60
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if "cannot start the spawn viewer" in ln]
    assert len(lines) == 1 and "DISPLAY" in lines[0], err
    assert (tmp_path / RECORDING).stat().st_size > 0


def test_node_ends_when_the_simulator_token_drops(tmp_path: Path) -> None:
    """No Tick(done) ever comes: the simulator's liveliness token going away ends the node."""
    sc = short("paper-test-1", 10.0)
    hub = Hub()
    sim = MemoryBus(hub, sim_node.NAME)
    sim.token(Keys(sc.run.name).alive("world-sim", sim_node.NAME))
    thread = viewer_node.start_memory(hub, sc, sc.run.name, "rrd", tmp_path)
    time.sleep(0.3)
    sim.close()
    thread.join(timeout=15)
    assert not thread.is_alive()
    assert (tmp_path / RECORDING).is_file()


def test_bad_viewer_and_rrd_without_a_directory_are_refused() -> None:
    sc = short("paper-test-1", 10.0)
    bus = MemoryBus(Hub(), "viz")
    with pytest.raises(ValueError, match="expected one of"):
        viewer_node.Visualiser(bus, sc, "x", "window", None)
    with pytest.raises(ValueError, match="needs an output directory"):
        viewer_node.Visualiser(bus, sc, "x", "rrd", None)


def test_python_m_fleet_viewer_help() -> None:
    out = subprocess.run([sys.executable, "-m", "fleet.viewer", "--help"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0
    # the viewer's own option, and the bus options every node shares (--mode is the Zenoh session's)
    assert "--viewer {spawn,web,rrd}" in out.stdout and "--connect" in out.stdout and "--mode {peer,client}" in out.stdout


# --- the web viewer in headless Chromium ----------------------------------------------------

# FLEET_REQUIRE_VIEWER=1 (CI, which installs chromium and Xvfb): a missing browser or display
# fails the viewer tests below instead of skipping them.
REQUIRE_VIEWER = os.environ.get("FLEET_REQUIRE_VIEWER") == "1"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
# Debian's /usr/bin/chromium is a shell wrapper; the binary itself keeps the pipe descriptors simple.
CHROMIUM_BIN = "/usr/lib/chromium/chromium" if os.path.exists("/usr/lib/chromium/chromium") else CHROMIUM
GL_FLAGS = ("--use-angle=swiftshader", "--enable-unsafe-swiftshader")  # software WebGL / WebGPU


class Chromium:
    """Headless Chromium driven over the DevTools protocol on a pipe (fds 3 and 4): no extra packages."""

    def __init__(self, size: tuple[int, int] = (1600, 1000), flags: tuple[str, ...] = GL_FLAGS) -> None:
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()

        def wire() -> None:  # in the child: its fd 3 reads our commands, fd 4 writes replies
            r, w = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(r, 3)
            os.dup2(w, 4)

        self.profile = tempfile.mkdtemp(prefix="fleet-chromium-")
        argv = [
            str(CHROMIUM_BIN),
            "--headless=new",
            "--no-sandbox",
            "--disable-dev-shm-usage",
            "--remote-debugging-pipe",
            "--no-first-run",
            f"--user-data-dir={self.profile}",
            f"--window-size={size[0]},{size[1]}",
            *flags,
            "about:blank",
        ]
        self.proc = subprocess.Popen(
            argv, preexec_fn=wire, close_fds=False, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._n = 0
        self.session: str | None = None
        targets = self.call("Target.getTargets", browser=True)["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", browser=True, targetId=page["targetId"], flatten=True)["sessionId"]

    def call(self, method: str, browser: bool = False, **params: object) -> dict:
        self._n += 1
        msg: dict[str, object] = {"id": self._n, "method": method, "params": params}
        if self.session and not browser:
            msg["sessionId"] = self.session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self._buf:
                chunk = os.read(self._from_child, 1 << 16)
                if not chunk:
                    raise EOFError("chromium closed its DevTools pipe")
                self._buf += chunk
            raw, self._buf = self._buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._n:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def evaluate(self, expression: str) -> object:
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def screenshot(self, path: Path) -> Path:
        path.write_bytes(base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"]))
        return path

    def close(self) -> None:
        try:
            self.call("Browser.close", browser=True)
            self.proc.wait(timeout=10)
        except Exception:
            self.proc.kill()
            self.proc.wait()
        finally:
            os.close(self._to_child)
            os.close(self._from_child)
            shutil.rmtree(self.profile, ignore_errors=True)


GL_PROBE = """(() => {
  const c = document.createElement('canvas');
  const g = c.getContext('webgl2') || c.getContext('webgl');
  if (!g) return 'no WebGL';
  const d = g.getExtension('WEBGL_debug_renderer_info');
  return (d ? g.getParameter(d.UNMASKED_RENDERER_WEBGL) : g.getParameter(g.RENDERER)) + '; WebGPU: ' + !!navigator.gpu;
})()"""


def colour_share(png: Path, rgb: tuple[int, int, int], tol: int = 40) -> float:
    """The share of the map panel's pixels within `tol` of a colour.

    The blueprint puts the map in the left 5/11 of the window: look at its left 40 %,
    below the top bar and above the time panel, where no plot or legend is drawn.
    """
    import matplotlib.image as mpimg

    img = (mpimg.imread(png)[:, :, :3] * 255).astype(int)
    h, w = img.shape[:2]
    region = img[int(0.1 * h) : int(0.95 * h), : int(0.4 * w)]
    return float((np.abs(region - np.array(rgb)).max(axis=2) <= tol).mean())


@pytest.mark.skipif(
    CHROMIUM is None and not REQUIRE_VIEWER,
    reason="chromium is not installed: the web viewer screenshot needs it (apt-get install -y chromium)",
)
def test_web_viewer_draws_the_map_in_headless_chromium(tmp_path: Path) -> None:
    assert CHROMIUM, "FLEET_REQUIRE_VIEWER=1 but chromium is not installed (apt-get install -y chromium)"
    sc = short("paper-test-1", 60.0)
    stop = threading.Event()
    grpc_port, web_port = sinks.free_port(), sinks.free_port()
    _, thread = run_with_viz(sc, tmp_path, "web", viz_join=0, viewer_port=grpc_port, web_port=web_port, linger=120.0, stop=stop)
    shot = tmp_path / "web-viewer.png"
    browser = Chromium()
    try:
        browser.call("Page.enable")
        browser.call("Page.navigate", url=sinks.web_url(web_port, grpc_port))
        gl = None
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            time.sleep(3)
            gl = gl or browser.evaluate(GL_PROBE)
            browser.screenshot(shot)
            # The map is drawn when the obstacles (grey) and the vessels' colours are on screen.
            if colour_share(shot, styles.STATIC_OBSTACLE_COLOR, 12) > 0.001 and all(
                colour_share(shot, c, 45) > 0.00005 for c in styles.vessel_colors(sc).values()
            ):
                break
        print(f"WebGL renderer: {gl}; screenshot: {shot}")
        assert gl and "no WebGL" not in str(gl), f"no WebGL in headless chromium ({gl})"
        assert colour_share(shot, styles.STATIC_OBSTACLE_COLOR, 12) > 0.001, f"no obstacles on the map in the screenshot {shot}"
        for vid, c in styles.vessel_colors(sc).items():
            assert colour_share(shot, c, 45) > 0.00005, f"{vid}'s colour is not on the map in the screenshot {shot}"
    finally:
        browser.close()
        stop.set()
        thread.join(timeout=20)
    keep = os.environ.get("FLEET_VIZ_SCREENSHOT")
    if keep:
        shutil.copy(shot, keep)


# --- the native viewer on a virtual display ---------------------------------------------------

XVFB = shutil.which("Xvfb")


@pytest.mark.skipif(
    XVFB is None and not REQUIRE_VIEWER,
    reason="Xvfb is not installed: the native viewer needs a display (apt-get install -y xvfb mesa-vulkan-drivers)",
)
def test_spawn_starts_the_viewer_binary_and_keeps_its_pid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    assert XVFB, "FLEET_REQUIRE_VIEWER=1 but Xvfb is not installed (apt-get install -y xvfb mesa-vulkan-drivers)"
    display = next(
        n for n in range(90, 140) if not os.path.exists(f"/tmp/.X11-unix/X{n}") and not os.path.exists(f"/tmp/.X{n}-lock")
    )
    xvfb = subprocess.Popen(
        [str(XVFB), f":{display}", "-screen", "0", "1600x1000x24"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    viewer_pid = None
    try:
        deadline = time.monotonic() + 10
        while not os.path.exists(f"/tmp/.X11-unix/X{display}") and time.monotonic() < deadline:
            time.sleep(0.1)
        monkeypatch.setenv("DISPLAY", f":{display}")
        monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
        port = sinks.free_port()
        _, thread = run_with_viz(short("paper-test-1", 20.0), tmp_path, "spawn", viewer_port=port)
        assert not thread.is_alive()
        err = capfd.readouterr().err
        started = [ln for ln in err.splitlines() if "Rerun viewer started, pid" in ln]
        if not started:
            pytest.fail(
                f"the viewer did not start: {err.strip().splitlines()[-1:]} (see {tmp_path / 'logs' / 'rerun-viewer.log'})"
            )
        viewer_pid = int(started[0].split("pid", 1)[1].split(",")[0])
        cmdline = Path(f"/proc/{viewer_pid}/cmdline").read_bytes().split(b"\0")
        assert Path(cmdline[0].decode()).resolve() == sinks.viewer_binary().resolve(), "not the viewer binary itself"
        assert sinks.port_open(port), "the viewer should stay open after the run"
        assert (tmp_path / RECORDING).stat().st_size > 0
    finally:
        if viewer_pid is not None:
            os.kill(viewer_pid, 15)
        xvfb.terminate()
        xvfb.wait(timeout=10)

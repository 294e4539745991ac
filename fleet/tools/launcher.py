"""Starting, watching and stopping the nodes of a run.

`run_memory` runs every node in this process over the in-memory bus (a thread each);
`run_zenoh` starts every node as its own OS process over Zenoh.
"""

from __future__ import annotations

import ctypes
import json
import logging
import os
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from fleet.core.params import Scenario
from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus
from vessel_agent import node as agent_node
from world_sim import obstacle_node, sim_node

log = logging.getLogger(__name__)

Progress = Callable[[float, float], None]


def run_memory(scenario: Scenario, out_dir: Path | None, progress: Progress | None = None, run_name: str | None = None, viz: str = "none") -> dict:
    """Run every node of a scenario in this process over the in-memory bus; return metrics.

    Each node is a thread with its own bus handle. Process faults are played on the agents'
    control inputs: kill ends the thread, pause withdraws its token and deafens it, restart
    ends it and later starts a fresh agent, as the Zenoh launcher does with signals.
    """
    name = run_name or scenario.run.name
    hub = Hub()
    failures: list[BaseException] = []
    threads: list[threading.Thread] = []
    agents: dict[str, agent_node.Agent] = {}

    def start(target: Callable[[], None], bus: MemoryBus) -> None:
        def body() -> None:
            try:
                target()
            except BaseException as exc:  # a node's crash ends its thread, and is reported
                log.exception("node %s failed", bus.name)
                failures.append(exc)
            finally:
                bus.close()

        th = threading.Thread(target=body, daemon=True, name=bus.name)
        threads.append(th)
        th.start()

    def start_agent(vessel_id: str) -> None:
        bus = MemoryBus(hub, f"vessel-agent:{vessel_id}")
        agents[vessel_id] = agent_node.Agent(bus, scenario, vessel_id, name)
        start(agents[vessel_id].run, bus)

    def on_event(event: messages.Event) -> None:
        if event.kind != "fault" or event.data.get("vessel") not in agents:
            return
        vessel, what = str(event.data["vessel"]), str(event.data["fault"])
        if what == "rejoin":
            start_agent(vessel)
        else:
            agents[vessel].inbox.put(agent_node.Control({"kill": "kill", "restart": "kill"}.get(what, what)))

    viz_thread = None
    if viz != "none":
        from fleet.viewer import viz as viz_node

        viz_thread = viz_node.start_memory(hub, scenario, name, viz, out_dir)  # waits for its token; never raises
    control = MemoryBus(hub, "launcher")
    control.subscribe(messages.Keys(name).events, messages.Event, on_event)
    gen_bus = MemoryBus(hub, obstacle_node.NAME)
    sim_bus = MemoryBus(hub, sim_node.NAME)
    sim = sim_node.Simulator(sim_bus, scenario, name, out_dir, meta={"bus": "memory", "clock": "lockstep"})
    start(lambda: obstacle_node.run(gen_bus, scenario, name), gen_bus)
    for v in scenario.vessels:
        start_agent(v.id)
    try:
        result = sim.run(progress)
    finally:
        sim_bus.close()
        control.close()
    for th in threads:
        th.join(timeout=5.0)
    if viz_thread is not None:
        viz_thread.join(timeout=30.0)  # let it drain and write the recording's footer
    if failures:
        raise RuntimeError(f"a node failed: {failures[0]!r}")
    # One OS process ran every node: metrics list it once.
    result["nodes"] = [{"name": "fleet (memory bus)", "pid": os.getpid(), "host": socket.gethostname()}]
    if out_dir is not None:
        (out_dir / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


# --- one OS process per node, over Zenoh -------------------------------------------------

STOP_GRACE = 3.0  # s between SIGTERM and SIGKILL when stopping a child


def _die_with_parent() -> None:
    """In the child, before exec: ask the kernel for SIGTERM when the launcher dies."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


@dataclass
class Child:
    """A node process of the run."""

    name: str
    argv: list[str]
    proc: subprocess.Popen | None = None
    critical: bool = False  # the run cannot go on without it
    optional: bool = False  # a viewer: its exit never fails the run
    log: list[str] = field(default_factory=list)

    def start(self, env: dict[str, str], log_dir: Path) -> None:
        log_dir.mkdir(parents=True, exist_ok=True)
        stream = open(log_dir / f"{self.name.replace(':', '-')}.log", "wb")
        self.proc = subprocess.Popen(
            self.argv, stdout=stream, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
            start_new_session=True, preexec_fn=_die_with_parent,
        )
        stream.close()

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGCONT)  # a paused node must be able to hear SIGTERM
                os.killpg(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass


def node_argv(module: str, *args: str) -> list[str]:
    """A fresh interpreter running a node's entry point (never a fork of this process)."""
    return [sys.executable, "-m", module, *args]


def stop_all(children: list[Child], grace: float = STOP_GRACE) -> None:
    """SIGTERM every child's process group, then SIGKILL what is left after `grace`."""
    for ch in children:
        ch.stop()
    deadline = time.monotonic() + grace
    for ch in children:
        if ch.proc is None:
            continue
        try:
            ch.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(ch.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        ch.proc.wait()


def plan_children(
    scenario_path: Path, run_name: str, out_dir: Path, port: int, realtime: float | None, meta: dict, topology: str = "peer"
) -> tuple[list[Child], list[str]]:
    """The processes of a run on this machine, and the bus options of the other nodes.

    peer: the simulator listens and every other node connects to it as a peer (they then
    link to one another directly); router: a `fleet router` listens and every node is its
    client, so a publication leaves each process once and the router fans it out.
    """
    endpoint = f"tcp/127.0.0.1:{port}"
    sim_args = ["--scenario", str(scenario_path), "--out", str(out_dir), "--run", run_name, "--meta", json.dumps(meta)]
    children: list[Child] = []
    if topology == "router":
        children.append(Child("router", node_argv("fleet.tools.cli", "router", "--listen", endpoint), critical=True))
        bus_args = ["--connect", endpoint, "--mode", "client"]
        sim_args += bus_args
    else:
        bus_args = ["--connect", endpoint]
        sim_args += ["--listen", endpoint]
    if realtime:
        sim_args += ["--realtime", str(realtime)]
    common = ["--run", run_name, *bus_args]
    children.insert(0, Child(sim_node.NAME, node_argv("world_sim.main", *sim_args), critical=True))
    children.append(Child(obstacle_node.NAME, node_argv("world_sim.obstacle_main", *common), critical=True))
    return children, common


def run_zenoh(
    scenario: Scenario,
    out_dir: Path,
    progress: Progress | None = None,
    realtime: float | None = None,
    viz: str = "none",
    run_name: str | None = None,
    startup_timeout: float = 60.0,
    extra_children: list[Child] | None = None,
    topology: str = "peer",
) -> dict:
    """Run every node as its own OS process over Zenoh on this machine; return metrics.

    Waits for the nodes on their liveliness tokens; stops every child on completion, on
    Ctrl-C, and when the simulator, the obstacle generator or any node crashes (a non-zero
    exit of its own; an agent killed by a signal is a fault the run survives).
    """
    from fleet.wire import zenoh_bus

    name = run_name or f"{scenario.run.name}-{os.getpid()}"
    out_dir.mkdir(parents=True, exist_ok=True)
    # The simulator reads the scenario as run (overrides applied) from the run directory.
    scenario_file = out_dir / "scenario.toml"
    scenario_file.write_text(scenario.text)
    port = zenoh_bus.free_port()
    meta = {"bus": "zenoh", "clock": "realtime" if realtime else "lockstep"}
    children, common = plan_children(scenario_file, name, out_dir, port, realtime, meta, topology)
    for v in scenario.vessels:
        args = ["--id", v.id, *common] + (["--realtime"] if realtime else [])
        children.append(Child(f"vessel-agent:{v.id}", node_argv("vessel_agent.main", *args)))
    children += extra_children or []
    viz_child = None
    if viz != "none":
        from fleet.viewer import viz as viz_node

        viz_bus = [a if a != "--mode" else "--session-mode" for a in common]  # the viz's --mode is its viewer
        viz_args = ["--mode", viz, "--out", str(out_dir), *viz_bus]
        if viz == "web":
            grpc_port, web_port = viz_node.free_port(), viz_node.free_port()
            viz_args += ["--viewer-port", str(grpc_port), "--web-port", str(web_port)]
            print(f"fleet: web viewer at {viz_node.web_url(web_port, grpc_port)}", file=sys.stderr)
        viz_child = Child(viz_node.NAME, node_argv("fleet.viewer.viz", *viz_args), optional=True)
        children.append(viz_child)
    env = dict(os.environ)
    env["FLEET_RUN_KEY"] = secrets.token_hex(32)  # this run's key: its nodes sign and check every message
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parent.parent), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    started = time.monotonic()
    for ch in children:
        ch.start(env, out_dir / "logs")
    keys = messages.Keys(name)
    ticks: list[float] = []
    faults: list[messages.Event] = []
    alive: set[str] = set()
    agent_args = {v.id: ["--id", v.id, *common] + (["--realtime"] if realtime else []) for v in scenario.vessels}
    try:
        with zenoh_bus.ZenohBus("fleet", zenoh_bus.config(connect=[f"tcp/127.0.0.1:{port}"]), key=env["FLEET_RUN_KEY"].encode()) as bus:
            bus.subscribe(keys.clock, messages.Tick, lambda m: ticks.append(m.t))
            bus.subscribe(keys.events, messages.Event, lambda m: faults.append(m) if m.kind == "fault" else None)
            bus.watch(keys.alive_all, lambda key, up: (alive.add if up else alive.discard)(key))
            sim = children[0]
            wanted = {keys.alive("world-sim", sim_node.NAME), keys.alive("obstacle-gen", obstacle_node.NAME)}
            wanted |= {keys.alive("agent", v.id) for v in scenario.vessels}
            viz_key = keys.alive("viz", "viz")
            if viz_child is not None:
                wanted.add(viz_key)
            while not wanted <= alive:
                if viz_child is not None and viz_child.proc is not None and viz_child.proc.poll() is not None:
                    wanted.discard(viz_key)  # a viewer that could not start never holds up the run
                _check_children(children, during_startup=True)
                if time.monotonic() - started > startup_timeout:
                    missing = sorted(messages.Keys.token_of(k)[1] for k in wanted - alive)
                    raise RuntimeError(f"nodes did not come up within {startup_timeout:.0f} s: {', '.join(missing)}")
                time.sleep(0.02)
            while sim.proc is not None and sim.proc.poll() is None:
                while faults:
                    _play_fault(faults.pop(0), children, agent_args, env, out_dir / "logs")
                _check_children(children, during_startup=False)
                if progress is not None and ticks:
                    progress(ticks[-1], scenario.run.duration)
                time.sleep(0.05)
            if sim.proc is not None and sim.proc.returncode != 0:
                raise RuntimeError(f"world-sim exited with status {sim.proc.returncode}; see {out_dir / 'logs'}")
            if viz_child is not None and viz_child.proc is not None:
                try:
                    viz_child.proc.wait(timeout=30)  # it drains the last ticks and writes the footer
                except subprocess.TimeoutExpired:
                    pass
            # The run is over: the other nodes leave on their own once they hear it.
            deadline = time.monotonic() + STOP_GRACE
            for ch in children:
                if ch.proc is not None:
                    try:
                        ch.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                    except subprocess.TimeoutExpired:
                        pass
    finally:
        stop_all(children)
    metrics_file = out_dir / "metrics.json"
    if not metrics_file.exists():
        raise RuntimeError(f"world-sim wrote no metrics; see {out_dir / 'logs'}")
    result = json.loads(metrics_file.read_text())
    # Every process that took part, as the launcher started it; the host as the node said.
    reported = {n["pid"]: n for n in result.get("nodes", [])}
    host = socket.gethostname()
    result["nodes"] = [
        {
            "name": ch.name,
            "pid": ch.proc.pid if ch.proc else None,
            "host": reported.get(ch.proc.pid if ch.proc else None, {}).get("host", host),
            "exit": ch.proc.returncode if ch.proc else None,
        }
        for ch in children
    ]
    result["wall_time_total"] = round(time.monotonic() - started, 3)
    metrics_file.write_text(json.dumps(result, indent=2) + "\n")
    if progress is not None:
        progress(result["sim_time"], scenario.run.duration)
    return result


def _play_fault(event: messages.Event, children: list[Child], agent_args: dict[str, list[str]], env: dict[str, str], log_dir: Path) -> None:
    """Carry out a process fault the simulator announced: signals, or a fresh agent."""
    vessel, what = str(event.data.get("vessel")), str(event.data.get("fault"))
    name = f"vessel-agent:{vessel}"
    if what == "rejoin" and vessel in agent_args:
        generation = sum(ch.name.startswith(name) for ch in children)
        child = Child(f"{name}#{generation}", node_argv("vessel_agent.main", *agent_args[vessel]))
        child.start(env, log_dir)
        children.append(child)
        return
    signum = {"kill": signal.SIGKILL, "restart": signal.SIGKILL, "pause": signal.SIGSTOP, "resume": signal.SIGCONT}.get(what)
    running = [ch for ch in children if ch.name.split("#")[0] == name and ch.proc is not None and ch.proc.poll() is None]
    if signum is None or not running:
        return
    try:
        os.killpg(running[-1].proc.pid, signum)  # type: ignore[union-attr]
    except ProcessLookupError:
        pass


def _check_children(children: list[Child], during_startup: bool) -> None:
    """Raise if a child crashed: any exit of a critical node, a non-zero exit of an agent."""
    for ch in children:
        if ch.proc is None or ch.optional:
            continue
        code = ch.proc.poll()
        if code is None:
            continue
        if ch.critical and code != 0:
            raise RuntimeError(f"{ch.name} exited with status {code}")
        if code > 0 or (during_startup and code != 0):
            raise RuntimeError(f"{ch.name} crashed (exit status {code})")

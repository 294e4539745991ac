"""Starting, watching and stopping the nodes of a run.

`run_memory` runs every node in this process over the in-memory bus (a thread each);
`run_zenoh` starts every node as its own OS process over Zenoh and hands them to a
`fleet.tools.supervisor.Supervisor`, which watches them until the simulator ends.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import socket
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from fleet.core.params import Scenario
from fleet.tools import security as secure_run
from fleet.tools import topology as topologies
from fleet.tools.fault_plan import FaultPlan
from fleet.tools.supervisor import Child, Supervisor, node_argv
from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus
from vessel_agent import node as agent_node
from world_sim import obstacle_node, rundir, sim_node

if TYPE_CHECKING:
    from fleet.wire import messages

log = logging.getLogger(__name__)

Progress = Callable[[float, float], None]


def run_memory(
    scenario: Scenario, out_dir: Path | None, progress: Progress | None = None, run_name: str | None = None, viz: str = "none", hub: Hub | None = None
) -> dict:
    """Run every node of a scenario in this process over the in-memory bus; return metrics.

    Each node is a thread with its own bus handle. Process faults are played on the agents'
    control inputs: kill ends the thread, pause withdraws its token and deafens it, restart
    ends it and later starts a fresh agent, as the Zenoh launcher does with signals.
    hub: the medium to run on (a test's own node may sit on it, as another peer would).
    A node that fails leaves metrics.json `completed: false` with the reason, then raises.
    """
    name = run_name or scenario.run.name
    hub = hub or Hub()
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
        planned = plan.admit(event.sender, event.t, event.data) if event.kind == "fault" else None
        if planned is None or planned[0] not in agents:
            return
        vessel, what = planned
        if what == "rejoin":
            start_agent(vessel)
        else:
            agents[vessel].inbox.put(agent_node.Control({"kill": "kill", "restart": "kill"}.get(what, what)))

    viz_thread = None
    if viz != "none":
        from fleet.viewer import node as viz_node

        viz_thread = viz_node.start_memory(hub, scenario, name, viz, out_dir)  # waits for its token; never raises
    plan = FaultPlan(scenario.faults, scenario.run.control_interval)
    control = MemoryBus(hub, "launcher")
    control.subscribe(messages.Keys(name).clock, messages.Tick, lambda m: plan.hear_tick(m.sender, m.t))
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
    return close_memory_run(result, out_dir, plan, failures)


def close_memory_run(result: dict, out_dir: Path | None, plan: FaultPlan, failures: list[BaseException]) -> dict:
    """metrics.json of a memory run: one OS process ran every node, so it is listed once."""
    result["nodes"] = [{"name": "fleet (memory bus)", "pid": os.getpid(), "host": socket.gethostname(), "identity": None}]
    result["security"] = {"mode": "none"}  # one process: nothing crosses a network
    result["rejected"] = rundir.rejections(result.get("rejected", {}), {"launcher": plan.rejected})
    if failures:
        result["completed"], result["reason"] = False, f"a node failed: {failures[0]!r}"
    if out_dir is not None:
        rundir.write_json(out_dir / "metrics.json", result)
    if failures:
        raise RuntimeError(result["reason"])
    return result


# --- one OS process per node, over Zenoh -------------------------------------------------


def startup_budget(vessels: int) -> float:
    """s a run of this many vessels waits for its nodes to come up: 60, and 2 more per vessel
    beyond 10 (every agent imports numpy, numba and Zenoh and runs its warm-up decisions:
    about 1 s of CPU each on a warm cache, which 30 agents share two cores for)."""
    return 60.0 + 2.0 * max(0, vessels - 10)


def warm_kernels(scenario: Scenario) -> None:
    """On a cold numba cache, compile the decision's kernels once, here, before the agents
    start (`fleet.core.kernels.cache_is_warm`); they then load them from the cache."""
    from fleet.core import kernels

    if kernels.cache_is_warm():
        return
    from vessel_agent import pilot

    started, v = time.monotonic(), scenario.vessels[0]
    agent_node.warm_up(pilot.Pilot.from_scenario(scenario, v.id), scenario, v.id)
    log.info("compiled the decision kernels once (cold numba cache) in %.1f s", time.monotonic() - started)


def plan_children(
    scenario_path: Path, run_name: str, out_dir: Path, port: int, realtime: float | None, meta: dict, topology: str = "peer",
    certs: Path | None = None, vessels: Sequence[str] = (), startup_timeout: float = 60.0,
) -> tuple[list[Child], dict[str, list[str]]]:
    """The processes of a run on this machine, and every node's ``--run`` and bus options by node name.

    peer: the simulator listens and every other node connects to it as a peer (they then
    link to one another directly); router: a `fleet router` listens and every node is its
    client, so a publication leaves each process once and the router fans it out;
    routers:N: N routers in a mesh, each node the client of one (`fleet.tools.topology`).
    `port` is the simulator's or the (first) router's. Node names: world-sim, obstacle-gen,
    viz, vessel-agent:ID for each of `vessels`.
    certs: a secure run (router topology only): the router listens on TLS with the run's
    ACL, and every node connects to it with its own certificate from this directory.
    """
    topo = topologies.parse(topology)
    endpoint = f"tls/localhost:{port}" if certs is not None else f"tcp/127.0.0.1:{port}"
    sim_args = ["--scenario", str(scenario_path), "--out", str(out_dir), "--run", run_name, "--meta", json.dumps(meta)]
    sim_args += ["--startup-timeout", f"{startup_timeout:g}"]
    nodes = [*topologies.CORE_NODES, *(f"vessel-agent:{v}" for v in vessels)]
    children: list[Child] = []
    if topo.routers:
        from fleet.wire.zenoh_bus import free_port

        endpoints = [endpoint] + [f"tcp/127.0.0.1:{free_port()}" for _ in range(topo.routers - 1)]
        for i, (name, listen, links) in enumerate(zip(topologies.router_names(topo.routers), endpoints, topologies.mesh(endpoints))):
            argv = node_argv("fleet.tools.cli", "router", "--listen", listen, *(a for e in links for a in ("--connect", e)))
            if certs is not None:
                argv += ["--secure", "--certs", str(certs), "--scenario", str(scenario_path), "--run", run_name]
            # the simulator's router is critical; another killed takes only its clients with it (an agent's loss)
            children.append(Child(name, argv, critical=i == 0))
        which = topologies.assign(list(vessels), topo.routers)
        secure_args = ["--certs", str(certs)] if certs is not None else []
        bus = {node: ["--connect", endpoints[which[node]], "--mode", "client", *secure_args] for node in nodes}
        sim_args += bus[sim_node.NAME]
    else:
        bus = {node: ["--connect", endpoint] for node in nodes}
        sim_args += ["--listen", endpoint]
    if realtime:
        sim_args += ["--realtime", str(realtime)]
    args = {node: ["--run", run_name, *b] for node, b in bus.items()}
    children.insert(0, Child(sim_node.NAME, node_argv("world_sim.main", *sim_args), critical=True))
    children.append(Child(obstacle_node.NAME, node_argv("world_sim.obstacle_main", *args[obstacle_node.NAME]), critical=True))
    return children, args


def run_zenoh(
    scenario: Scenario,
    out_dir: Path,
    progress: Progress | None = None,
    realtime: float | None = None,
    viz: str = "none",
    run_name: str | None = None,
    startup_timeout: float | None = None,
    extra_children: list[Child] | None = None,
    topology: str = "peer",
    certs: Path | None = None,
) -> dict:
    """Run every node as its own OS process over Zenoh on this machine; return metrics.

    certs: a `fleet certs` directory: a secure run (`fleet.tools.security.plan`), every
    node a TLS client of the router, which enforces the ACL; None: plain TCP.

    startup_timeout: s to wait for every node's token (None: `startup_budget`). On a cold
    numba cache the kernels are compiled here once first (`warm_kernels`).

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
    security, sup_conf = secure_run.plan(scenario, certs, port)
    if certs is not None:
        topology = "router"
    meta = {"bus": "zenoh", "clock": "realtime" if realtime else "lockstep", "topology": topology}
    vessels = [v.id for v in scenario.vessels]
    startup_timeout = startup_budget(len(vessels)) if startup_timeout is None else startup_timeout
    warm_kernels(scenario)
    children, node_args = plan_children(scenario_file, name, out_dir, port, realtime, meta, topology, certs, vessels, startup_timeout)
    agent_args = {v: ["--id", v, *node_args[f"vessel-agent:{v}"]] + (["--realtime"] if realtime else []) for v in vessels}
    children += [Child(f"vessel-agent:{v.id}", node_argv("vessel_agent.main", *agent_args[v.id])) for v in scenario.vessels]
    children += extra_children or []
    viz_child = viewer_child(viz, out_dir, node_args["viz"])
    children += [viz_child] if viz_child is not None else []
    env = dict(os.environ)
    env["FLEET_RUN_KEY"] = secrets.token_hex(32)  # this run's key: its nodes sign and check every message
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parent.parent), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    keys = messages.Keys(name)
    holders = liveliness_holders(keys, children, [v.id for v in scenario.vessels], viz_child)
    plan = FaultPlan(scenario.faults, scenario.run.control_interval)
    try:
        with Supervisor(children, env, out_dir / "logs", agent_args, plan) as sup:
            sup.run(sup_conf or zenoh_bus.config(connect=[f"tcp/127.0.0.1:{port}"]), keys, holders, startup_timeout, progress, scenario.run.duration)
    except BaseException as exc:  # every child has stopped: close what the run left on disk
        rundir.close_partial(out_dir, scenario, rundir.reason_of(exc), meta)
        collect_metrics(out_dir, children, time.monotonic(), plan)
        raise
    result = collect_metrics(out_dir, children, sup.started, plan)
    result = secure_run.record(out_dir, result, security)
    if progress is not None:
        progress(result["sim_time"], scenario.run.duration)
    return result


def viewer_child(viz: str, out_dir: Path, common: list[str]) -> Child | None:
    """The viewer's process for `--viewer` (none: no viewer); a web viewer's address is printed."""
    if viz == "none":
        return None
    from fleet.viewer import node as viz_node
    from fleet.viewer import sinks as viz_sinks

    viz_args = ["--viewer", viz, "--out", str(out_dir), *common]
    if viz == "web":
        grpc_port, web_port = viz_sinks.free_port(), viz_sinks.free_port()
        viz_args += ["--viewer-port", str(grpc_port), "--web-port", str(web_port)]
        print(f"fleet: web viewer at {viz_sinks.web_url(web_port, grpc_port)}", file=sys.stderr)
    return Child(viz_node.NAME, node_argv("fleet.viewer", *viz_args), optional=True)


def liveliness_holders(keys: messages.Keys, children: list[Child], vessels: list[str], viz_child: Child | None) -> dict[str, Child]:
    """The liveliness key every node declares once it is up, to the child that is that node."""
    by_name = {ch.name: ch for ch in children}
    holders = {keys.alive("world-sim", sim_node.NAME): by_name[sim_node.NAME], keys.alive("obstacle-gen", obstacle_node.NAME): by_name[obstacle_node.NAME]}
    holders |= {keys.alive("agent", v): by_name[f"vessel-agent:{v}"] for v in vessels}
    if viz_child is not None:
        holders[keys.alive("viz", "viz")] = viz_child
    return holders


def collect_metrics(out_dir: Path, children: list[Child], started: float, plan: FaultPlan) -> dict:
    """The simulator's metrics.json, completed with every process that took part; rewritten."""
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
    result["rejected"] = rundir.rejections(result.get("rejected", {}), {"launcher": plan.rejected})
    rundir.write_json(metrics_file, result)
    return result

"""`fleet compose SCENARIO [-o FILE] [--viewer]`: a compose file that runs one scenario as one
container per node (docs/deploy.md).

One service per vessel of the scenario (`vessel-agent --id ID`), the Zenoh router, the
simulator, the obstacle generator and, with `--viewer`, the Rerun web viewer under the
profile `viz`. Every node is a client of the router (a star). The shipped
docker-compose.yml is this module's output for scenarios/paper-test-1.toml with `--viewer`;
tests/unit/test_compose_file.py checks that they agree.

The file works with Compose v2 (`docker compose`) and v1.29 (`docker-compose`, Debian
bookworm's): no `version:` key (v2 warns it is obsolete; v1 >= 1.27 reads the Compose
Specification without it), and nothing v1-only.

Paths in the file are relative to the file itself (compose resolves them from the file's
directory): the scenario's directory is mounted read-only at /scenarios, and runs appear in
runs/compose/<run>/ next to the file.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from fleet.core.params import Scenario
from fleet.tools import topology as topologies

# The viewer node's command in the viz image (the viewer package's entry point).
VIEWER_COMMAND = "python -m fleet.viewer --viewer web"
ROOT = Path(__file__).resolve().parents[2]
RESERVED = ("router", "world-sim", "obstacle-gen", "viz")


def service_name(vessel_id: str) -> str:
    """A compose service (and host) name for a vessel: lower case, [a-z0-9-]; a vessel named
    like one of the other services (router-N too) gets a `vessel-` prefix."""
    name = re.sub(r"[^a-z0-9-]+", "-", vessel_id.lower()).strip("-") or "vessel"
    return f"vessel-{name}" if name in RESERVED or re.fullmatch(r"router-\d+", name) else name


def _rel(path: Path, start: Path) -> str:
    rel = os.path.relpath(path.resolve(), start.resolve())
    rel = rel.replace(os.sep, "/")
    if rel == ".." or rel.startswith("../"):  # outside the file's directory: say where
        return path.resolve().as_posix()
    return rel if rel.startswith(".") else f"./{rel}"


def _header(scenario_path: Path, out_dir: Path, sc: Scenario, scen_dir: str, runs_dir: str, context: str, viewer: bool, routers: int) -> str:
    file_name, run = scenario_path.name, sc.run.name
    vessels = ", ".join(v.id for v in sc.vessels)
    out: list[str] = []
    w = out.append
    w(f"""# {run} ({file_name}) as one container per node, on a private network (docs/deploy.md).
# Written by `fleet compose {_rel(scenario_path, out_dir).removeprefix('./')}{' --viewer' if viewer else ''}{f' --routers {routers}' if routers > 1 else ''}`: regenerate it rather than edit it.
#
#   make images                       # fleet-node:local etc., with no registry (scripts/make-images)
#   docker compose up                 # or `docker-compose up` (Compose v1)
#   docker compose down
#
# The run directory appears in {runs_dir}/<run>/ (metrics.json, timeseries.csv, ...).
# Every node exits by itself when the run is over, so a plain `up` returns when it is done.
# Do NOT add --abort-on-container-exit or --exit-code-from: a node that a fault kills
# exits before the run is over, and the abort would stop the simulator before it writes
# metrics.json. scripts/compose-check waits on world-sim instead.
#
{_topology_comment(sc, routers)}# Multicast scouting is off in the code (fleet/wire/zenoh_bus.py), so nothing leaves the network.
#
# Variables (environment or an .env file next to this one):
#   {"FLEET_RUN=" + run:<34} run name: every key under fleet/<run>/, and the run dir
#   {"FLEET_SCENARIO=" + file_name:<34} a file in {scen_dir} (mounted read-only); its vessels
#                                      must be this file's: {vessels}
#   FLEET_SIM_ARGS / FLEET_AGENT_ARGS  extra arguments, e.g. "--realtime 4" / "--realtime"
#   FLEET_NETEM_LOSS / _DELAY / _JITTER / _METHOD   network faults on EVERY node container
#                                      (scripts/container-entrypoint); for one container
#                                      only, set them in a docker-compose.override.yml
#   FLEET_NODE_IMAGE / FLEET_VIZ_IMAGE image names (default fleet-node:local, fleet-viz:local)
#   FLEET_BASE=python:3.11-slim        base of `up --build` (with a registry; no wheelhouse needed)
""")
    if viewer:
        w("""#   FLEET_VIZ_WEB_PORT=9090, FLEET_VIZ_GRPC_PORT=9876   host ports of the viewer (profile viz)
#
# Profile `viz` adds the Rerun web viewer (needs fleet-viz:local: VIEWER=1 make images). A
# lockstep run is over in seconds, so watch a realtime one:
#   FLEET_SIM_ARGS="--realtime 1" FLEET_AGENT_ARGS=--realtime docker compose --profile viz up
# then open http://localhost:9090 (from another machine: docs/deploy.md). The viewer keeps
# serving FLEET_VIZ_LINGER=120 s after the run.
""")
    return "".join(out)


def _nodes(scenario_path: Path, out_dir: Path, sc: Scenario, scen_dir: str, runs_dir: str, context: str, viewer: bool, routers: int) -> str:
    file_name, run = scenario_path.name, sc.run.name
    out: list[str] = []
    w = out.append
    w(f"""
x-node: &node
  image: ${{FLEET_NODE_IMAGE:-fleet-node:local}}
  init: true                   # a real PID 1: SIGTERM reaches the node, zombies are reaped
  cap_add: [NET_ADMIN]         # only for FLEET_NETEM_* (tc / iptables in the entrypoint)
  networks: [fleet]
  restart: "no"
  stop_grace_period: 10s
  environment: &node-env
    FLEET_NETEM_LOSS: ${{FLEET_NETEM_LOSS:-}}
    FLEET_NETEM_DELAY: ${{FLEET_NETEM_DELAY:-}}
    FLEET_NETEM_JITTER: ${{FLEET_NETEM_JITTER:-}}
    FLEET_NETEM_METHOD: ${{FLEET_NETEM_METHOD:-auto}}

services:
{_routers(run, routers)}
  world-sim:
    <<: *node
    build:
      context: {context}
      target: node
      args:
        BASE: ${{FLEET_BASE:-python:3.11-slim}}
    hostname: world-sim
    depends_on: [{", ".join(topologies.router_names(routers))}]
    command: >-
      world-sim --scenario /scenarios/${{FLEET_SCENARIO:-{file_name}}}
      --run ${{FLEET_RUN:-{run}}} --out /runs/${{FLEET_RUN:-{run}}}
      --mode client --connect tcp/{topologies.router_names(routers)[0]}:7447 ${{FLEET_SIM_ARGS:-}}
    volumes:
      - {scen_dir}:/scenarios:ro
      - {runs_dir}:/runs

  obstacle-gen:
    <<: *node
    hostname: obstacle-gen
    depends_on: [world-sim]
    command: obstacle-gen --run ${{FLEET_RUN:-{run}}} --mode client --connect tcp/{topologies.router_names(routers)[0]}:7447
""")
    return "".join(out)


def _viewer(scenario_path: Path, out_dir: Path, sc: Scenario, scen_dir: str, runs_dir: str, context: str, viewer: bool, routers: int) -> str:
    run = sc.run.name
    out: list[str] = []
    w = out.append
    w(f"""
  viz:
    <<: *node
    image: ${{FLEET_VIZ_IMAGE:-fleet-viz:local}}
    build:
      context: {context}
      target: viz
      args:
        BASE: ${{FLEET_BASE:-python:3.11-slim}}
    profiles: [viz]
    hostname: viz
    depends_on: [world-sim]
    command: >-
      {VIEWER_COMMAND} --run ${{FLEET_RUN:-{run}}}
      --mode client --connect tcp/{topologies.router_names(routers)[0]}:7447 --web-port 9090 --viewer-port 9876
      --linger ${{FLEET_VIZ_LINGER:-120}} ${{FLEET_VIZ_ARGS:-}}
    networks: [fleet, viz-public]
    ports:
      - "${{FLEET_VIZ_WEB_PORT:-9090}}:9090"     # the Rerun web viewer (HTTP)
      - "${{FLEET_VIZ_GRPC_PORT:-9876}}:9876"    # the gRPC stream the viewer in the browser reads
""")
    return "".join(out)


def _routers(run: str, n: int) -> str:
    """The router services: one, or n in a mesh (router i connects to routers 1 .. i-1)."""
    names = topologies.router_names(n)
    out = []
    for name, links in zip(names, topologies.mesh([f"tcp/{h}:7447" for h in names])):
        connect = "".join(f" --connect {e}" for e in links)
        out.append(f"""  {name}:
    <<: *node
    hostname: {name}
    command: fleet router --listen tcp/0.0.0.0:7447{connect} --until-done ${{FLEET_RUN:-{run}}}
""")
    return "\n".join(out)


def _topology_comment(sc: Scenario, n: int) -> str:
    if n == 1:
        return """# Topology: a `fleet router` service listens on 7447 and every node is its Zenoh client
# (`--mode client --connect tcp/router:7447`): a star, one link per container. Cutting one
# container off (docker network disconnect) then takes down that container's link only.
"""
    router_of = topologies.assign([v.id for v in sc.vessels], n)
    names = topologies.router_names(n)
    lines = [f"#   {name}: {', '.join(['world-sim', 'obstacle-gen'] * (i == 0) + [v.id for v in sc.vessels if router_of['vessel-agent:' + v.id] == i])}" for i, name in enumerate(names)]
    return f"""# Topology: {n} `fleet router` services in a full mesh (router i connects to routers 1 .. i-1;
# routers route for each other's clients), every node the Zenoh client of one of them
# (fleet/tools/topology.py: the simulator, the obstacle generator and the viewer on router-1,
# vessel k on router (k mod {n}) + 1):
""" + "\n".join(lines) + """
# Cutting a router off (docker network disconnect) cuts off the nodes that are its clients;
# the others go on through the remaining routers (tests/integration/test_compose_routers.py).
"""


CERTS_VOLUME = "${FLEET_CERTS:-./certs}:/certs:ro"


def secure_variant(text: str, scenario_file: str, run: str, scen_dir: str, runs_dir: str, user: tuple[int, int] = (0, 0)) -> str:
    """The same services as mutual-TLS clients of a router with the scenario's ACL (docs/security.md).

    The certificates (`fleet certs ./certs --scenario ...`) are a read-only volume at /certs
    in every container (FLEET_CERTS names another directory); the router's certificate
    names the host ``router`` (its identity), which is the service's hostname. Every node
    runs as `user` (uid, gid; FLEET_UID / FLEET_GID override it): the owner of the private
    keys, which `fleet certs` writes 0600, so that they stay unreadable to anyone else and
    a node still reads its own (docs/deploy.md, "A secure compose run").
    """
    router = (
        "command: >-\n      fleet router --secure --certs /certs --listen tls/0.0.0.0:7447\n"
        f"      --scenario /scenarios/${{FLEET_SCENARIO:-{scenario_file}}} --run ${{FLEET_RUN:-{run}}} --until-done ${{FLEET_RUN:-{run}}}\n"
        f"    volumes:\n      - {scen_dir}:/scenarios:ro\n      - {CERTS_VOLUME}"
    )
    text = text.replace(f"command: fleet router --listen tcp/0.0.0.0:7447 --until-done ${{FLEET_RUN:-{run}}}", router)
    text = text.replace("--mode client --connect tcp/router:7447", "--mode client --connect tls/router:7447 --certs /certs")
    text = text.replace(
        "  environment: &node-env\n",
        f"  volumes: [\"{CERTS_VOLUME}\"]   # a service with volumes of its own lists it again\n"
        f"  user: \"${{FLEET_UID:-{user[0]}}}:${{FLEET_GID:-{user[1]}}}\"   # the keys' owner: they are 0600 (docs/deploy.md)\n"
        "  environment: &node-env\n",
        1,
    )
    text = text.replace(f"      - {runs_dir}:/runs\n", f"      - {runs_dir}:/runs\n      - {CERTS_VOLUME}\n", 1)
    return text.replace("# Topology: a `fleet router` service", "# SECURE (fleet compose --secure): every link mutual TLS, the router enforces an ACL; first\n#   fleet certs ./certs --scenario SCENARIO   (docs/security.md)\n# Topology: a `fleet router` service", 1)


def render(
    scenario_path: str | Path, sc: Scenario, out_dir: str | Path = ".", viewer: bool = False, secure: bool = False, user: tuple[int, int] = (0, 0),
    routers: int = 1,
) -> str:
    """The compose file's text. scenario_path: the scenario file; out_dir: where the compose
    file will be (the paths in it are relative to that directory); secure: `secure_variant`,
    its nodes running as `user` (uid, gid) by default; routers: N > 1 router services
    `router-1` .. `router-N` in a mesh, each node the client of one (`fleet.tools.topology`)."""
    if not 1 <= routers <= topologies.MAX_ROUTERS:
        raise ValueError(f"--routers {routers}: expected 1 to {topologies.MAX_ROUTERS}")
    if secure and routers > 1:
        raise ValueError(f"--routers {routers}: a --secure file has one router (it holds the ACL; docs/security.md)")
    scenario_path = Path(scenario_path)
    out_dir = Path(out_dir)
    scen_dir = _rel(scenario_path.parent, out_dir)
    runs_dir = _rel(out_dir / "runs" / "compose", out_dir)
    run = sc.run.name
    services = [service_name(v.id) for v in sc.vessels]
    if len(set(services)) != len(services):
        raise ValueError(f"vessel ids {[v.id for v in sc.vessels]} give clashing service names {services}")
    # The build context is this source tree (its Dockerfile) when there is one.
    context = _rel(ROOT, out_dir) if (ROOT / "Dockerfile").is_file() else "."

    args = (scenario_path, out_dir, sc, scen_dir, runs_dir, context, viewer, routers)
    out = [_header(*args), _nodes(*args)]
    w = out.append
    router_of = topologies.assign([v.id for v in sc.vessels], routers)
    for v, name in zip(sc.vessels, services):
        w(f"""
  {name}:
    <<: *node
    hostname: {name}
    depends_on: [world-sim]
    command: >-
      vessel-agent --id {v.id} --run ${{FLEET_RUN:-{run}}}
      --mode client --connect tcp/{topologies.router_names(routers)[router_of["vessel-agent:" + v.id]]}:7447 ${{FLEET_AGENT_ARGS:-}}
""")
    if viewer:
        w(_viewer(*args))
    w("""
networks:
  fleet:
    internal: true             # private: no route out, nothing published
""")
    if viewer:
        w("  viz-public: {}               # only the viz service, for its published ports\n")
    text = "".join(out)
    return secure_variant(text, scenario_path.name, run, scen_dir, runs_dir, user) if secure else text

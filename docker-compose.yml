# paper-test-1 (paper-test-1.toml) as one container per node, on a private network (docs/deploy.md).
# Written by `fleet compose scenarios/paper-test-1.toml --viewer`: regenerate it rather than edit it.
#
#   make images                       # fleet-node:local etc., with no registry (scripts/make-images)
#   docker compose up                 # or `docker-compose up` (Compose v1)
#   docker compose down
#
# The run directory appears in ./runs/compose/<run>/ (metrics.json, timeseries.csv, ...).
# Every node exits by itself when the run is over, so a plain `up` returns when it is done.
# Do NOT add --abort-on-container-exit or --exit-code-from: a node that a fault kills
# exits before the run is over, and the abort would stop the simulator before it writes
# metrics.json. scripts/compose-check waits on world-sim instead.
#
# Topology: a `fleet router` service listens on 7447 and every node is its Zenoh client
# (`--mode client --connect tcp/router:7447`): a star, one link per container. Cutting one
# container off (docker network disconnect) then takes down that container's link only.
# Multicast scouting is off in the code (fleet/wire/zenoh_bus.py), so nothing leaves the network.
#
# Variables (environment or an .env file next to this one):
#   FLEET_RUN=paper-test-1             run name: every key under fleet/<run>/, and the run dir
#   FLEET_SCENARIO=paper-test-1.toml   a file in ./scenarios (mounted read-only); its vessels
#                                      must be this file's: leader, follower1, follower2
#   FLEET_SIM_ARGS / FLEET_AGENT_ARGS  extra arguments, e.g. "--realtime 4" / "--realtime"
#   FLEET_NETEM_LOSS / _DELAY / _JITTER / _METHOD   network faults on EVERY node container
#                                      (scripts/container-entrypoint); for one container
#                                      only, set them in a docker-compose.override.yml
#   FLEET_NODE_IMAGE / FLEET_VIZ_IMAGE image names (default fleet-node:local, fleet-viz:local)
#   FLEET_BASE=python:3.11-slim        base of `up --build` (with a registry; no wheelhouse needed)
#   FLEET_VIZ_WEB_PORT=9090, FLEET_VIZ_GRPC_PORT=9876   host ports of the viewer (profile viz)
#
# Profile `viz` adds the Rerun web viewer (needs fleet-viz:local: VIEWER=1 make images). A
# lockstep run is over in seconds, so watch a realtime one:
#   FLEET_SIM_ARGS="--realtime 1" FLEET_AGENT_ARGS=--realtime docker compose --profile viz up
# then open http://localhost:9090 (from another machine: docs/deploy.md). The viewer keeps
# serving FLEET_VIZ_LINGER=120 s after the run.

x-node: &node
  image: ${FLEET_NODE_IMAGE:-fleet-node:local}
  init: true                   # a real PID 1: SIGTERM reaches the node, zombies are reaped
  cap_add: [NET_ADMIN]         # only for FLEET_NETEM_* (tc / iptables in the entrypoint)
  networks: [fleet]
  restart: "no"
  stop_grace_period: 10s
  environment: &node-env
    FLEET_NETEM_LOSS: ${FLEET_NETEM_LOSS:-}
    FLEET_NETEM_DELAY: ${FLEET_NETEM_DELAY:-}
    FLEET_NETEM_JITTER: ${FLEET_NETEM_JITTER:-}
    FLEET_NETEM_METHOD: ${FLEET_NETEM_METHOD:-auto}

services:
  router:
    <<: *node
    hostname: router
    command: fleet router --listen tcp/0.0.0.0:7447 --until-done ${FLEET_RUN:-paper-test-1}

  world-sim:
    <<: *node
    build:
      context: .
      target: node
      args:
        BASE: ${FLEET_BASE:-python:3.11-slim}
    hostname: world-sim
    depends_on: [router]
    command: >-
      world-sim --scenario /scenarios/${FLEET_SCENARIO:-paper-test-1.toml}
      --run ${FLEET_RUN:-paper-test-1} --out /runs/${FLEET_RUN:-paper-test-1}
      --mode client --connect tcp/router:7447 ${FLEET_SIM_ARGS:-}
    volumes:
      - ./scenarios:/scenarios:ro
      - ./runs/compose:/runs

  obstacle-gen:
    <<: *node
    hostname: obstacle-gen
    depends_on: [world-sim]
    command: obstacle-gen --run ${FLEET_RUN:-paper-test-1} --mode client --connect tcp/router:7447

  leader:
    <<: *node
    hostname: leader
    depends_on: [world-sim]
    command: >-
      vessel-agent --id leader --run ${FLEET_RUN:-paper-test-1}
      --mode client --connect tcp/router:7447 ${FLEET_AGENT_ARGS:-}

  follower1:
    <<: *node
    hostname: follower1
    depends_on: [world-sim]
    command: >-
      vessel-agent --id follower1 --run ${FLEET_RUN:-paper-test-1}
      --mode client --connect tcp/router:7447 ${FLEET_AGENT_ARGS:-}

  follower2:
    <<: *node
    hostname: follower2
    depends_on: [world-sim]
    command: >-
      vessel-agent --id follower2 --run ${FLEET_RUN:-paper-test-1}
      --mode client --connect tcp/router:7447 ${FLEET_AGENT_ARGS:-}

  viz:
    <<: *node
    image: ${FLEET_VIZ_IMAGE:-fleet-viz:local}
    build:
      context: .
      target: viz
      args:
        BASE: ${FLEET_BASE:-python:3.11-slim}
    profiles: [viz]
    hostname: viz
    depends_on: [world-sim]
    command: >-
      python -m fleet.viewer --viewer web --run ${FLEET_RUN:-paper-test-1}
      --mode client --connect tcp/router:7447 --web-port 9090 --viewer-port 9876
      --linger ${FLEET_VIZ_LINGER:-120} ${FLEET_VIZ_ARGS:-}
    networks: [fleet, viz-public]
    ports:
      - "${FLEET_VIZ_WEB_PORT:-9090}:9090"     # the Rerun web viewer (HTTP)
      - "${FLEET_VIZ_GRPC_PORT:-9876}:9876"    # the gRPC stream the viewer in the browser reads

networks:
  fleet:
    internal: true             # private: no route out, nothing published
  viz-public: {}               # only the viz service, for its published ports

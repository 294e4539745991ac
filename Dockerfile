# One image for every node role of a fleet run; the command picks the role:
#   world-sim --scenario FILE --out DIR --run NAME --listen tcp/0.0.0.0:7447
#   obstacle-gen --run NAME --connect tcp/world-sim:7447
#   vessel-agent --id ID --run NAME --connect tcp/world-sim:7447
#   fleet router --listen tcp/0.0.0.0:7447
#
# With ./wheelhouse (made by `make images` / scripts/build-wheelhouse) it builds with NO
# network: every Python package comes from there, and the project is built from this tree
# against the setuptools wheel in there. Without a wheelhouse (a bare clone, with a registry)
# pip installs from the package index instead: `docker compose up --build` works as is. Two bases (docs/deploy.md):
#   docker build --target node -t fleet-node .                                  # python:3.11-slim
#   docker build --target node --build-arg BASE=fleet-base:local -t fleet-node .  # scripts/build-base-image
# Never --pull: with the local base there is no registry to pull from.
#
# Targets: `node` (no rerun: what every simulation node runs) and `viz` (node + rerun-sdk,
# for `python -m fleet.viewer`). Written for the classic builder and BuildKit alike (no
# `# syntax=` line: that would pull a frontend image; no RUN --mount). The legacy builder
# builds every stage up to the target in file order, so `viz` stays last.

ARG BASE=python:3.11-slim

# --- base: the interpreter, network tools for the fault entrypoint, environment ----------
FROM ${BASE} AS base
# NET_TOOLS: auto = install iproute2 + iptables with apt when the base lacks them (needs the
# network; a failure only warns); 1 = must install; 0 = never. fleet-base:local has them.
ARG NET_TOOLS=auto
RUN set -eu; \
    if command -v tc >/dev/null && command -v iptables >/dev/null; then exit 0; fi; \
    if [ "$NET_TOOLS" = 0 ]; then echo "NET_TOOLS=0: no tc/iptables in this image"; exit 0; fi; \
    if DEBIAN_FRONTEND=noninteractive apt-get update -o Acquire::Retries=0 \
       && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends iproute2 iptables; then \
        rm -rf /var/lib/apt/lists/*; \
    elif [ "$NET_TOOLS" = 1 ]; then echo "NET_TOOLS=1 but apt-get could not install iproute2 iptables" >&2; exit 1; \
    else echo "WARNING: no tc/iptables (no network?): FLEET_NETEM_* will fail in this image" >&2; fi
ENV PATH=/opt/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    LANG=C.UTF-8 \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_INDEX=1 \
    NUMBA_CACHE_DIR=/var/cache/fleet/numba

# --- deps: a venv with the node runtime (zenoh, numpy, msgpack, numba, cryptography) -------
# With ./wheelhouse (scripts/build-wheelhouse, `make images`): offline, pinned. Without it (a
# bare clone on a machine with a registry: `docker compose up --build`): from the package
# index. The glob makes the COPY work when wheelhouse/ does not exist (pyproject.toml is
# always there, so the source list is never empty).
FROM base AS deps
ARG NODE_REQS="eclipse-zenoh>=1.10,<1.11 numpy>=1.26 msgpack>=1.0 numba>=0.60 cryptography>=42"
COPY pyproject.toml wheelhous[e] /wheelhouse/
RUN set -eu; python3 -m venv /opt/venv; \
    if [ -f /wheelhouse/requirements-node.txt ]; then \
        /opt/venv/bin/pip install --no-index --find-links /wheelhouse -r /wheelhouse/requirements-node.txt; \
    else \
        echo "no wheelhouse: installing from the package index"; \
        env -u PIP_NO_INDEX /opt/venv/bin/pip install -q $NODE_REQS; \
    fi; \
    /opt/venv/bin/python -c "import zenoh, numpy, msgpack, numba, cryptography; print('deps ok: numba', numba.__version__, 'numpy', numpy.__version__, 'cryptography', cryptography.__version__)"; \
    find /opt/venv/lib/python3*/site-packages/numpy /opt/venv/lib/python3*/site-packages/numba \
         -depth -type d -name tests -exec rm -rf {} +

# --- project: the fleet wheel built from this tree (setuptools from the wheelhouse, or the index)
FROM deps AS project
COPY pyproject.toml README.m[d] /src/
COPY fleet/ /src/fleet/
COPY world_sim/ /src/world_sim/
COPY vessel_agent/ /src/vessel_agent/
RUN if [ -f /wheelhouse/requirements-node.txt ]; then set -- --no-index --find-links /wheelhouse; else set --; unset PIP_NO_INDEX; fi; \
    /opt/venv/bin/pip wheel --no-deps "$@" -w /dist /src >/tmp/wheel.log 2>&1 \
      || { cat /tmp/wheel.log; exit 1; }; \
    ls /dist/fleet-*.whl

# --- node: what every simulation node runs (no rerun) --------------------------------------
FROM base AS node
COPY --from=deps /opt/venv /opt/venv
COPY --from=project /dist/ /dist/
# --no-deps: the project declares rerun-sdk (for the visualiser); the node image leaves it out.
RUN pip install --no-index --no-deps /dist/fleet-*.whl && rm -rf /dist
COPY scenarios/ /opt/fleet/scenarios/
# Compile the numba kernels now, into NUMBA_CACHE_DIR, by running paper Test one on the
# in-memory bus: a node then only loads machine code (numba recompiles once if the CPU it
# runs on differs from the build machine's). World-writable, so `user:` works too.
RUN mkdir -p "$NUMBA_CACHE_DIR" \
 && python -c "import fleet.core.kernels as k; assert k.AVAILABLE, k.REASON" \
 && fleet run /opt/fleet/scenarios/paper-test-1.toml --bus memory --out /tmp/warm >/dev/null 2>&1 \
 && python -c "import json; m = json.load(open('/tmp/warm/metrics.json')); assert m['completed'], m; print('warm run: completed at', m['sim_time'], 's sim')" \
 && rm -rf /tmp/warm \
 && chmod -R a+rwX /var/cache/fleet \
 && ls "$NUMBA_CACHE_DIR" >/dev/null
COPY scripts/container-entrypoint /usr/local/bin/fleet-entrypoint
RUN chmod 0755 /usr/local/bin/fleet-entrypoint
WORKDIR /opt/fleet
EXPOSE 7447
ENTRYPOINT ["/usr/local/bin/fleet-entrypoint"]
CMD ["world-sim", "--help"]

# --- viz: the node image plus rerun-sdk, for the Rerun visualiser -------------------------
FROM deps AS viz-deps
ARG VIZ_REQS="rerun-sdk>=0.41,<0.42"
RUN set -eu; \
    if [ -f /wheelhouse/requirements-viz.txt ]; then \
        /opt/venv/bin/pip install --no-index --find-links /wheelhouse -r /wheelhouse/requirements-viz.txt; \
    elif [ -f /wheelhouse/requirements-node.txt ]; then \
        echo "wheelhouse without requirements-viz.txt: run scripts/build-wheelhouse without FLEET_WHEELHOUSE_VIZ=0" >&2; exit 1; \
    else \
        env -u PIP_NO_INDEX /opt/venv/bin/pip install -q $VIZ_REQS; \
    fi; \
    /opt/venv/bin/python -c "import rerun; print('rerun', rerun.__version__)"

FROM base AS viz
COPY --from=viz-deps /opt/venv /opt/venv
COPY --from=project /dist/ /dist/
RUN pip install --no-index --no-deps /dist/fleet-*.whl && rm -rf /dist && mkdir -p "$NUMBA_CACHE_DIR" && chmod -R a+rwX /var/cache/fleet
COPY scenarios/ /opt/fleet/scenarios/
COPY scripts/container-entrypoint /usr/local/bin/fleet-entrypoint
RUN chmod 0755 /usr/local/bin/fleet-entrypoint
WORKDIR /opt/fleet
# Rerun web viewer (HTTP) and the gRPC port the viewer reads from.
EXPOSE 9090 9876
ENTRYPOINT ["/usr/local/bin/fleet-entrypoint"]
CMD ["python", "-m", "fleet.viewer", "--help"]

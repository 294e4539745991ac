"""How the nodes of a Zenoh run meet: `--topology peer | router | routers:N`, and which router a node uses.

``peer``: the simulator listens and the others link to one another directly. ``router``:
one `fleet router`, every node its client (a star). ``routers:N`` (N >= 2): N routers in a
full mesh, every node the client of one of them. Router i (1 .. N) listens on its own
endpoint and connects to routers 1 .. i-1, so each pair of routers has one link and
every router reaches every other in one hop; Zenoh routers route for each other over such
links (link-state routing among routers, multicast scouting off, `fleet.wire.zenoh_bus`),
so a publication made at one router reaches the subscribers of every other.

Which router a node uses (`assign`), the same rule for `fleet run` and `fleet compose
--routers N`: the simulator, the obstacle generator and the viewer use router 1; vessel k
(0-based, in the scenario's order) uses router (k mod N) + 1. So the lockstep core (clock,
obstacles) never crosses a router link, the vessels are spread evenly, and cutting off a
router other than the first loses exactly the vessels on it (with 3 vessels and 2
routers: follower1 on router 2; the leader and follower2 share router 1 with the simulator).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from fleet.core.params import Scenario

CORE_NODES = ("world-sim", "obstacle-gen", "viz")  # on router 1 always
MAX_ROUTERS = 16


class TopologyError(ValueError):
    """A ``--topology`` that is none of peer, router, routers:N (2 <= N <= 16), auto."""


@dataclass(frozen=True)
class Topology:
    """The parsed ``--topology``: kind peer, router or auto, and the routers (0 for peer)."""

    kind: str
    routers: int = 0

    @property
    def text(self) -> str:
        return f"routers:{self.routers}" if self.kind == "routers" else self.kind


def parse(text: str) -> Topology:
    """``auto``, ``peer``, ``router`` or ``routers:N`` (2 <= N <= 16); TopologyError otherwise."""
    value = text.strip()
    if value in ("auto", "peer"):
        return Topology(value)
    if value == "router":
        return Topology("router", 1)
    many = re.fullmatch(r"routers:(-?\d+)", value)
    if many and 2 <= int(many.group(1)) <= MAX_ROUTERS:
        return Topology("routers", int(many.group(1)))
    raise TopologyError(f"--topology {text}: expected auto, peer, router or routers:N with 2 <= N <= {MAX_ROUTERS}")


def resolve(topology: Topology, scenario: Scenario) -> Topology:
    """auto: a router above 10 vessels (one send per report instead of one per peer), else peers."""
    if topology.kind != "auto":
        return topology
    return Topology("router", 1) if len(scenario.vessels) > 10 else Topology("peer")


def router_names(n: int) -> list[str]:
    """The routers' names: ``router`` alone, else ``router-1`` .. ``router-N``."""
    return ["router"] if n == 1 else [f"router-{i}" for i in range(1, n + 1)]


def assign(vessel_ids: list[str], n: int) -> dict[str, int]:
    """Node name -> index (0-based) of the router it is a client of: the rule of the module docstring."""
    out = dict.fromkeys(CORE_NODES, 0)
    out.update({f"vessel-agent:{v}": k % n for k, v in enumerate(vessel_ids)})
    return out


def mesh(endpoints: list[str]) -> list[list[str]]:
    """For each router, the endpoints of the routers it connects to: those before it."""
    return [endpoints[:i] for i in range(len(endpoints))]

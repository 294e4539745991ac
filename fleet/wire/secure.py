"""A secure bus: mutual TLS to one router, one certificate per node identity, an ACL per key.

Every node of a secure run is a Zenoh *client* of a `fleet router` that listens only on
``tls/HOST:PORT`` with ``enable_mtls``: a process without a certificate signed by the
run's CA cannot open a link at all. The router holds an ``access_control`` block made here
from the scenario (`acl`): default deny; each identity may put only on its own keys and
declare only its own liveliness token; everyone may subscribe and receive. The rules are
enforced at the router only, so a secure run is a star of clients around it: no peer
links, which would bypass them (docs/security.md).

Identities are the common names of the certificates (`identity_of` maps a node's bus name
to its own): ``world-sim``, ``obstacle-gen``, each vessel id, ``viewer``, ``router``, and
``launcher`` (the `fleet run` supervisor, which only watches liveliness tokens).

Zenoh does not hand the application the certificate a sample came in with, so a node
cannot check a message's claimed sender against it; the router's ACL makes that binding
instead: only the holder of follower1's key can put on ``.../vessel/follower1/...``, and
every receiver already refuses a message whose sender is not the one its key names
(`fleet.wire.validate`). This module builds plain dicts; `fleet.wire.zenoh_bus.config`
applies them.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from fleet.wire.messages import Keys

SIMULATOR, GENERATOR, VIEWER, ROUTER, LAUNCHER = "world-sim", "obstacle-gen", "viewer", "router", "launcher"
NODE_IDENTITIES = (SIMULATOR, GENERATOR, VIEWER, ROUTER, LAUNCHER)
CA_CERT, CA_KEY = "ca.crt", "ca.key"
# What any member may do on the run's keys: declare interest, query, and be delivered to
# (under default deny a put is checked twice: ingress from its publisher, egress to each subscriber).
OBSERVE = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]
DELIVER = ["put", "delete", "reply", "liveliness_token", "declare_queryable"]


class SecurityError(ValueError):
    """Certificates or an ACL that cannot work: one line naming the file or option; the shells exit 2."""


def identity_of(node_name: str) -> str:
    """The certificate common name a node runs as, from its bus name (``vessel-agent:leader`` -> ``leader``)."""
    if node_name.startswith("vessel-agent:"):
        return node_name.removeprefix("vessel-agent:")
    return {"viz": VIEWER, "fleet": LAUNCHER}.get(node_name, node_name)


def identities(vessels: Iterable[str]) -> list[str]:
    """Every identity of a fleet: the fixed nodes, then each vessel; a vessel may not take a node's name."""
    vessels = list(vessels)
    clash = sorted(set(vessels) & set(NODE_IDENTITIES))
    if clash:
        raise SecurityError(f"vessel id {clash[0]!r}: expected an id that is not a node identity ({', '.join(NODE_IDENTITIES)})")
    return [*NODE_IDENTITIES, *vessels]


def cert_paths(certs: str | Path, identity: str) -> tuple[Path, Path]:
    """The certificate and private key of `identity` in a `fleet certs` directory."""
    base = Path(certs)
    return base / f"{identity}.crt", base / f"{identity}.key"


def _readable(path: Path, option: str, what: str) -> str:
    if not path.is_file():
        raise SecurityError(f"{path}: {option}: expected {what}, got no such file")
    if not os.access(path, os.R_OK):
        raise SecurityError(f"{path}: {option}: expected {what}, got a file this user cannot read")
    return str(path.resolve())


def _tls(certs: str | Path, identity: str, side: str, option: str) -> dict[str, Any]:
    cert, key = cert_paths(certs, identity)
    return {
        "transport/link/tls/root_ca_certificate": _readable(Path(certs) / CA_CERT, option, "the CA certificate (fleet certs)"),
        f"transport/link/tls/{side}_certificate": _readable(cert, option, f"the certificate of {identity!r} (fleet certs)"),
        f"transport/link/tls/{side}_private_key": _readable(key, option, f"the private key of {identity!r} (fleet certs)"),
        "transport/link/tls/enable_mtls": True,
    }


def client_tls(certs: str | Path, identity: str, option: str = "--certs") -> dict[str, Any]:
    """Config entries (path -> value) that make a session a mutual-TLS client as `identity`."""
    return _tls(certs, identity, "connect", option)


def router_tls(certs: str | Path, option: str = "--certs") -> dict[str, Any]:
    """Config entries for the router's TLS listener, which asks every client for a certificate."""
    return _tls(certs, ROUTER, "listen", option)


def _rule(rule_id: str, messages: list[str], keys: Sequence[str], flows: Sequence[str] = ("ingress",)) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": list(flows), "messages": messages, "key_exprs": list(keys)}


def own_rules(run: str, vessels: Sequence[str]) -> dict[str, list[dict[str, Any]]]:
    """By identity, what only it may send (ingress at the router): its puts, its token, its queryable."""
    k = Keys(run)
    rules = {
        SIMULATOR: [
            _rule("world-sim:put", ["put"], [k.clock, k.all_states, k.events]),
            _rule("world-sim:token", ["liveliness_token"], [k.alive("world-sim", SIMULATOR)]),
            _rule("world-sim:scenario", ["declare_queryable", "reply"], [k.scenario]),
        ],
        GENERATOR: [
            _rule("obstacle-gen:put", ["put"], [k.obstacles, k.stats_of(GENERATOR)]),
            _rule("obstacle-gen:token", ["liveliness_token"], [k.alive("obstacle-gen", GENERATOR)]),
        ],
        VIEWER: [_rule("viewer:token", ["liveliness_token"], [k.alive("viz", "viz")])],
    }
    for v in vessels:
        rules[v] = [
            _rule(f"{v}:put", ["put"], [k.report(v), k.command(v), k.links_of(v), k.stats_of(v)]),
            _rule(f"{v}:token", ["liveliness_token"], [k.alive("agent", v)]),
        ]
    return rules


def acl(vessels: Sequence[str], run: str = "*") -> dict[str, Any]:
    """The router's ``access_control`` block for a fleet (run: its name, or ``*`` for any run of it).

    Default deny. Every identity (not the router, which enforces) may subscribe, query and
    be delivered anything under ``fleet/<run>/``; beyond that each may send only its own
    keys (`own_rules`); the viewer and the launcher send nothing but the viewer's token.
    """
    members = [i for i in identities(vessels) if i != ROUTER]
    root = f"{Keys(run).root}/**"
    mine = own_rules(run, vessels)
    rules = [_rule("observe", OBSERVE, [root], ("ingress", "egress")), _rule("deliver", DELIVER, [root], ("egress",))]
    policies = [{"id": "members", "rules": ["observe", "deliver"], "subjects": members}]
    for ident, own in mine.items():
        rules += own
        policies.append({"id": f"own:{ident}", "rules": [r["id"] for r in own], "subjects": [ident]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": i, "cert_common_names": [i]} for i in members],
        "policies": policies,
    }


def record(certs: str | Path, vessels: Sequence[str], router: str, run: str = "*") -> dict[str, Any]:
    """metrics.json ``security`` of a secure run: its router endpoint, its CA's fingerprint and the size of the router's ACL.

    The ACL is the one `acl` makes for the same vessels and run, which is what a `fleet router
    --secure` with that scenario enforces; a node's stats only arrive through it under
    the node's own identity (`own_rules`), so the ``identity`` of each node recorded beside it
    is the certificate it connected with.
    """
    rules = acl(vessels, run)
    return {
        "mode": "tls+acl",
        "router": router,
        "mtls": True,
        "certs": str(certs),
        "ca_sha256": hashlib.sha256((Path(certs) / CA_CERT).read_bytes()).hexdigest(),
        "acl": {"default_permission": rules["default_permission"], "rules": len(rules["rules"]), "subjects": len(rules["subjects"])},
    }

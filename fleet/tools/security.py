"""What `fleet run --secure` adds to a run: checked certificates, the launcher's TLS session, and the record in metrics.json."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fleet.core.params import Scenario
from fleet.wire import secure
from world_sim import rundir


def plan(scenario: Scenario, certs: Path | None, port: int) -> tuple[dict[str, Any], Any]:
    """The run's ``security`` record and the launcher's own session config (None: plain, the launcher's default).

    Every identity's files are checked before any process starts, so a bad ``--certs``
    is one line (`fleet.wire.secure.SecurityError`), never a node's crash later.
    """
    if certs is None:
        return {"mode": "none"}, None
    from fleet.wire import zenoh_bus

    vessels = [v.id for v in scenario.vessels]
    for identity in secure.identities(vessels):
        if identity == secure.ROUTER:
            secure.router_tls(certs)
        else:
            secure.client_tls(certs, identity)
    endpoint = f"tls/localhost:{port}"
    conf = zenoh_bus.config("client", connect=[endpoint], extra=secure.client_tls(certs, secure.LAUNCHER))
    record = secure.record(certs, vessels, endpoint)
    return record, conf


def record(out_dir: Path, result: dict, security: dict[str, Any]) -> dict:
    """Add ``security`` and each node's identity (its certificate's common name; None over plain TCP) to metrics.json."""
    tls = security.get("mode") != "none"
    for node in result.get("nodes", []):
        node["identity"] = secure.identity_of(node["name"]) if tls else None
    result["security"] = security
    rundir.write_json(out_dir / "metrics.json", result)
    return result

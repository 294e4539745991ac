"""The secure run's pieces without a network: identities, the ACL made from a fleet, the certificates `fleet certs` writes."""

from __future__ import annotations

import stat

import pytest
from cryptography import x509
from cryptography.x509.oid import NameOID

from fleet.tools import certs
from fleet.wire import secure
from fleet.wire.messages import Keys

# Zenoh 1.10's message names (a wrong one makes the router refuse its config)
ZENOH_MESSAGES = {"put", "delete", "query", "reply", "declare_subscriber", "declare_queryable", "liveliness_token",
                  "liveliness_query", "declare_liveliness_subscriber"}


def test_node_names_map_to_identities():
    assert [secure.identity_of(n) for n in ("vessel-agent:follower1", "world-sim", "obstacle-gen", "viz", "fleet")] == [
        "follower1", "world-sim", "obstacle-gen", "viewer", "launcher"]


def test_a_vessel_cannot_take_a_node_identity():
    with pytest.raises(secure.SecurityError, match="'router'"):
        secure.identities(["leader", "router"])


def test_acl_denies_by_default_and_gives_each_vessel_only_its_keys():
    block = secure.acl(["leader", "follower1"], run="r")
    assert block["enabled"] and block["default_permission"] == "deny"
    assert all(set(r["messages"]) <= ZENOH_MESSAGES for r in block["rules"])
    rules = {r["id"]: r for r in block["rules"]}
    owned = {p["subjects"][0]: [k for rid in p["rules"] for k in rules[rid]["key_exprs"]] for p in block["policies"] if p["id"].startswith("own:")}
    k = Keys("r")
    assert sorted(owned["follower1"]) == sorted([k.report("follower1"), k.command("follower1"), k.links_of("follower1"),
                                                 k.stats_of("follower1"), k.alive("agent", "follower1")])
    assert owned["viewer"] == [k.alive("viz", "viz")] and "launcher" not in owned
    assert k.clock in owned["world-sim"] and k.obstacles in owned["obstacle-gen"]
    assert all(r["flows"] == ["ingress"] for r in block["rules"] if r["id"].startswith(("leader", "follower1")))
    assert {s["id"] for s in block["subjects"]} == {"world-sim", "obstacle-gen", "viewer", "launcher", "leader", "follower1"}


def test_certs_name_each_identity_keep_keys_private_and_never_overwrite(tmp_path):
    files = certs.issue_for(tmp_path, ["leader"], hosts=["10.0.0.5", "boat.lan"])
    cert = x509.load_pem_x509_certificate((tmp_path / "leader.crt").read_bytes())
    assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == "leader"
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert {"leader", "localhost", "boat.lan"} <= set(san.get_values_for_type(x509.DNSName))
    assert {str(a) for a in san.get_values_for_type(x509.IPAddress)} == {"127.0.0.1", "10.0.0.5"}
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.crt").read_bytes())
    cert.verify_directly_issued_by(ca)
    for path in files:
        mode = stat.S_IMODE(path.stat().st_mode)
        assert mode == (0o600 if path.suffix == ".key" else 0o644), (path.name, oct(mode))
    before = (tmp_path / "leader.key").read_bytes()
    with pytest.raises(certs.CertsError, match="--force"):
        certs.issue_for(tmp_path, ["leader"])
    assert (tmp_path / "leader.key").read_bytes() == before
    certs.issue_for(tmp_path, ["leader"], force=True)
    assert (tmp_path / "leader.key").read_bytes() != before


def test_client_tls_names_the_missing_file(tmp_path):
    with pytest.raises(secure.SecurityError, match=r"ca.crt: --certs: expected the CA certificate"):
        secure.client_tls(tmp_path, "leader")


def test_compose_secure_variant_is_tls_everywhere():
    from fleet.config import scenario as scenario_io
    from fleet.tools import compose

    path = "scenarios/paper-test-1.toml"
    text = compose.render(path, scenario_io.load(path), ".", viewer=True, secure=True)
    assert "tcp/" not in text
    assert "fleet router --secure --certs /certs --listen tls/0.0.0.0:7447" in text
    connects = [line for line in text.splitlines() if "--connect" in line and not line.lstrip().startswith("#")]
    assert len(connects) == 6 and all("--connect tls/router:7447 --certs /certs" in line for line in connects)
    assert text.count(compose.CERTS_VOLUME) == 3  # the shared anchor, and the two services with volumes of their own
    # every node runs as the 0600 keys' owner: by default the user who wrote the file
    mine = compose.render(path, scenario_io.load(path), ".", secure=True, user=(1000, 1001))
    assert mine.count('user: "${FLEET_UID:-1000}:${FLEET_GID:-1001}"') == 1 and "user:" not in compose.render(path, scenario_io.load(path), ".")

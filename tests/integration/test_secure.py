"""A secure run over real TLS on loopback (docs/security.md): who can connect, who can put where.

A `fleet router --secure` with the ACL of paper Test one; clients with and without the
right certificates; a run whose timeseries matches the plain run's pinned hash; a client
holding follower1's certificate (and the run key) that forges the leader's commands, the
clock, obstacles and events, and changes nothing.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fleet.tools import certs as certs_tool
from fleet.wire import messages, secure
from fleet.wire.zenoh_bus import ConnectTimeout, ZenohBus, config, free_port
from tests.integration.procs import children, cmdline, wait_for

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper-test-1.toml"
VESSELS = ["leader", "follower1", "follower2"]
PINNED = json.loads((ROOT / "tests" / "golden" / "hashes.json").read_text())
RUN = "sec"


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    base = tmp_path_factory.mktemp("pki")
    certs_tool.issue_for(base / "fleet", VESSELS)
    certs_tool.issue_for(base / "other", VESSELS)  # same names, another CA
    return base


@pytest.fixture(scope="module")
def router(pki):
    port = free_port()
    endpoint = f"tls/localhost:{port}"
    argv = [sys.executable, "-m", "fleet.tools.cli", "router", "--secure", "--certs", str(pki / "fleet"), "--scenario", str(SCENARIO)]
    proc = subprocess.Popen([*argv, "--run", RUN, "--listen", endpoint], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "listening" in proc.stdout.readline()
    yield endpoint
    proc.terminate()
    proc.communicate(timeout=10)


def client(endpoint: str, extra: dict, name: str = "probe", timeout: float = 3.0) -> ZenohBus:
    conf = config("client", connect=[endpoint], connect_timeout_ms=int(timeout * 1000), extra=extra)
    return ZenohBus(name, conf, open_timeout=timeout)


def test_the_right_certificate_connects(pki, router):
    with client(router, secure.client_tls(pki / "fleet", "follower1")) as bus:
        assert not bus.closed


@pytest.mark.parametrize("who", ["no certificate", "another CA", "plain TCP"])
def test_others_cannot_connect(pki, router, who):
    own = secure.client_tls(pki / "fleet", "follower1")
    if who == "no certificate":
        endpoint, extra = router, {"transport/link/tls/root_ca_certificate": own["transport/link/tls/root_ca_certificate"]}
    elif who == "another CA":
        endpoint, extra = router, secure.client_tls(pki / "other", "follower1")
    else:
        endpoint, extra = router.replace("tls/", "tcp/"), {}
    with pytest.raises(ConnectTimeout):
        client(endpoint, extra, timeout=2.0).close()


def test_follower1_can_put_only_on_its_own_keys(pki, router):
    keys = messages.Keys(RUN)
    heard: list[str] = []
    with client(router, secure.client_tls(pki / "fleet", "viewer"), "viz") as viewer, client(
        router, secure.client_tls(pki / "fleet", "follower1"), "vessel-agent:follower1"
    ) as rogue:
        viewer._declare(lambda: viewer.session.declare_subscriber(f"{keys.root}/**", lambda s: heard.append(str(s.key_expr))))
        own = keys.report("follower1")

        def fence() -> bool:  # its own key gets through: the link and the subscription are up
            rogue.publish_raw(own, b"x")
            return wait_for(lambda: own in heard, 0.5)

        assert wait_for(fence, 10.0)
        forbidden = [keys.report("leader"), keys.command("leader"), keys.state("leader"), keys.clock, keys.obstacles, keys.events]
        forbidden += [keys.links_of("leader"), keys.stats_of("leader"), keys.stats_of("obstacle-gen")]
        for key in forbidden:
            rogue.publish_raw(key, b"forged")
        heard.clear()
        assert fence()
        assert not set(forbidden) & set(heard), sorted(set(forbidden) & set(heard))
        # nor may it pose as the leader or the simulator on liveliness
        rogue.token(keys.alive("agent", "leader"))
        rogue.token(keys.alive("world-sim", "world-sim"))
        rogue.token(keys.alive("agent", "follower1"))  # its own: the control
        got: list[str] = []
        viewer.watch(f"{keys.root}/alive/**", lambda key, up: got.append(key))
        assert wait_for(lambda: keys.alive("agent", "follower1") in got, 10.0)
        time.sleep(0.5)
        assert got == [keys.alive("agent", "follower1")]


def run_key_of(pid: int) -> bytes:
    env = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return next(e.split(b"=", 1)[1] for e in env if e.startswith(b"FLEET_RUN_KEY="))


def forge(pki: Path, proc: subprocess.Popen, stop: threading.Event, ticks: list[int]) -> None:
    """Hold follower1's certificate and the run key; put signed lies on others' keys until stopped."""
    def is_router(pid: int) -> bool:  # a child between fork and exec still shows the launcher's command line
        return " router --listen " in cmdline(pid) and "--run " in cmdline(pid)

    assert wait_for(lambda: any(is_router(p) for p in children(proc.pid)), 60.0)
    router_pid = next(p for p in children(proc.pid) if is_router(p))
    argv = cmdline(router_pid).split()
    endpoint, run = argv[argv.index("--listen") + 1], argv[argv.index("--run") + 1]
    keys = messages.Keys(run)
    conf = config("client", connect=[endpoint], extra=secure.client_tls(pki / "fleet", "follower1"))
    with ZenohBus("vessel-agent:follower1", conf, open_timeout=30.0, key=run_key_of(router_pid)) as bus:
        bus._declare(lambda: bus.session.declare_subscriber(keys.clock, lambda s: ticks.append(1)))
        k = 0
        while not stop.is_set():
            k += 1
            for vid in ("leader", "follower2"):
                cmd = messages.Command(sender=vid, k=k, t=k * 1.0, delta=0.6, n=0.0, target=np.zeros(2), T=0.0)
                bus.publish(keys.command(vid), cmd)
            bus.publish(keys.events, messages.Event(sender="world-sim", t=0.0, kind="fault", data={"vessel": "leader", "fault": "kill"}))
            time.sleep(0.01)


def test_secure_run_matches_the_plain_run_and_forgeries_change_nothing(pki, tmp_path):
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "fleet.tools.cli", "run", str(SCENARIO), "--secure", "--certs", str(pki / "fleet"), "--out", str(out)]
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ | {"PYTHONPATH": str(ROOT)})
    stop, ticks = threading.Event(), []
    rogue = threading.Thread(target=forge, args=(pki, proc, stop, ticks), daemon=True)
    rogue.start()
    stdout, stderr = proc.communicate(timeout=240)
    stop.set()
    rogue.join(timeout=10)
    assert proc.returncode == 0, stderr[-2000:]
    assert ticks, "the forger never heard the clock: it was not on the bus"
    assert hashlib.sha256((out / "timeseries.csv").read_bytes()).hexdigest() == PINNED["paper-test-1"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["security"]["mode"] == "tls+acl" and metrics["security"]["acl"]["default_permission"] == "deny"
    assert {n["name"]: n["identity"] for n in metrics["nodes"]}["vessel-agent:follower1"] == "follower1"
    assert metrics["all_reached"] and not metrics["collisions"]


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["-m", "fleet.tools.cli", "run", str(SCENARIO), "--secure", "--certs", "MISSING"], "--certs: expected the CA certificate"),
        (["-m", "vessel_agent.main", "--id", "leader", "--run", "t", "--connect", "tls/localhost:1", "--certs", "MISSING"], "--certs: expected"),
        (["-m", "vessel_agent.main", "--id", "leader", "--run", "t", "--connect", "tcp/localhost:1", "--certs", "PKI"], "expected --connect tls/"),
        (["-m", "fleet.tools.cli", "router", "--secure", "--certs", "MISSING", "--scenario", str(SCENARIO)], "--certs: expected"),
        (["-m", "fleet.tools.cli", "router", "--listen", "tcp/127.0.0.1:1", "--zenoh-config", "BADACL"], "unknown variant `declare_liveliness_token`"),
    ],
    ids=["run", "agent", "agent plain endpoint", "router", "router bad ACL"],
)
def test_bad_certificates_or_acl_are_one_line_and_exit_2(pki, tmp_path, argv, expected):
    bad_acl = tmp_path / "acl.json5"
    rule = {"id": "r", "permission": "allow", "messages": ["declare_liveliness_token"], "key_exprs": ["fleet/**"]}
    block = {"enabled": True, "default_permission": "deny", "rules": [rule], "subjects": [{"id": "s", "cert_common_names": ["leader"]}]}
    bad_acl.write_text(json.dumps({"access_control": block | {"policies": [{"rules": ["r"], "subjects": ["s"]}]}}))
    subst = {"MISSING": str(tmp_path / "nowhere"), "PKI": str(pki / "fleet"), "BADACL": str(bad_acl)}
    argv = [subst.get(a, a) for a in argv]
    env = os.environ | {"FLEET_RUN_KEY": "test-key"}
    done = subprocess.run([sys.executable, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=60, env=env | {"PYTHONPATH": str(ROOT)})
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], done.stderr

"""Paper Test one in containers: `docker compose` through scripts/compose-check.

Select with `-m docker`. Needs a Docker engine (`docker info`); the images come from
scripts/make-images (`make images`: debootstrap, the Compose v2 plugin, base image,
wheelhouse, fleet-node:local; as root, with PyPI and the Debian mirror reachable). Without an engine these tests skip, unless FLEET_REQUIRE_DOCKER=1,
which turns every skip into a failure (CI on a machine that must run them).
Each test stays under about 5 minutes; the images are built once per module.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "scripts"
REQUIRE = os.environ.get("FLEET_REQUIRE_DOCKER") == "1"

pytestmark = pytest.mark.docker


def _skip_or_fail(reason: str) -> None:
    if REQUIRE:
        pytest.fail(f"FLEET_REQUIRE_DOCKER=1 but {reason}")
    pytest.skip(reason)


def _engine_answers() -> bool:
    if shutil.which("docker") is None:
        return False
    try:
        return subprocess.run(["docker", "info"], capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def _compose_installed() -> bool:
    try:
        if subprocess.run(["docker", "compose", "version"], capture_output=True, timeout=30).returncode == 0:
            return True
    except (OSError, subprocess.TimeoutExpired):
        pass
    return shutil.which("docker-compose") is not None


@pytest.fixture(scope="module")
def images() -> None:
    """`make images`' script, once for the module: debootstrap, the Compose v2 plugin,
    fleet-base:local, the wheelhouse, fleet-node:local (each skipped when current)."""
    if not _engine_answers():
        _skip_or_fail("no Docker engine answers (docker info)")
    proc = subprocess.run([str(SCRIPTS / "make-images")], cwd=ROOT, capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, f"scripts/make-images failed:\n{proc.stdout}\n{proc.stderr[-4000:]}"
    if not _compose_installed():
        _skip_or_fail("neither `docker compose` nor docker-compose is installed")


def test_make_images_is_idempotent(images: None) -> None:
    """A second `make images` changes nothing: every step is current, in seconds."""
    proc = subprocess.run([str(SCRIPTS / "make-images")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for step in ("base-image", "wheelhouse", "images"):
        assert re.search(rf"make-images: {step}: .*(current|using) .*in 0 s", proc.stderr), proc.stderr


def compose_up(cmd: list[str], file: Path, run: str, timeout: float = 330, env: dict[str, str] | None = None) -> dict:
    """`<cmd> -f FILE up` in the foreground (it returns when every node has exited), then
    `down`; return the run's metrics.json (FILE's directory/runs/compose/RUN/). env: more
    variables for the compose file."""
    project = f"fleettest{os.getpid()}{run[-6:]}".replace("-", "")
    base = [*cmd, "-p", project, "-f", str(file)]
    env = os.environ | (env or {}) | {"FLEET_RUN": run}
    try:
        proc = subprocess.run([*base, "up", "--no-build"], cwd=file.parent, env=env, capture_output=True, text=True, timeout=timeout)
        assert proc.returncode == 0, f"{' '.join(cmd)} up exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    finally:
        subprocess.run([*base, "down", "--remove-orphans", "--timeout", "10"], cwd=file.parent, env=env, capture_output=True, timeout=120)
    metrics = file.parent / "runs" / "compose" / run / "metrics.json"
    assert metrics.is_file(), f"no {metrics}:\n{proc.stdout[-3000:]}"
    return json.loads(metrics.read_text())


def _assert_clean_run(m: dict, vessels: set[str]) -> None:
    assert m["completed"] is True
    assert m["collisions"] == []
    assert set(m["vessels"]) == vessels
    assert all(v["reached_goal"] for v in m["vessels"].values()), {k: v["reached_goal"] for k, v in m["vessels"].items()}
    hosts = [n["host"] for n in m["nodes"]]
    assert len(set(hosts)) == len(hosts) == len(vessels) + 2, hosts


@pytest.mark.parametrize("cmd", [["docker", "compose"], ["docker-compose"]], ids=["compose-v2", "compose-v1"])
def test_shipped_compose_file_runs_paper_test_one(images: None, cmd: list[str]) -> None:
    """The README's path: `docker compose up` (and `docker-compose up`) on the shipped file."""
    if cmd == ["docker-compose"] and shutil.which("docker-compose") is None:
        _skip_or_fail("docker-compose (v1) is not installed")
    m = compose_up(cmd, ROOT / "docker-compose.yml", f"t-{cmd[-1]}-{os.getpid()}")
    _assert_clean_run(m, {"leader", "follower1", "follower2"})


def test_generated_compose_file_runs_four_followers(images: None, tmp_path: Path) -> None:
    """`fleet compose scenarios/four-followers.toml -o x.yml && docker compose -f x.yml up`."""
    out = tmp_path / "x.yml"
    made = subprocess.run(
        [sys.executable, "-m", "fleet.tools.cli", "compose", str(ROOT / "scenarios" / "four-followers.toml"), "-o", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )
    assert made.returncode == 0, made.stderr
    m = compose_up(["docker", "compose"], out, f"t-four-{os.getpid()}")
    _assert_clean_run(m, {"leader", "follower1", "follower2", "follower3", "follower4"})


NOBODY = 65534  # the uid (and gid) of Debian's `nobody`: a non-root owner for the keys when the tests run as root


def test_secure_compose_file_runs_paper_test_one(images: None, tmp_path: Path) -> None:
    """`fleet certs` and `fleet compose --secure`: Test one with every node a mutual-TLS client
    of the router, which enforces the ACL (docs/security.md), and containers that are not root.

    The keys are 0600. The file runs every node as their owner (FLEET_UID/FLEET_GID, by default
    whoever ran `fleet compose`); as root here, the keys and the run directory are handed to
    `nobody` first, so that the nodes run as a non-root owner, as a host user's would.
    """
    certs, out = tmp_path / "certs", tmp_path / "secure.yml"
    scenario = str(ROOT / "scenarios" / "paper-test-1.toml")
    for argv in (["certs", str(certs), "--scenario", scenario], ["compose", scenario, "--secure", "-o", str(out)]):
        made = subprocess.run([sys.executable, "-m", "fleet.tools.cli", *argv], cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert made.returncode == 0, made.stderr
    assert "tcp/" not in out.read_text()
    env = {}
    if os.getuid() == 0:
        for path in [certs, *certs.iterdir(), tmp_path / "runs", tmp_path / "runs" / "compose"]:
            os.chown(path, NOBODY, NOBODY)
        env = {"FLEET_UID": str(NOBODY), "FLEET_GID": str(NOBODY)}
    assert all(p.stat().st_mode & 0o077 == 0 for p in certs.glob("*.key"))
    m = compose_up(["docker", "compose"], out, f"t-secure-{os.getpid()}", env=env)
    _assert_clean_run(m, {"leader", "follower1", "follower2"})
    assert m["security"]["mode"] == "tls+acl" and m["security"]["mtls"] is True, m["security"]
    assert m["security"]["router"] == "tls/router:7447" and m["security"]["acl"]["default_permission"] == "deny", m["security"]
    # Every node's stats came through the router under its own certificate (the ACL lets only it put them).
    identities = {n["name"]: n["identity"] for n in m["nodes"]}
    assert identities == {"world-sim": "world-sim", "obstacle-gen": "obstacle-gen"} | {f"vessel-agent:{v}": v for v in m["vessels"]}


def compose_check(*args: str, timeout: float = 330) -> tuple[str, dict]:
    """Run scripts/compose-check; return its summary line and the run's metrics.json."""
    proc = subprocess.run(
        [str(SCRIPTS / "compose-check"), "--no-build", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )
    lines = proc.stdout.strip().splitlines()
    summary = lines[-1] if lines else ""
    assert proc.returncode == 0 and summary.startswith("compose-check: OK"), (
        f"compose-check {' '.join(args)} exited {proc.returncode}: {summary}\n--- stderr ---\n{proc.stderr[-4000:]}"
    )
    match = re.search(r"run dir (\S+);", summary)
    assert match, summary
    metrics = json.loads((ROOT / match.group(1) / "metrics.json").read_text())
    return summary, metrics


def test_compose_runs_paper_test_one(images: None) -> None:
    """docker compose up runs Test one to completion, one container per node, then down."""
    summary, m = compose_check()
    assert m["completed"] is True
    assert m["collisions"] == []
    assert all(v["reached_goal"] for v in m["vessels"].values()), {k: v["reached_goal"] for k, v in m["vessels"].items()}
    names = sorted(n["name"] for n in m["nodes"])
    assert names == sorted(["world-sim", "obstacle-gen", "vessel-agent:leader", "vessel-agent:follower1", "vessel-agent:follower2"])
    hosts = [n["host"] for n in m["nodes"]]
    assert len(set(hosts)) == len(hosts) == 5, hosts
    # No agent went missing before the end (after it, the agents leave once the simulator has their counters).
    assert not [e for e in m["events"] if e["kind"] == "agent_lost" and e["t"] < m["sim_time"]], m["events"]


def test_follower_cut_off_for_30_s(images: None) -> None:
    """follower1's container loses the network for 30 s mid-run: the run still completes,
    nobody collides, the survivors reach their goals, and the simulator records the loss.

    Realtime x4 so that 30 s of wall clock is mid-run (a lockstep run takes seconds). The
    cut lasts far longer than the 1 s Zenoh lease: the simulator drops follower1 from its
    barrier (an `agent_lost` event), the other agents fall back to seeing it as a radar
    contact (their `peer_contact` counters), its vessel winds its thruster down after the
    command timeout, and its agent, seeing the simulator's token gone, leaves.
    """
    # The survivors must reach their goals: they once stalled beside follower1's stopped hull,
    # which they predicted sailing on; a peer that is gone is now predicted where it is.
    summary, m = compose_check(
        "--realtime", "4", "--cut", "follower1@20+30", "--expect-lost", "follower1", "--allow-unreached", "follower1"
    )
    assert m["completed"] is True
    assert m["collisions"] == []
    assert m["vessels"]["leader"]["reached_goal"] and m["vessels"]["follower2"]["reached_goal"], m["vessels"]
    lost = [e for e in m["events"] if e["kind"] == "agent_lost" and e["vessel"] == "follower1" and e["t"] < m["sim_time"]]
    assert lost, m["events"]
    counters = m["node_counters"]
    # Without the cut every agent sees its peers as contacts for only a tick or two.
    assert counters["vessel-agent:leader"].get("peer_contact", 0) > 10, counters

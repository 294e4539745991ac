"""`fleet compose`: the shipped docker-compose.yml is its output for paper Test one, and any
scenario gets one agent service per vessel."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fleet.config import scenario as scenario_io
from fleet.tools import cli, compose

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_compose_file_is_the_generated_one() -> None:
    sc = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml")
    text = compose.render(ROOT / "scenarios" / "paper-test-1.toml", sc, ROOT, viewer=True)
    assert (ROOT / "docker-compose.yml").read_text() == text, (
        "docker-compose.yml differs from `fleet compose scenarios/paper-test-1.toml --viewer -o docker-compose.yml`"
    )


def test_one_service_per_vessel_and_no_version_key(tmp_path: Path) -> None:
    out = tmp_path / "x.yml"
    assert cli.main(["compose", str(ROOT / "scenarios" / "four-followers.toml"), "-o", str(out)]) == 0
    text = out.read_text()
    sc = scenario_io.load(ROOT / "scenarios" / "four-followers.toml")
    for v in sc.vessels:
        assert f"\n  {compose.service_name(v.id)}:\n" in text
        assert f"vessel-agent --id {v.id} " in text
    for svc in ("router", "world-sim", "obstacle-gen"):
        assert f"\n  {svc}:\n" in text
    assert "\n  viz:\n" not in text  # only with --viewer
    assert "\nversion:" not in text  # Compose v2 warns that it is obsolete
    # Outside the tree, paths are absolute (compose resolves them from the file's directory).
    assert f"{(ROOT / 'scenarios').as_posix()}:/scenarios:ro" in text
    assert f"context: {ROOT.as_posix()}" in text


def test_service_names_are_valid_and_distinct() -> None:
    assert compose.service_name("Follower_1") == "follower-1"
    assert compose.service_name("router") == "vessel-router"


def test_routers_make_a_mesh_and_spread_the_vessels(tmp_path: Path) -> None:
    out = tmp_path / "r.yml"
    assert cli.main(["compose", str(ROOT / "scenarios" / "four-followers.toml"), "--routers", "3", "-o", str(out)]) == 0
    text = out.read_text()
    assert "\n  router:\n" not in text
    assert "command: fleet router --listen tcp/0.0.0.0:7447 --until-done" in text  # router-1 connects to nobody
    assert "--listen tcp/0.0.0.0:7447 --connect tcp/router-1:7447 --until-done" in text
    assert "--listen tcp/0.0.0.0:7447 --connect tcp/router-1:7447 --connect tcp/router-2:7447 --until-done" in text
    services = re.split(r"\n  (?=[a-z0-9-]+:\n)", text)  # at each service's heading

    def router_of(service: str) -> str:
        (block,) = [b for b in services if b.startswith(f"{service}:\n")]
        return block.split("--connect tcp/", 1)[1].split(":", 1)[0]

    assert router_of("world-sim") == router_of("obstacle-gen") == "router-1"
    sc = scenario_io.load(ROOT / "scenarios" / "four-followers.toml")
    assert [router_of(compose.service_name(v.id)) for v in sc.vessels] == ["router-1", "router-2", "router-3", "router-1", "router-2"]
    assert "depends_on: [router-1, router-2, router-3]" in text
    assert compose.service_name("Router-2") == "vessel-router-2"


def test_routers_and_secure_or_zero_routers_are_refused(tmp_path: Path, capsys) -> None:
    scenario = str(ROOT / "scenarios" / "paper-test-1.toml")
    assert cli.main(["compose", scenario, "--routers", "2", "--secure", "-o", str(tmp_path / "x.yml")]) == 2
    assert "one router" in capsys.readouterr().err
    assert not (tmp_path / "x.yml").exists()
    sc = scenario_io.load(scenario)
    for bad in (0, 17):
        with pytest.raises(ValueError, match="--routers"):
            compose.render(scenario, sc, tmp_path, routers=bad)

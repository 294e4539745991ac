"""`fleet compose`: the shipped docker-compose.yml is its output for paper Test one, and any
scenario gets one agent service per vessel."""

from __future__ import annotations

from pathlib import Path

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

"""Golden hashes: every shipped scenario's timeseries.csv, byte for byte.

A change that alters any of them alters what the fleet does. Such a change is made on
purpose: recompute with `python -m tests.golden.update NAME`, and say why in the commit and
in docs/changelog.md.
"""

import hashlib
import json
from pathlib import Path

import pytest

from fleet.config import scenario as scenario_io
from fleet.tools.launcher import run_zenoh

from ..conftest import ROOT

PINNED = json.loads(Path(__file__).with_name("hashes.json").read_text())
# Not pinned: a hundred vessels take most of an hour on the memory bus on the shared 2-core
# machine, beyond CI's budget (docs/results.md, "Several formations: fleet-100"). Its code paths are
# the same as two-formations', which is pinned, and its outcome is measured by hand there.
UNPINNED = {"fleet-100"}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_every_shipped_scenario_is_pinned():
    assert sorted(PINNED) == sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml") if p.stem not in UNPINNED)


@pytest.mark.parametrize("name", sorted(PINNED))
def test_memory_bus_run_matches_its_golden_hash(run_scenario, name):
    _, run_dir = run_scenario(name)
    assert sha256(run_dir / "timeseries.csv") == PINNED[name], f"{name}: behaviour changed"


def test_zenoh_run_matches_the_golden_hash(tmp_path):
    # Test two over Zenoh, one OS process per node: the same bytes as the memory bus
    run_zenoh(scenario_io.load(ROOT / "scenarios" / "paper-test-2.toml"), tmp_path)
    assert sha256(tmp_path / "timeseries.csv") == PINNED["paper-test-2"]


def test_a_peer_mesh_run_matches_the_golden_hash(tmp_path):
    # fleet-10 over a peer mesh (12 nodes, each linked to every other; peers do not relay):
    # every owed report is waited for whatever a node's view of the tokens, so the same bytes
    run_zenoh(scenario_io.load(ROOT / "scenarios" / "fleet-10.toml"), tmp_path, topology="peer")
    assert sha256(tmp_path / "timeseries.csv") == PINNED["fleet-10"]

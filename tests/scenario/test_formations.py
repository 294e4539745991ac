"""Several formations in one sea (issue 15): two formations of three meeting head-on
(`scenarios/two-formations.toml`), over the in-memory bus and over Zenoh, outcomes asserted.

Every decision of every agent is watched (the memory bus runs the agents as threads of
this process): whom each vessel took for its leader, so that "a follower never tracks
another formation's leader" is asserted decision by decision, not inferred.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from fleet.config import scenario as scenario_io
from fleet.core import groups
from fleet.tools.launcher import run_memory, run_zenoh
from vessel_agent import pilot

from ..conftest import ROOT

SCENARIO = ROOT / "scenarios" / "two-formations.toml"
KILL_F0_LEADER = 'faults=[{vessel="F0-L", kind="kill", at=30.0}]'


def watched_run(out: Path, *overrides: str) -> tuple[dict, list[tuple[float, str, str]], Path]:
    """Run the scenario on the memory bus recording (t, vessel, the leader it followed) per decision."""
    seen: list[tuple[float, str, str]] = []
    real = pilot.step

    def spy(p: pilot.Pilot, snap: pilot.Snapshot, memory: pilot.Memory):
        seen.append((snap.t, p.vessel.id, snap.leader_id))
        return real(p, snap, memory)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pilot, "step", spy)
        result = run_memory(scenario_io.load(SCENARIO, overrides), out)
    return result, seen, out


@pytest.fixture(scope="module")
def meeting(tmp_path_factory):
    return watched_run(tmp_path_factory.mktemp("two-formations"))


@pytest.fixture(scope="module")
def failover(tmp_path_factory):
    return watched_run(tmp_path_factory.mktemp("two-formations-kill"), KILL_F0_LEADER)


def assert_safe_and_arrived(result: dict) -> None:
    """No collision, every vessel in its end area, hulls (7.02 m) never nearer than 3 lengths (no obstacles here)."""
    assert result["completed"] and result["bus"] == "memory"
    assert result["collisions"] == [], result["collisions"]
    assert result["all_reached"], [vid for vid, v in result["vessels"].items() if not v["reached_goal"]]
    assert result["min_separation"] > 3 * 7.02


def formation_of() -> dict[str, str]:
    return {v.id: v.formation for v in scenario_io.load(SCENARIO).vessels}


def test_two_formations_meet_head_on_safely_and_each_vessel_reaches_its_end_area(meeting):
    result, _, _ = meeting
    assert_safe_and_arrived(result)
    assert {vid: v["formation"] for vid, v in result["vessels"].items()} == formation_of()
    # they did meet: vessels of the two formations came within the detection range head-on
    cross = [e for e in result["encounters"] if e["kind"] == "vessel" and e["own"][:2] != e["other"][:2]]
    assert cross and all(e["why"] == "another formation: not judged (predicted tracks shared)" for e in cross)
    assert min(e["cpa"]["distance"] for e in cross) < 150.0
    # and each follower kept to its own formation's slot in open water
    for vid, v in result["vessels"].items():
        if v["role"] == "follower":
            assert v["E_open"] is not None and v["E_open"]["mean"] < 15.0, (vid, v["E_open"])


def test_no_follower_ever_follows_another_formations_leader(meeting):
    _, seen, _ = meeting
    group = formation_of()
    assert len(seen) >= 6 * 100  # six vessels, a hundred ticks and more
    assert all(group[leader] == group[vessel] for _, vessel, leader in seen)
    assert {(vessel, leader) for _, vessel, leader in seen} == {
        ("F0-L", "F0-L"), ("F0-01", "F0-L"), ("F0-02", "F0-L"), ("F1-L", "F1-L"), ("F1-01", "F1-L"), ("F1-02", "F1-L"),
    }


def test_a_dead_leader_is_replaced_from_its_own_formation_only(failover):
    result, seen, _ = failover
    assert result["collisions"] == [] and result["min_separation"] > 7.02
    changes = [e for e in result["events"] if e["kind"] == "leader_change"]
    assert changes == [{"t": 30.0, "kind": "leader_change", "vessel": "F0-01", "formation": "F0"}]
    after = {(vessel, leader) for t, vessel, leader in seen if t > 30.0}
    assert after == {("F0-01", "F0-01"), ("F0-02", "F0-01"), ("F1-L", "F1-L"), ("F1-01", "F1-L"), ("F1-02", "F1-L")}
    # the other formation sailed on past F0-L's drifting hull, and everyone alive arrived
    for vid, v in result["vessels"].items():
        assert v["reached_goal"] == (vid != "F0-L"), vid
    elect = groups.elect(scenario_io.load(SCENARIO).vessels, [v for v in formation_of() if v != "F0-L"])
    assert elect == {"F0": "F0-01", "F1": "F1-L"}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_two_runs_give_the_same_timeseries_bytes(meeting, tmp_path):
    _, _, first = meeting
    run_memory(scenario_io.load(SCENARIO), tmp_path)
    assert sha256(first / "timeseries.csv") == sha256(tmp_path / "timeseries.csv")


def test_over_zenoh_the_same_bytes_as_in_memory(meeting, tmp_path):
    # one OS process per node (six agents, the simulator, the obstacle generator), peer mesh
    _, _, first = meeting
    result = run_zenoh(scenario_io.load(SCENARIO), tmp_path, topology="peer")
    assert result["bus"] == "zenoh" and result["collisions"] == [] and result["all_reached"]
    assert sha256(first / "timeseries.csv") == sha256(tmp_path / "timeseries.csv")

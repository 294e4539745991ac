"""A way out (issue 10, item 5): a lone leader started heading into the north-east corner
of the concave bay (scenarios/untuned/concave-bay.toml) wedges itself there; with astern
thrust it backs out, turns away and reaches its goal, on both buses; without, it stays put."""

from __future__ import annotations

import hashlib

import pytest

from fleet.config import scenario as scenario_io
from fleet.tools.launcher import run_memory, run_zenoh

from ..conftest import ROOT

BAY = ROOT / "scenarios" / "untuned" / "concave-bay.toml"
LONE = 'vessels=[{id="leader", role="leader", start=[190.0, 930.0], heading_deg=40.0, goal=[0.0, 1900.0]}]'
SETTINGS = [LONE, "run.duration=330.0"]  # it arrives at 302 s


@pytest.fixture(scope="module")
def backed_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("escape-memory")
    return run_memory(scenario_io.load(BAY, SETTINGS), out), out


def assert_backed_out_and_arrived(m: dict) -> None:
    v = m["vessels"]["leader"]
    assert m["collisions"] == []
    assert v["reached_goal"], v
    assert v["min_clearance"] >= 3.0
    assert len(v["stuck"]) == 1 and v["stuck"][0]["to"] < 100.0, v["stuck"]  # wedged once, then out
    assert 0 < m["node_counters"]["vessel-agent:leader"]["backing"] <= 40  # ticks astern, at most ESCAPE_TIME


def test_a_wedged_leader_backs_out_and_reaches_its_goal(backed_out):
    assert_backed_out_and_arrived(backed_out[0])


def test_over_zenoh_it_backs_out_the_same_way(backed_out, tmp_path):
    m = run_zenoh(scenario_io.load(BAY, SETTINGS), tmp_path)
    assert_backed_out_and_arrived(m)
    digest = [hashlib.sha256((d / "timeseries.csv").read_bytes()).hexdigest() for d in (backed_out[1], tmp_path)]
    assert digest[0] == digest[1]  # lockstep: the same run, astern commands through the admission


def test_without_astern_thrust_it_stays_wedged(tmp_path):
    m = run_memory(scenario_io.load(BAY, [*SETTINGS, "vessel_model.astern_rpm=0"]), tmp_path)
    v = m["vessels"]["leader"]
    assert m["collisions"] == []
    assert not v["reached_goal"]
    assert v["stuck"][-1]["to"] == 330.0  # stuck to the end of the run
    assert m["node_counters"]["vessel-agent:leader"]["backing"] == 0

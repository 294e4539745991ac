"""A way out (issue 10, item 5): a lone leader started heading into the north-east corner
of the concave bay (scenarios/untuned/concave-bay.toml) wedges itself there; with astern
thrust it backs out, turns away and reaches its goal, without it stays put."""

from __future__ import annotations

from fleet.config import scenario as scenario_io
from fleet.tools.launcher import run_memory

from ..conftest import ROOT

BAY = ROOT / "scenarios" / "untuned" / "concave-bay.toml"
LONE = 'vessels=[{id="leader", role="leader", start=[190.0, 930.0], heading_deg=40.0, goal=[0.0, 1900.0]}]'


def run(tmp_path, *overrides: str) -> dict:
    return run_memory(scenario_io.load(BAY, [LONE, "run.duration=400.0", *overrides]), tmp_path)


def test_a_wedged_leader_backs_out_and_reaches_its_goal(tmp_path):
    m = run(tmp_path)
    v = m["vessels"]["leader"]
    assert m["collisions"] == []
    assert v["reached_goal"], v
    assert v["min_clearance"] >= 3.0
    assert len(v["stuck"]) == 1 and v["stuck"][0]["to"] < 100.0, v["stuck"]  # wedged once, then out


def test_without_astern_thrust_it_stays_wedged(tmp_path):
    m = run(tmp_path, "vessel_model.astern_rpm=0")
    v = m["vessels"]["leader"]
    assert m["collisions"] == []
    assert not v["reached_goal"]
    assert v["stuck"][-1]["to"] == 400.0  # stuck to the end of the run

"""Whoever leads on its route: f1's aim far enough away (`vessel_agent.cost.far_aim`,
`controller.route_aim_reach`) and, among fixed circles alone, f2 capped at the route's room
(`terms.ObstacleClearance.reach`, `controller.route_clearance`)."""

from pathlib import Path

import numpy as np
import pytest

from fleet.config import scenario as scenario_io
from fleet.core.model import X
from fleet.core.params import Controller, VesselModel
from fleet.tools.launcher import run_memory
from vessel_agent import cost, terms

TEST_ONE = Path(__file__).resolve().parents[2] / "scenarios" / "paper-test-1.toml"
OFF = ["controller.route_aim_reach=0", "controller.route_clearance=200"]  # the behaviour before


def test_a_near_aim_is_moved_out_along_its_bearing_and_a_far_one_is_kept() -> None:
    here = np.array([10.0, 20.0])
    assert np.allclose(cost.far_aim(here, np.array([13.0, 24.0]), 300.0), [190.0, 260.0])  # 5 m -> 300 m, same bearing
    assert np.allclose(cost.far_aim(here, np.array([410.0, 20.0]), 300.0), [410.0, 20.0])
    assert np.allclose(cost.far_aim(here, here, 300.0), here)  # no bearing: as it is


def test_do_is_capped_at_its_reach_and_only_among_fixed_circles_alone() -> None:
    traj = np.zeros((2, 3, 9))
    traj[1, :, X] = [0.0, 40.0, 60.0]  # closes to 100 m of the circle's edge; the other stays 160 m off
    circle = np.array([[[160.0, 0.0]]] * 3)  # (S+1, M, 2)
    ctx = terms.Context(traj, np.zeros((2, 2)), np.arange(3.0), circle, np.zeros(1), np.zeros((3, 0, 2)), np.zeros(0), np.zeros(2), 0.0)
    assert terms.ObstacleClearance(200.0).measure(ctx).tolist() == [160.0, 100.0]  # the paper's do
    assert terms.ObstacleClearance(200.0, 60.0).measure(ctx).tolist() == [60.0, 60.0]  # both roomy enough
    c = Controller()
    assert terms.Objective.of(c, VesselModel(), calm=True).sources[0].reach == c.route_clearance
    assert terms.Objective.of(c, VesselModel()).sources[0].reach is None


@pytest.mark.parametrize("seed", [37, 54, 86, 99])
def test_test_one_fields_where_the_leader_circled(tmp_path, seed) -> None:
    """Test one seeds whose leader turned a full circle in the field (measured with `OFF`:
    seed 54 at t = 0-120 s, the route flipped to a gap on its left while its held turn was to
    the right, and the far-reaching f2 kept it turning away from the gap; seeds 37, 86 and 99
    alike): now the leader makes no loop, every vessel arrives, no collision."""
    result = run_memory(scenario_io.load(TEST_ONE, [f"run.seed={seed}"]), tmp_path)
    assert result["collisions"] == [] and all(v["reached_goal"] for v in result["vessels"].values())
    assert result["vessels"]["leader"]["loops"] == 0


def test_test_one_seed_54_without_them_the_leader_circles(tmp_path) -> None:
    """What the two prevent: with both off, seed 54's leader makes a loop (measured: 1)."""
    result = run_memory(scenario_io.load(TEST_ONE, ["run.seed=54", *OFF]), tmp_path)
    assert result["vessels"]["leader"]["loops"] >= 1

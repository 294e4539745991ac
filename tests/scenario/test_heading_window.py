"""A follower's heading window (`vessel_agent.cost.heading_window`, `controller.heading_window`):
candidates that end turned away from the slot's course are dropped when that costs no safety."""

from pathlib import Path

import numpy as np
import pytest

from fleet.config import scenario as scenario_io
from fleet.core.model import PSI
from fleet.tools.launcher import run_memory
from vessel_agent import cost

TEST_ONE = Path(__file__).resolve().parents[2] / "scenarios" / "paper-test-1.toml"


def ends(headings_deg: list[float]) -> np.ndarray:
    """Rollouts (K, 2, 9) that end at these headings."""
    traj = np.zeros((len(headings_deg), 2, 9))
    traj[:, -1, PSI] = np.radians(headings_deg)
    return traj


EAST = np.array([[0.0, 0.0], [5.0, 0.0]])  # a slot moving east at 10 m/s (0.5 s steps)


def test_candidates_turned_away_from_the_slot_course_are_dropped():
    traj = ends([0.0, 80.0, -89.0, 100.0, 180.0, -135.0])
    keep = np.ones(6, dtype=bool)
    kept = cost.heading_window(traj, EAST, keep, np.full(6, 200.0), np.radians(90.0))
    assert kept.tolist() == [True, True, True, False, False, False]


def test_the_window_gives_way_when_only_a_turn_away_is_safest():
    traj = ends([0.0, 180.0])
    kept = cost.heading_window(traj, EAST, np.ones(2, dtype=bool), np.array([40.0, 120.0]), np.radians(90.0))
    assert kept.tolist() == [True, True]  # the hazard forces the turn: both stay, J chooses


def test_pruned_candidates_stay_pruned_and_an_empty_window_widens_to_the_least_offset():
    # none kept ends within 90 deg: the window widens to the least offset kept (170 deg),
    # plus the slack (none here, 15 deg below)
    traj = ends([0.0, 180.0, 170.0])
    keep = np.array([False, True, True])
    assert cost.heading_window(traj, EAST, keep, np.full(3, 200.0), np.radians(90.0)).tolist() == [False, False, True]
    assert cost.heading_window(traj, EAST, keep, np.full(3, 200.0), np.radians(90.0), np.radians(15.0)).tolist() == [False, True, True]
    assert not cost.heading_window(traj, EAST, np.zeros(3, dtype=bool), np.full(3, 200.0), np.radians(90.0)).any()


def test_the_window_holds_against_a_safer_candidate_when_its_own_is_clear_enough():
    # f2 60 m inside, 120 m outside: with `clear` 50 m the window holds, with none it gives way
    traj = ends([0.0, 180.0])
    safety = np.array([60.0, 120.0])
    assert cost.heading_window(traj, EAST, np.ones(2, dtype=bool), safety, np.radians(90.0), 0.0, 50.0).tolist() == [True, False]
    assert cost.heading_window(traj, EAST, np.ones(2, dtype=bool), safety, np.radians(90.0)).tolist() == [True, True]
    near = np.array([40.0, 120.0])  # below 50 m inside: the hazard decides
    assert cost.heading_window(traj, EAST, np.ones(2, dtype=bool), near, np.radians(90.0), 0.0, 50.0).tolist() == [True, True]


@pytest.mark.parametrize("step", [0.0, 0.3])
def test_a_slot_that_does_not_move_has_no_course_and_no_window(step):
    traj = ends([0.0, 180.0])
    still = np.array([[0.0, 0.0], [step, 0.0]])
    assert cost.heading_window(traj, still, np.ones(2, dtype=bool), np.full(2, 200.0), np.radians(90.0)).all()


def test_test_one_seed_29_keeps_its_formation_without_the_loop(tmp_path):
    """Follower 1 starts across the leader's bow from its slot (E 188 m) and, without the
    window, turned 701 deg one way over the run: 1 loop, E_open 45.7 m (measured while the
    leader on its route still aimed past circles; since then the window-off run does not
    loop here, and seed 57 shows what the window prevents). With it, it crosses over in an S."""
    sc = scenario_io.load(TEST_ONE, ["run.seed=29"])
    on = run_memory(sc, tmp_path)
    assert on["collisions"] == [] and all(v["reached_goal"] for v in on["vessels"].values())
    assert sum(v["loops"] for v in on["vessels"].values()) == 0
    assert all(v["E_open"]["mean"] < 10.0 for v in on["vessels"].values() if v["role"] == "follower")


def test_without_the_window_seed_48s_follower_turns_round(tmp_path):
    """What the window prevents: with it off, a follower of Test one turns a full circle
    (measured on seed 57 until the eased helm: follower 1 411 deg one way in its first 50 s,
    then follower 2 418 deg; since the eased helm seed 57 no longer loops without the window,
    but 13 seeds of 1-100 do, seed 48's follower 1 among them, and seed 34 collides); with it
    on (the test below) no follower loops."""
    sc = scenario_io.load(TEST_ONE, ["run.seed=48", "controller.heading_window_deg=180"])
    off = run_memory(sc, tmp_path)
    assert sum(v["loops"] for v in off["vessels"].values() if v["role"] == "follower") >= 1


@pytest.mark.parametrize("seed", [23, 48, 57])
def test_test_one_fields_where_followers_circled_without_the_window(tmp_path, seed):
    """Test one seeds whose followers turned a full circle with the window off (measured:
    seed 23 follower 2, 392 deg; seed 48 follower 2, 424 deg and E_open 232 m; seed 57
    follower 1, 411 deg): with it, no follower loops and every vessel arrives."""
    result = run_memory(scenario_io.load(TEST_ONE, [f"run.seed={seed}"]), tmp_path)
    assert result["collisions"] == [] and all(v["reached_goal"] for v in result["vessels"].values())
    assert [v["loops"] for v in result["vessels"].values() if v["role"] == "follower"] == [0, 0]


@pytest.mark.parametrize("seed", [9, 18, 37, 56, 68, 86])
def test_test_one_starts_where_a_follower_went_round_before_the_eased_helm(tmp_path, seed):
    """Seeds whose follower, starting on the far side of the leader from its slot, turned a
    full circle at the start: 9, 37, 56 and 86 with the window judged at the end heading
    alone, 18 and 68 with the eased helm but that window (docs/results.md, "Easing the helm
    and the window followed round"). Now no follower loops, every vessel arrives, and each
    follower's open-water E is under 15 m (measured: at most 3.7 m, seed 86; 11.8 m
    before the waits of the fourteenth round)."""
    result = run_memory(scenario_io.load(TEST_ONE, [f"run.seed={seed}"]), tmp_path)
    assert result["collisions"] == [] and all(v["reached_goal"] for v in result["vessels"].values())
    followers = [v for v in result["vessels"].values() if v["role"] == "follower"]
    assert [v["loops"] for v in followers] == [0, 0]
    assert all(v["E_open"] and v["E_open"]["mean"] < 15.0 for v in followers)

"""Scenario outcomes: collisions, goals, clearance, formation error, reproducibility."""

import pytest

PAPER = ["paper-test-1", "paper-test-2", "paper-test-3"]
OWN = ["four-followers", "head-on", "dense-field", "wide-slots"]


def assert_safe_and_arrived(result: dict) -> None:
    assert result["completed"]
    assert result["collisions"] == [], result["collisions"]
    for vid, v in result["vessels"].items():
        assert v["reached_goal"], f"{vid} did not reach its end area"
        assert v["min_clearance"] >= 3.0, f"{vid} came within {v['min_clearance']} m of an obstacle"
    # hulls are 7.02 m long: centres closer than that would be a collision
    assert result["min_separation"] > 7.02


@pytest.mark.parametrize("name", PAPER)
def test_paper_tests_are_safe_and_reach_their_goals(run_scenario, name):
    result, _ = run_scenario(name)
    assert_safe_and_arrived(result)


def test_test_one_keeps_formation_in_open_water(run_scenario):
    # paper Fig. 7g: E below 10 m in open water
    result, _ = run_scenario("paper-test-1")
    for vid in ("follower1", "follower2"):
        e_open = result["vessels"][vid]["E_open"]
        assert e_open is not None and e_open["ticks"] >= 20, f"{vid}: no open-water stretch"
        assert e_open["mean"] < 10.0, f"{vid}: open-water formation error {e_open['mean']} m"


def test_test_one_takes_about_as_long_as_the_paper(run_scenario):
    # the paper's formation arrives at 281 s; a run far from that is a different controller
    result, _ = run_scenario("paper-test-1")
    assert 230.0 <= result["vessels"]["leader"]["time_to_goal"] <= 330.0


@pytest.mark.parametrize("name", OWN)
def test_untuned_scenarios_are_safe_and_reach_their_goals(run_scenario, name):
    result, _ = run_scenario(name)
    assert_safe_and_arrived(result)


def test_same_scenario_and_seed_repeat_byte_for_byte(run_scenario):
    from fleet.config import scenario as scenario_io
    from fleet.tools.launcher import run_memory

    from ..conftest import ROOT

    first, first_dir = run_scenario("paper-test-2")
    second_dir = first_dir.parent / "again"
    run_memory(scenario_io.load(ROOT / "scenarios" / "paper-test-2.toml"), second_dir)
    assert (first_dir / "timeseries.csv").read_bytes() == (second_dir / "timeseries.csv").read_bytes()


def test_another_seed_gives_another_field(run_scenario):
    a, a_dir = run_scenario("paper-test-1")
    b, b_dir = run_scenario("paper-test-1", "run.seed=8")
    assert (a_dir / "timeseries.csv").read_bytes() != (b_dir / "timeseries.csv").read_bytes()
    assert_safe_and_arrived(b)


@pytest.mark.parametrize(
    ("name", "bound"),
    [("paper-test-2", 25.0), ("head-on", 15.0), ("wide-slots", 10.0), ("four-followers", 10.0), ("fleet-10", 10.0), ("fleet-30", 10.0)],
)
def test_formation_is_kept_in_open_water_beyond_test_one(run_scenario, name, bound):
    # issue 10: before slot tracking, Test two's follower 2 had E_open 136 m, wide-slots'
    # follower 1 65 m (measured 21.1, 4.3 m after; bounds leave room for other seeds' noise).
    # Four-followers' rear rank since the wait that pays (fourteenth round): 3.4 / 4.2 m,
    # 36.7 / 119.8 m before it. The scaling files since the leader's formation window
    # (fifteenth round): fleet-10's worst 13.2 -> 5.7 m, fleet-30's 30.5 -> 1.7 m. Head-on's
    # follower 2 since the sub-target's hazard counts over 0.7 of d_r (sixteenth round):
    # 22.5 -> 7.3 m (its open water is the stretch before the first field, 30-38 s).
    # Every follower must have open water to be judged in: a run with none would pass unjudged.
    result, _ = run_scenario(name)
    for vid, v in result["vessels"].items():
        if v["role"] == "follower":
            assert v.get("E_open"), f"{vid}: no open-water tick to judge the formation by"
            assert v["E_open"]["mean"] < bound, f"{vid}: open-water formation error {v['E_open']['mean']} m"


def loops_in_open_water(run_dir, vessel: str, d_r: float = 200.0) -> list[tuple[float, float]]:
    """(start, end) s of every full circle a vessel turned with no obstacle within d_r at
    some tick of it: a loop no hazard forced. "It" is the shortest stretch of the one-way
    turn (`metrics.turns`, which joins turns across short straights) over which the heading
    goes round 360 deg: a turn before or after the circle proper does not count."""
    import csv

    import numpy as np

    from fleet.core.metrics import LOOP, turns

    with open(run_dir / "timeseries.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["vessel"] == vessel]
    psi = [float(r["psi_deg"]) for r in rows]
    free = [float(r["D"]) >= d_r for r in rows]
    out = []
    for a, b, sweep in turns(psi):
        if abs(sweep) < LOOP:
            continue
        heading = np.sign(sweep) * np.degrees(np.unwrap(np.radians(psi[a : b + 1])))  # rising, one way
        i, j = shortest_circle(heading)
        if any(free[a + i : a + j + 1]):
            out.append((float(rows[a + i]["t"]), float(rows[a + j]["t"])))
    return out


def shortest_circle(heading) -> tuple[int, int]:
    """The shortest (i, j) with heading[j] - heading[i] >= 360 deg (heading turns one way)."""
    best, i = (0, len(heading) - 1), 0
    for j in range(len(heading)):
        while i < j and heading[j] - heading[i + 1] >= 360.0:
            i += 1
        if heading[j] - heading[i] >= 360.0 and j - i < best[1] - best[0]:
            best = (i, j)
    return best


@pytest.mark.parametrize("name", ["paper-test-1", "paper-test-2", "paper-test-3", "head-on", "wide-slots"])
def test_followers_do_not_loop(run_scenario, name):
    # issue 10: followers turned full circles in open water (483 deg in Test two, 784 deg
    # in Test three); a loop is allowed only while an obstacle within d_r forces it (Test
    # two's follower 2 turns one while DO1 crosses it at 45-70 s)
    result, run_dir = run_scenario(name)
    for vid, v in result["vessels"].items():
        if v["role"] == "follower":
            assert loops_in_open_water(run_dir, vid) == [], f"{vid} turned a full circle in open water"


def test_test_three_followers_take_the_leaders_gap(run_scenario):
    # issue 10: follower 1 missed the gap and arrived at 379 s (paper 261 s); measured 225 s
    result, _ = run_scenario("paper-test-3")
    assert max(v["time_to_goal"] for v in result["vessels"].values()) <= 290.0


def test_fleet_thirty_reaches_every_goal(run_scenario):
    # issue 10: 23 of 30 arrived in 400 s (open-water E 65-85 m), 29 of 30 with the leader's
    # wait budget; with the leader's route all 30 (measured: last at 375 s)
    result, _ = run_scenario("fleet-30")
    assert_safe_and_arrived(result)


def test_fleet_ten_reaches_every_goal(run_scenario):
    # issue 10: with eq. 17's k d cos(beta), f08 (280 m, priority 8) was sent 1716 m astern
    # in the field and did not arrive in 400 s; with the line at the fleet's smallest
    # spacing every vessel arrives (measured: last at 355 s, least clearance 28 m; with the
    # leader's route last at 292 s, least clearance 22 m)
    result, _ = run_scenario("fleet-10")
    assert_safe_and_arrived(result)


def test_test_one_in_a_field_that_used_to_wedge_the_fleet(run_scenario):
    # issue 10: with this field the greedy leader squeezed through a 20 m gap at 1 m/s for
    # 100 s and its followers wedged behind it (goals 1/3 in 400 s); the leader's route
    # keeps to roomy water (docs/paper-notes.md, "The leader's route")
    result, _ = run_scenario("paper-test-1", "run.seed=4")
    assert_safe_and_arrived(result)


# Written after the controller (scenarios/untuned/, docs/results.md, "Scenarios written after
# the controller"): only those that met issue 10's outcome when first run. Measured: narrow
# channel E_open 1.9 / 5.9 m; formation change in a field while a target ship crosses
# 4.4 / 2.7 m; seven vessels 2.8-13.3 m. None loops. Head-on traffic since the seventh
# round (its follower 2's circle gone with the leader's route aim): 9.4 / 7.2 m. Crossing
# traffic since the fourteenth round (the tighter wait): 5.7 / 7.9 m over 122 ticks; and
# concave-bay, its loop gone with the window that follows the slot's turn: 2.1 / 2.8 m over
# 105 ticks. (Five-echelon, 3.6-8.4 m, has 18 open-water ticks only.)
UNTUNED_PASSING = [
    "untuned/narrow-channel",
    "untuned/change-in-avoidance",
    "untuned/seven-v",
    "untuned/head-on-traffic",
    "untuned/crossing-traffic",
    "untuned/concave-bay",
]


@pytest.mark.parametrize("name", UNTUNED_PASSING)
def test_scenarios_written_after_the_controller_meet_the_outcome(run_scenario, name):
    result, _ = run_scenario(name)
    assert_safe_and_arrived(result)
    for vid, v in result["vessels"].items():
        if v["role"] != "follower":
            continue
        assert v["loops"] == 0, f"{vid} turned {v['loops']} full circle(s)"
        assert v["E_open"] is not None and v["E_open"]["ticks"] >= 20, f"{vid}: no open-water stretch"
        assert v["E_open"]["mean"] < 15.0, f"{vid}: open-water formation error {v['E_open']['mean']} m"

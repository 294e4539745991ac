"""The sub-target moves smoothly (issue 10, item 2): from one tick to the next, no further
than the leader's own motion plus `controller.pd.target_slew` m/s (`vessel_agent.subtarget`).

Before the bound, 4-15 % of a follower's ticks in the paper tests moved its sub-target more
than 20 m beyond the leader's motion, up to 124 m in one tick (Test three), and 150 m in
Test one with seed 5, whose follower 1 then turned a full circle at the start. The one jump
the bound lets through, a switch to or from the leader's wake behind land, must show as one
(the sub-target on the leader's past track at one end of it), and be rare: since the helm
can be eased (twelfth round) Test one seed 5's follower 2 takes the wake round a circle at
145 s, two switches of 38 and 67 m."""

import csv

import numpy as np
import pytest

from fleet.core.params import PD
from vessel_agent.route import off_route

# the leader's motion here is its true one, the bound's is the follower's estimate of it
# (its report, one tick old, moved on along its plan): a metre apart at most in these runs
ESTIMATE = 1.0


WAKE = 5.0  # m: a sub-target this near the leader's past track is on its wake (the follower's view of it)


def jumps(run_dir, follower: str, leader: str, until: float) -> tuple[np.ndarray, np.ndarray]:
    """How far the follower's sub-target moved each tick beyond the leader's motion, m, up to
    time `until` (after the leader's arrival the end slot is the target: no bound); and, per
    tick, whether the sub-target at either end of it lay on the leader's past track (its wake
    behind land: switching to or from it is a choice of route, which the bound lets through,
    `vessel_agent.subtarget`)."""
    rows = list(csv.DictReader(open(run_dir / "timeseries.csv")))
    track = {v: np.array([[float(r["t"]), float(r["x"]), float(r["y"]), float(r["target_x"]), float(r["target_y"])] for r in rows if r["vessel"] == v]) for v in (follower, leader)}
    f, lead = track[follower], track[leader]
    keep = f[:, 0] <= until
    moved = np.diff(f[keep, 3:5], axis=0) - np.diff(lead[keep, 1:3], axis=0)
    on = np.array([off_route(lead[: i + 1, 1:3], f[i, 3:5]) <= WAKE for i in range(int(keep.sum()))])
    return np.hypot(moved[:, 0], moved[:, 1]), on[:-1] | on[1:]


@pytest.mark.parametrize("name, overrides", [("paper-test-1", ()), ("paper-test-1", ("run.seed=5",)), ("paper-test-2", ()), ("paper-test-3", ())])
def test_no_sub_target_jumps_further_than_the_leader_plus_the_slew(run_scenario, name, overrides):
    result, run_dir = run_scenario(name, *overrides)
    leader = next(k for k, v in result["vessels"].items() if v["role"] == "leader")
    until = result["vessels"][leader]["time_to_goal"]
    bound = PD().target_slew * 1.0 + ESTIMATE  # control_interval = 1 s in these scenarios
    for vid, v in result["vessels"].items():
        if v["role"] == "follower":
            d, wake = jumps(run_dir, vid, leader, until)
            big = d > bound
            assert len(d) > 100 and (wake[big]).all(), f"{vid}: a jump of {d[big & ~wake].max():.1f} m"
            assert big.sum() <= 4, f"{vid}: {big.sum()} switches to or from the wake"  # a choice of route, not a flicker


def test_test_one_seed_five_starts_without_a_loop(run_scenario):
    # its follower 1 turned a full circle at the start while its sub-target swung 100-150 m
    # a tick between the leader's two plans round an obstacle (the loop of docs/results.md)
    result, _ = run_scenario("paper-test-1", "run.seed=5")
    assert [v["loops"] for v in result["vessels"].values()] == [0, 0, 0]

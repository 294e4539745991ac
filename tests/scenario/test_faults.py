"""Communication and process faults (issue 4), over the in-memory bus: outcomes asserted."""

import pytest

from .test_outcomes import assert_safe_and_arrived

KILL_F2 = 'faults=[{vessel="follower2", kind="kill", at=100.0}]'
PAUSE_F1 = 'faults=[{vessel="follower1", kind="pause", at=80.0, duration=20.0}]'
# follower1 frozen for 120 s (30 s of wall clock at 4x realtime) just as it runs ahead of
# follower2 into the field: its hull winds down in follower2's path
CUT_F1 = 'faults=[{vessel="follower1", kind="pause", at=80.0, duration=120.0}]'
RESTART_F1 = 'faults=[{vessel="follower1", kind="restart", at=80.0, duration=20.0}]'
PARTITION_F2 = 'comms.partitions=[{vessels=["follower2"], start=60.0, end=100.0}]'
BURSTS = "comms.burst={enter=0.1, leave=0.3, loss_in_burst=0.9}"
LINK_LOSS = 'comms.links=[{from="leader", to="follower2", loss=0.8}]'


def events(result: dict, kind: str) -> list[dict]:
    return [e for e in result["events"] if e["kind"] == kind]


def test_thirty_percent_loss_and_half_a_second_latency(run_scenario):
    result, _ = run_scenario("paper-test-1", "comms.loss=0.3", "comms.latency=0.5")
    assert_safe_and_arrived(result)
    comms = result["comms"]
    # six links, each losing about 30 % of its reports
    assert 0.25 < comms["dropped"] / comms["sent"] < 0.35
    assert comms["latency_mean"] == pytest.approx(0.5)
    assert len(comms["links"]) == 6


def test_a_partitioned_follower_is_cut_off_for_forty_seconds(run_scenario):
    result, _ = run_scenario("paper-test-1", PARTITION_F2)
    assert_safe_and_arrived(result)
    link = result["comms"]["links"]
    # 40 ticks of reports from follower2, and 40 to it from each peer, are lost
    assert link["follower2->leader"]["dropped"] == 40 and link["leader->follower2"]["dropped"] == 40
    assert link["follower1->leader"]["dropped"] == 0
    # meanwhile it knew its peers only from old plans and radar
    assert result["vessels"]["follower2"]["peer_knowledge"].get("stale", 0) + result["vessels"]["follower2"]["peer_knowledge"].get("contact", 0) >= 40


def test_a_killed_follower_drifts_and_the_others_finish(run_scenario):
    result, _ = run_scenario("paper-test-1", KILL_F2)
    assert result["collisions"] == []
    assert [e["t"] for e in events(result, "fault")] == [100.0]
    assert events(result, "agent_lost")[0]["vessel"] == "follower2"
    assert result["vessels"]["leader"]["reached_goal"] and result["vessels"]["follower1"]["reached_goal"]
    assert not result["vessels"]["follower2"]["reached_goal"]
    # the leader stops waiting for it: its thrust limit follows follower1 alone
    assert result["vessels"]["leader"]["time_to_goal"] < 320.0


def test_a_paused_follower_rejoins(run_scenario):
    result, _ = run_scenario("paper-test-1", PAUSE_F1)
    assert_safe_and_arrived(result)
    assert [e["fault"] for e in events(result, "fault")] == ["pause", "resume"]
    assert result["vessels"]["follower1"]["rejoins"] == 1


def test_survivors_pass_the_hull_of_a_follower_cut_off_for_120_s(run_scenario):
    # Before: follower2 ran up to the slowing hull, predicted at constant velocity, stopped
    # 17 m off pointing at it, and held the leader back (eq. 19): goals 0/3 at t = 400 s.
    result, _ = run_scenario("paper-test-1", CUT_F1)
    assert_safe_and_arrived(result)
    assert result["vessels"]["follower1"]["rejoins"] == 1
    # heard again after the cut: 80 ticks before it, and more than 100 of the 160-odd after
    assert result["comms"]["links"]["follower1->leader"]["delivered"] > 80 + 100


def test_a_restarted_follower_rejoins_from_the_simulated_state(run_scenario):
    result, _ = run_scenario("paper-test-1", RESTART_F1)
    assert_safe_and_arrived(result)
    assert [e["fault"] for e in events(result, "fault")] == ["restart", "rejoin"]


@pytest.mark.parametrize("at", [50.0, 100.0, 150.0])
def test_leader_failover(run_scenario, at):
    # issue 10: killed inside the field (t = 50 or 100 s) the survivors used to circle its
    # hull; the new leader now plans its route from where it is (measured: goals at
    # 310-326 s, no collision)
    result, _ = run_scenario("paper-test-1", f'faults=[{{vessel="leader", kind="kill", at={at}}}]')
    assert result["collisions"] == []
    change = events(result, "leader_change")
    assert change and change[0]["vessel"] == "follower1"  # priority 1
    assert change[0]["t"] - at <= 3.0
    assert result["vessels"]["follower1"]["reached_goal"] and result["vessels"]["follower2"]["reached_goal"]


def test_burst_loss(run_scenario):
    result, _ = run_scenario("paper-test-1", BURSTS)
    assert_safe_and_arrived(result)
    comms = result["comms"]
    # stationary share of bad ticks: enter / (enter + leave) = 0.25; loss 0.9 there
    assert 0.12 < comms["dropped"] / comms["sent"] < 0.33


def test_per_link_loss(run_scenario):
    result, _ = run_scenario("paper-test-1", LINK_LOSS)
    assert_safe_and_arrived(result)
    links = result["comms"]["links"]
    assert 0.7 < links["leader->follower2"]["dropped"] / links["leader->follower2"]["sent"] < 0.9
    assert links["leader->follower1"]["dropped"] == 0


@pytest.mark.parametrize("fault", [PAUSE_F1, "comms.loss=0.3"])
def test_fault_runs_repeat_exactly(run_scenario, tmp_path, fault):
    from fleet.config import scenario as scenario_io
    from fleet.tools.launcher import run_memory

    from ..conftest import ROOT

    _, first = run_scenario("paper-test-1", fault)
    run_memory(scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml", [fault]), tmp_path / "again")
    assert (first / "timeseries.csv").read_bytes() == (tmp_path / "again" / "timeseries.csv").read_bytes()

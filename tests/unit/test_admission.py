"""The simulator's admission of commands and obstacle reports, and the launcher's fault plan, on scripted inputs."""

import numpy as np

from fleet.config import scenario as scenario_io
from fleet.core.params import Fault
from fleet.tools.fault_plan import FaultPlan
from fleet.wire.messages import Command, Obstacles
from world_sim import obstacles
from world_sim.admission import Admission

from ..conftest import ROOT

SC = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml")
LIVE = {"leader", "follower1", "follower2"}


def command(sender: str = "leader", k: int = 3, delta: float = 0.1, n: float = 3000.0) -> Command:
    return Command(sender=sender, k=k, t=float(k), delta=delta, n=n, target=np.zeros(2), T=0.0)


def admission() -> Admission:
    return Admission(SC, obstacles.build(SC), "obstacle-gen")


def test_a_command_within_limits_from_its_live_owner_for_the_tick_is_taken():
    a = admission()
    assert a.command(command(), 3, LIVE, None) and not a.rejected


def test_commands_are_turned_away_by_reason():
    a = admission()
    max_delta = SC.vessel("leader").model.max_delta  # 30 deg = 0.5236 rad
    cases = {
        "command_unknown_vessel": (command("ghost"), LIVE, None),
        "command_not_live": (command("follower2"), {"leader"}, None),
        "command_stale": (command(k=2), LIVE, None),
        "command_early": (command(k=4), LIVE, None),
        "command_duplicate": (command(), LIVE, command()),
        "command_out_of_limits": (command(n=20100.0), LIVE, None),
    }
    for reason, (cmd, live, newest) in cases.items():
        assert a.command_fault(cmd, 3, live, newest) == reason
    assert a.command_fault(command(delta=max_delta + 1e-6), 3, LIVE, None) == "command_out_of_limits"
    astern = a.models[command().sender].astern_rpm  # astern is allowed to the model's astern_rpm (`vessel_agent.escape`)
    assert a.command_fault(command(n=-astern), 3, LIVE, None) is None
    assert a.command_fault(command(n=-astern - 1.0), 3, LIVE, None) == "command_out_of_limits"


def test_a_report_unlike_the_true_field_is_one_episode():
    a = admission()
    field = a.field
    real = Obstacles(sender="obstacle-gen", k=0, t=0.0, ids=field.ids, circles=field.at(0.0))
    empty = Obstacles(sender="obstacle-gen", k=1, t=1.0, ids=(), circles=np.zeros((0, 5)))
    assert a.obstacles(real, 0.0) and not a.mismatch_began(0)
    for k in (1, 2, 3):
        assert a.obstacles(Obstacles(sender="obstacle-gen", k=k, t=float(k), ids=(), circles=np.zeros((0, 5))), float(k))
    assert [a.mismatch_began(k) for k in (1, 2, 3, 4)] == [True, False, False, False]
    assert a.rejected["obstacles_mismatch"] == 3
    assert not a.obstacles(Obstacles(sender="intruder", k=5, t=5.0, ids=empty.ids, circles=empty.circles), 5.0)
    assert a.rejected["obstacles_sender"] == 1


def test_the_fault_plan_plays_only_the_scenarios_faults_once_when_the_clock_is_there():
    plan = FaultPlan((Fault("follower1", "pause", 80.0, 20.0),), interval=1.0)
    plan.hear_tick("world-sim", 79.0)
    assert plan.admit("intruder", 80.0, {"vessel": "follower1", "fault": "pause"}) is None
    assert plan.admit("world-sim", 80.0, {"vessel": "leader", "fault": "kill"}) is None
    assert plan.admit("world-sim", 80.0, {"vessel": "follower1", "fault": "pause"}) == ("follower1", "pause")
    # announced again while it takes effect (a first announcement may be lost): played once, not counted
    assert plan.admit("world-sim", 80.0, {"vessel": "follower1", "fault": "pause"}) is None
    assert plan.admit("world-sim", 90.0, {"vessel": "follower1", "fault": "pause"}) is None  # not at its time: counted
    plan.hear_tick("intruder", 99.0)  # a forged clock moves nothing
    assert plan.admit("world-sim", 100.0, {"vessel": "follower1", "fault": "resume"}) is None
    plan.hear_tick("world-sim", 99.0)
    assert plan.admit("world-sim", 100.0, {"vessel": "follower1", "fault": "resume"}) == ("follower1", "resume")
    assert plan.admit("world-sim", 100.0, {"vessel": "follower1", "fault": "resume"}) is None
    assert plan.rejected == {"fault_sender": 1, "fault_unplanned": 2, "fault_time": 1}

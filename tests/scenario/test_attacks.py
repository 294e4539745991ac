"""Forged messages on the in-memory bus (issue 11): none changes the outcome, each is counted.

A test node sits on the run's hub as another peer would. Delivery on the in-memory bus is
synchronous, so what it publishes on hearing tick k reaches every node before tick k's
states: each forgery comes first, the worst case for the receivers.
"""

from collections.abc import Callable

import numpy as np
import pytest

from fleet.config import scenario as scenario_io
from fleet.tools import cli
from fleet.tools.launcher import run_memory
from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus

from ..conftest import ROOT

SHORT = ("run.duration=30.0",)  # 31 ticks (0 to 30 s) of paper Test one
FORGED = range(10, 31)  # the ticks on which the intruder forges (21 of them)


def run(tmp_path, name: str, forge: Callable[[MemoryBus, messages.Keys, messages.Tick], None] | None = None, *overrides: str) -> tuple[dict, bytes]:
    sc = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml", list(SHORT + overrides))
    hub = Hub()
    if forge is not None:
        intruder = MemoryBus(hub, "intruder")
        keys = messages.Keys(sc.run.name)

        def on_tick(tick: messages.Tick) -> None:
            if tick.sender == "world-sim" and tick.k in FORGED and not tick.done:
                forge(intruder, keys, tick)

        intruder.subscribe(keys.clock, messages.Tick, on_tick)
    out = tmp_path / name
    result = run_memory(sc, out, hub=hub)
    return result, (out / "timeseries.csv").read_bytes()


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory) -> bytes:
    return run(tmp_path_factory.mktemp("clean"), "clean")[1]


def dropped(result: dict, node: str, kind: str) -> int:
    """How many messages of `kind` `node` dropped, whichever check (wire or simulator) caught them."""
    return sum(result["rejected"].get(node, {}).get(kind, {}).values())


def command(sender: str, tick: messages.Tick, **kw) -> messages.Command:
    return messages.Command(sender=sender, k=kw.pop("k", tick.k), t=tick.t, target=np.zeros(2), T=0.0, **({"delta": 0.0, "n": 2000.0} | kw))


def test_a_forged_command_out_of_limits_is_rejected(tmp_path, undisturbed):
    def forge(bus, keys, tick):
        bus.publish(keys.command("leader"), command("leader", tick, n=20100.0))
        bus.publish(keys.command("follower1"), command("follower1", tick, delta=1.2))

    result, series = run(tmp_path, "limits", forge)
    assert series == undisturbed
    assert dropped(result, "world-sim", "command") == 2 * len(FORGED)
    assert result["collisions"] == []


def test_a_command_for_another_vessel_or_tick_is_rejected(tmp_path, undisturbed):
    def forge(bus, keys, tick):
        bus.publish(keys.command("follower1"), command("leader", tick))  # the key's vessel is not the sender
        bus.publish(keys.command("ghost"), command("ghost", tick))  # no such vessel
        bus.publish(keys.command("leader"), command("leader", tick, k=tick.k - 1))  # a tick already closed
        bus.publish(keys.command("leader"), command("leader", tick, k=tick.k + 1))  # one not yet open

    result, series = run(tmp_path, "owner", forge)
    assert series == undisturbed
    n = len(FORGED)
    assert dropped(result, "world-sim", "command") == 4 * n  # each of the four, by the wire or the simulator


def test_a_forged_done_tick_ends_nothing(tmp_path, undisturbed):
    def forge(bus, keys, tick):
        bus.publish(keys.clock, messages.Tick(sender="intruder", k=tick.k, t=tick.t, done=True))

    result, series = run(tmp_path, "done", forge)
    assert series == undisturbed
    assert result["completed"] and result["sim_time"] == pytest.approx(30.0)
    # every node drops them (the wire's sender check; the nodes' own check stands behind it)
    for node in ("world-sim", "obstacle-gen", "vessel-agent:leader", "vessel-agent:follower1", "vessel-agent:follower2"):
        assert dropped(result, node, "clock") + dropped(result, node, "tick") == len(FORGED), node


def test_a_forged_fault_event_is_not_played(tmp_path, undisturbed):
    def forge(bus, keys, tick):
        kill = {"vessel": "leader", "fault": "kill", "duration": 0.0}
        bus.publish(keys.events, messages.Event(sender="world-sim", t=tick.t, kind="fault", data=kill))  # the simulator's name
        bus.publish(keys.events, messages.Event(sender="intruder", t=tick.t, kind="fault", data=kill))

    result, series = run(tmp_path, "fault", forge)
    assert series == undisturbed
    assert not [e for e in result["events"] if e["kind"] in ("fault", "agent_lost")]
    assert result["rejected"]["launcher"] == {"fault": {"sender": len(FORGED), "unplanned": len(FORGED)}}
    assert dropped(result, "world-sim", "events") + dropped(result, "world-sim", "event") == len(FORGED)  # the stranger's


def test_forged_empty_obstacle_reports_from_a_stranger_are_dropped(tmp_path, undisturbed):
    def forge(bus, keys, tick):
        bus.publish(keys.obstacles, messages.Obstacles(sender="intruder", k=tick.k, t=tick.t, ids=(), circles=np.zeros((0, 5))))

    result, series = run(tmp_path, "obstacles", forge)
    assert series == undisturbed
    for node in ("world-sim", "vessel-agent:leader", "vessel-agent:follower1", "vessel-agent:follower2"):
        assert dropped(result, node, "obstacles") == len(FORGED), node


def test_forged_empty_obstacle_reports_in_the_generators_name_change_no_truth(tmp_path):
    """Until links are authenticated the agents may sense the forgery; the truth is the simulator's own."""
    from fleet.core import geometry
    from world_sim import obstacles

    def forge(bus, keys, tick):
        bus.publish(keys.obstacles, messages.Obstacles(sender="obstacle-gen", k=tick.k, t=tick.t, ids=(), circles=np.zeros((0, 5))))

    result, _ = run(tmp_path, "claimed", forge)
    assert result["rejected"]["world-sim"]["obstacles"]["mismatch"] == len(FORGED)
    mismatch = [e for e in result["events"] if e["kind"] == "obstacles_mismatch"]
    assert [e["t"] for e in mismatch] == [float(FORGED[0])]  # t = k s (control interval 1 s)  # once for the whole episode
    sc = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml", list(SHORT))
    circles = obstacles.build(sc).at(0.0)[:, :3]
    lines = (tmp_path / "claimed" / "timeseries.csv").read_text().splitlines()[1:]
    for line in lines:
        cells = line.split(",")
        true_d = min(float(geometry.clearance(np.array([float(cells[2]), float(cells[3])]), circles)[0]), sc.controller.safety_range)
        assert float(cells[11]) == pytest.approx(true_d, abs=1e-5)  # D against the real field, forged reports or not


def rows_to(series: bytes, t_end: float) -> bytes:
    """The header and every row before t_end."""
    lines = series.split(b"\n")
    return b"\n".join([lines[0]] + [ln for ln in lines[1:] if ln and float(ln.split(b",")[0]) < t_end - 1e-9]) + b"\n"


def test_ctrl_c_leaves_every_row_so_far_and_partial_metrics(tmp_path, undisturbed):
    def forge(bus, keys, tick):
        if tick.k == 20:
            raise KeyboardInterrupt  # in the simulator's thread, as Ctrl-C would be

    with pytest.raises(KeyboardInterrupt):
        run(tmp_path, "ctrl-c", forge)
    out = tmp_path / "ctrl-c"
    assert (out / "timeseries.csv").read_bytes() == rows_to(undisturbed, 20.0)
    metrics = __import__("json").loads((out / "metrics.json").read_text())
    assert metrics["completed"] is False and metrics["reason"] == "interrupted (SIGINT)"
    assert metrics["sim_time"] == pytest.approx(20.0)
    assert cli.main(["report", str(out)]) == 0


def test_an_agent_crash_leaves_partial_metrics(tmp_path, monkeypatch, undisturbed):
    from vessel_agent import node

    decide = node.Agent.decide

    def crashing(self, k):
        if self.id == "follower2" and k == 20:
            raise ValueError("a bug in the controller")
        decide(self, k)

    monkeypatch.setattr(node.Agent, "decide", crashing)
    with pytest.raises(RuntimeError, match="a node failed"):
        run(tmp_path, "crash")
    out = tmp_path / "crash"
    metrics = __import__("json").loads((out / "metrics.json").read_text())
    assert metrics["completed"] is False and "a bug in the controller" in metrics["reason"]
    assert [e["vessel"] for e in metrics["events"] if e["kind"] == "agent_lost"] == ["follower2"]
    assert (out / "timeseries.csv").read_bytes().startswith(rows_to(undisturbed, 20.0))
    assert metrics["sim_time"] == pytest.approx(30.0)  # the others sailed on to the end
    assert cli.main(["report", str(out)]) == 0

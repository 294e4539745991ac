"""What a lockstep tick waits for, whatever the wall clock and the tokens do: an agent's
owed peer reports (`vessel_agent.node.Agent.ready`), its resend of what it published, and
the simulator's doubt about a token that drops without a fault (`world_sim.barrier`)."""

import numpy as np

from fleet.core.model import initial_state
from fleet.core.params import Controller, Run, Scenario, Slot, Vessel, VesselModel
from fleet.core.report import Report
from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus
from fleet.wire.inbox import Liveliness
from vessel_agent.node import Agent
from world_sim.barrier import Barrier
from world_sim.sim_node import radar
from world_sim.world import World

P, C = VesselModel(), Controller()
VESSELS = (
    Vessel("L", "leader", (0.0, 0.0), 0.0, P, goal=(1000.0, 0.0)),
    Vessel("F", "follower", (-40.0, 0.0), 0.0, P, slot=Slot(40.0, 0.0, 1)),
    Vessel("G", "follower", (-40.0, 40.0), 0.0, P, slot=Slot(40.0, 40.0, 2)),
)
SCENARIO = Scenario(Run(), ((-500.0, 1500.0), (-500.0, 500.0)), P, C, VESSELS)


def report(sender: str, k: int) -> Report:
    plan = np.column_stack([np.linspace(0.0, 100.0, 21), np.zeros(21)])
    return Report(sender=sender, k=k, t=0.5 * k, role="leader" if sender == "L" else "follower", x=0.0, y=0.0,
                  course=0.0, speed=5.0, n=3000.0, arrived=False, plan=plan, plan_step=0.5)


def inputs(agent: Agent, k: int, alive: tuple[str, ...] = ("F", "G", "L")) -> None:
    """Tick k's clock, state and obstacles, as the simulator and the generator send them."""
    agent.take(messages.Tick(sender="world-sim", k=k, t=0.5 * k, alive=alive))
    agent.take(messages.State(sender="world-sim", k=k, t=0.5 * k, vessel="F", x=initial_state(-40.0, 0.0, 0.0)))
    agent.take(messages.Obstacles(sender="obstacle-gen", k=k, t=0.5 * k, ids=(), circles=np.zeros((0, 5))))


def agent_after_tick_zero(peer_wait: float = 10.0) -> tuple[Agent, list[tuple[str, bytes]]]:
    hub = Hub()
    seen: list[tuple[str, bytes]] = []
    hub.subs.append(("fleet/test/**", lambda key, payload: seen.append((key, payload)), MemoryBus(hub, "wire"), False))
    agent = Agent(MemoryBus(hub, "vessel-agent:F"), SCENARIO, "F", "test", peer_wait=peer_wait)
    for peer in ("L", "G"):
        agent.take(Liveliness(role="agent", name=peer, alive=True))
    inputs(agent, 0)
    assert agent.ready(0)
    agent.decide(0)
    agent.forget(0)
    inputs(agent, 1)
    return agent, seen


def test_tick_one_waits_for_every_owed_report_even_from_a_peer_whose_token_is_not_seen():
    agent, _ = agent_after_tick_zero()
    agent.take(report("L", 0))
    agent.take(Liveliness(role="agent", name="G", alive=False))  # a link flickered: G's token is gone here
    assert not agent.ready(1)  # G is alive at ticks 0 and 1 by the simulator's list: its report is owed
    agent.take(report("G", 0))
    assert agent.ready(1)
    assert agent.counters["late_peers"] == 0


def test_a_peer_gone_for_peer_wait_without_its_report_is_decided_without():
    agent, _ = agent_after_tick_zero(peer_wait=0.0)
    agent.take(report("L", 0))
    agent.take(Liveliness(role="agent", name="G", alive=False))
    assert not agent.ready(1)  # starts the wait
    assert agent.ready(1)  # gone for longer than peer_wait (0 s): dead, decided without
    assert agent.counters["late_peers"] == 1


def test_a_peer_whose_token_is_there_is_waited_for_past_peer_wait():
    agent, _ = agent_after_tick_zero(peer_wait=0.0)
    agent.take(report("L", 0))
    assert not agent.ready(1) and not agent.ready(1)
    assert agent.counters["late_peers"] == 0


def test_a_peer_not_alive_at_both_ticks_is_not_waited_for():
    agent, _ = agent_after_tick_zero()
    agent.take(report("L", 0))
    inputs(agent, 1, alive=("F", "L"))  # G left the barrier before tick 1
    assert agent.ready(1)


def test_hearing_a_decided_tick_again_republishes_the_same_bytes():
    agent, seen = agent_after_tick_zero()
    agent.take(report("L", 0)), agent.take(report("G", 0))
    agent.decide(1)
    agent.forget(1)
    published = [(key, payload) for key, payload in seen if "/vessel/F/" in key]
    assert [key.rsplit("/", 1)[1] for key, _ in published] == ["report", "command", "report", "command"]
    del seen[:]
    agent.take(messages.Tick(sender="world-sim", k=1, t=0.5, alive=("F", "G", "L")))  # the simulator's resend
    again = sorted(seen)
    assert again == sorted(published[:1] + published[2:])  # the reports of ticks 0 and 1, the command of 1
    assert agent.counters["resends"] == 1


def test_a_token_that_drops_without_a_fault_is_in_doubt_until_the_grace_is_over():
    now = [0.0]
    barrier = Barrier(30.0, clock=lambda: now[0])
    barrier.alive |= {"a", "b"}
    assert not barrier.down("a", at_once=False)
    assert "a" in barrier.alive  # still waited for
    now[0] = barrier.grace
    assert barrier.confirm() == []
    assert not barrier.up("a")  # back in time: it was never lost
    assert barrier.alive == {"a", "b"} and not barrier.doubtful
    barrier.down("a", at_once=False)
    now[0] += barrier.grace + 0.1
    assert barrier.confirm() == ["a"] and barrier.alive == {"b"}
    assert barrier.up("a")  # back after it was lost
    assert barrier.down("b", at_once=True) and barrier.alive == {"a"}  # a fault: at once


def test_radar_gives_every_vessel_its_contacts_bit_for_bit():
    world = World(SCENARIO)
    world.states[:, 3] = (5.0, 0.05, 7.0)  # surge: one vessel nearly stopped (course is then its heading)
    world.states[:, 4] = (0.3, 0.0, -0.2)
    world.states[2, :2] = (5000.0, 5000.0)  # out of range of both others
    for vessel, (ids, rows) in zip(world.ids, radar(world)):
        want_ids, want_rows = world.contacts(vessel)
        assert ids == want_ids
        assert rows.shape == want_rows.shape and rows.tobytes() == want_rows.tobytes()


def test_auto_never_makes_a_mesh_above_ten_vessels_and_an_explicit_one_is_warned_of():
    from dataclasses import replace

    from fleet.tools import topology

    big = replace(SCENARIO, vessels=VESSELS + tuple(
        Vessel(f"f{i}", "follower", (-40.0 * i, 80.0), 0.0, P, slot=Slot(40.0 * i, 0.0, i)) for i in range(3, 12)))
    assert topology.resolve(topology.parse("auto"), big).text == "router"
    assert topology.resolve(topology.parse("auto"), SCENARIO).text == "peer"
    assert "12 vessels" in topology.mesh_warning(topology.parse("peer"), big)
    assert topology.mesh_warning(topology.parse("peer"), SCENARIO) is None
    assert topology.mesh_warning(topology.parse("router"), big) is None


def test_hearing_a_tick_again_while_waiting_on_it_republishes_the_report_a_peer_may_lack():
    """Two agents each waiting on the other's lost report of k-1 would wait for ever: the
    simulator's resend of tick k has the waiting one republish its own report of k-1."""
    agent, seen = agent_after_tick_zero()  # decided tick 0, tick 1's inputs in
    published = [(key, payload) for key, payload in seen if "/vessel/F/" in key]
    assert [key.rsplit("/", 1)[1] for key, _ in published] == ["report", "command"]
    agent.take(report("L", 0))
    assert not agent.ready(1)  # G's report of tick 0 is owed (lost on its way, say)
    del seen[:]
    agent.take(messages.Tick(sender="world-sim", k=1, t=0.5, alive=("F", "G", "L")))  # the resend of tick 1
    assert sorted(seen) == sorted(published) and agent.counters["resends"] == 1
    assert not agent.ready(1)  # still waiting for G, which now has F's report


def test_a_start_that_times_out_on_links_says_who_does_not_hear_whom():
    from types import SimpleNamespace

    from world_sim.sim_node import linked, unheard

    sim = SimpleNamespace(alive={"F", "G", "L"}, obstacle_gen_alive=True, hears={"F": {"G", "L", "obstacle-gen"}, "G": {"L"}, "L": {"F", "G", "obstacle-gen"}})
    assert unheard(sim, ("F", "G", "L")) == ["G does not hear F", "G does not hear obstacle-gen"]
    assert [v for v in ("F", "G", "L") if linked(sim, v)] == ["L"]  # F is not heard by G

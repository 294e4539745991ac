"""The simulator's lockstep barrier on scripted inputs and a scripted clock."""

import threading

import numpy as np
import pytest

from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus
from fleet.wire.messages import Command, Obstacles
from tests.unit.test_lockstep_wait import SCENARIO
from world_sim.barrier import Barrier
from world_sim.sim_node import Simulator, wait_unheard

STEP = 0.125  # s of scripted wall time each poll takes (exact in binary, so times add up)


def command(vessel: str, k: int) -> Command:
    return Command(sender=vessel, k=k, t=k * 0.5, delta=0.0, n=0.0, target=np.zeros(2), T=0.0)


def obstacles(k: int) -> Obstacles:
    return Obstacles(sender="obstacle-gen", k=k, t=k * 0.5, ids=(), circles=np.zeros((0, 5)))


class Script:
    """A clock that each poll moves on by STEP, and what arrives at which poll."""

    def __init__(self, arrivals: dict[int, list], alive: tuple[str, ...], step_timeout: float) -> None:
        self.now, self.polls, self.arrivals = 0.0, 0, arrivals
        self.barrier = Barrier(step_timeout, clock=lambda: self.now)
        self.barrier.alive |= set(alive)
        self.resent: list[tuple[float, set[str]]] = []
        self.generator_alive = True

    def poll(self) -> None:
        self.polls += 1
        self.now += STEP
        for item in self.arrivals.get(self.polls, []):
            item() if callable(item) else self.barrier.take(item)

    def collect(self, k: int, deadline: float | None = None) -> tuple[dict[str, Command], Obstacles]:
        return self.barrier.collect(
            k, self.poll, lambda owed: self.resent.append((self.now, set(owed))), lambda: self.generator_alive, deadline
        )


def scripted(arrivals: dict[int, list], alive: tuple[str, ...] = ("a", "b"), step_timeout: float = 30.0) -> Script:
    return Script(arrivals, alive, step_timeout)


def test_tick_closes_once_the_obstacles_and_every_live_agents_command_are_in():
    s = scripted({1: [command("a", 3)], 2: [obstacles(3), command("b", 2)], 4: [command("b", 3)]})
    cmds, obs = s.collect(3)
    assert sorted(cmds) == ["a", "b"] and all(c.k == 3 for c in cmds.values())
    assert obs.k == 3
    assert s.polls == 4  # b's command of tick 2 did not count for tick 3
    assert s.resent == []


def test_a_late_agent_gets_its_tick_again_at_doubling_intervals():
    # b answers at poll 30 (3.75 s): resent at 0.5 s, then 1 s and 2 s later, to b only
    s = scripted({1: [obstacles(0), command("a", 0)], 30: [command("b", 0)]})
    s.collect(0)
    assert [owed for _, owed in s.resent] == [{"b"}, {"b"}, {"b"}]
    assert [t for t, _ in s.resent] == [0.5, 1.5, 3.5]
    assert s.barrier.resends == 3


def test_resends_of_one_tick_are_at_most_the_cap_apart():
    s = scripted({1: [obstacles(0), command("a", 0)], 160: [command("b", 0)]})  # 20 s
    s.collect(0)
    times = [t for t, _ in s.resent]
    assert times[:4] == [0.5, 1.5, 3.5, 7.5]
    assert {b - a for a, b in zip(times[3:], times[4:])} == {4.0}  # RESEND_CAP


def test_a_run_of_slow_ticks_is_not_resent_every_half_second():
    """Ticks that usually take 1 s (a large fleet): the first resend waits for 3 of them."""
    s = scripted({})
    for k in range(40):  # every tick answered after 8 polls (1 s)
        s.arrivals = {s.polls + 1: [obstacles(k), command("a", k)], s.polls + 8: [command("b", k)]}
        s.collect(k)
    assert s.barrier.usual == pytest.approx(1.0, abs=0.02)
    assert len(s.resent) == 4  # only while the usual tick was being learnt: the first four ticks
    s.resent.clear()
    start = s.now
    s.arrivals = {s.polls + 1: [obstacles(40), command("a", 40)], s.polls + 40: [command("b", 40)]}  # 5 s
    s.collect(40)
    assert [round(t - start, 3) for t, _ in s.resent] == [3.0]
    assert s.barrier.usual == pytest.approx(1.4, abs=0.02)  # the slow tick counts too


def test_an_agent_whose_token_drops_is_not_waited_for():
    s = scripted({})
    s.arrivals = {1: [obstacles(0), command("a", 0)], 3: [lambda: s.barrier.alive.discard("b")]}
    cmds, _ = s.collect(0)
    assert list(cmds) == ["a"] and s.polls == 3


def test_an_agent_silent_past_the_step_timeout_is_dropped_for_good():
    s = scripted({1: [obstacles(0), command("a", 0)]}, step_timeout=1.0)
    cmds, _ = s.collect(0)
    assert list(cmds) == ["a"]
    assert s.now == 1.0  # 8 polls of 0.125 s
    assert s.barrier.alive == {"a"}
    s.arrivals = {s.polls + 1: [obstacles(1), command("a", 1)]}
    assert list(s.collect(1)[0]) == ["a"]  # tick 1 waits for a only


def test_a_rejoining_agent_is_waited_for_even_without_a_token():
    s = scripted({1: [obstacles(0), command("a", 0)], 5: [command("b", 0)]}, alive=("a",))
    s.barrier.rejoining.add("b")
    cmds, _ = s.collect(0)
    assert sorted(cmds) == ["a", "b"] and s.polls == 5
    assert s.barrier.rejoining == set()


def test_no_obstacle_report_with_the_generator_gone_is_an_error():
    s = scripted({1: [command("a", 0), command("b", 0)]}, step_timeout=0.5)
    s.generator_alive = False
    with pytest.raises(RuntimeError, match="obstacle generator is gone"):
        s.collect(0)


def test_realtime_takes_what_came_by_the_deadline_and_drops_no_one():
    s = scripted({1: [obstacles(0), command("a", 0), command("b", 0)]})
    cmds, _ = s.collect(0, deadline=0.375)
    assert sorted(cmds) == ["a", "b"]
    assert s.now == 0.375  # every answer was in at once, yet the tick runs to its deadline
    s.arrivals = {s.polls + 1: [obstacles(1), command("a", 1)]}
    cmds, _ = s.collect(1, deadline=0.75)
    assert list(cmds) == ["a"] and s.barrier.alive == {"a", "b"} and s.resent == []


def test_taking_a_tick_drops_older_obstacle_reports():
    b = Barrier(30.0)
    for k in (1, 2, 3):
        b.take(obstacles(k))
    assert b.pop(2).k == 2
    assert list(b.obstacles) == [3]


def test_a_fault_moves_the_clock_on_only_once_no_agent_hears_the_faulted_one():
    """Over Zenoh each peer drops a frozen one when its own lease runs out: the simulator
    waits until every live agent has said so (`world_sim.sim_node.wait_unheard`)."""
    sim = Simulator(MemoryBus(Hub(), "world-sim"), SCENARIO, "test", None)
    sim.barrier.alive = {"L", "F", "G"}
    sim.hears = {"L": {"F", "G", "obstacle-gen"}, "G": {"F", "L", "obstacle-gen"}}
    assert not wait_unheard(sim, "F", timeout=0.2)  # both still hear it: given up on, and logged
    sim.hears["L"] = {"G", "obstacle-gen"}
    later = threading.Timer(0.3, lambda: sim.inbox.put(messages.Links(vessel="G", hears=frozenset({"L", "obstacle-gen"}))))
    later.start()
    assert wait_unheard(sim, "F", timeout=5.0)  # G's announcement, once it came, let the clock go
    later.join()
    assert sim.hears["G"] == {"L", "obstacle-gen"}

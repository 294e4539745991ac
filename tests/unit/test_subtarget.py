"""A follower's sub-target between ticks (`vessel_agent.subtarget`): the filtered hazard,
the PD gate's hysteresis and the slew bound."""

from __future__ import annotations

import math

from vessel_agent import subtarget
from vessel_agent.subtarget import Memory


def test_the_hazard_falls_at_once_and_rises_at_the_release_rate() -> None:
    b, mem = [], Memory()
    for t, raw in enumerate([1.0, 0.2, 1.0, 1.0, 1.0, 0.5, 1.0]):
        value = subtarget.hazard(raw, mem, float(t), release=0.25)
        b.append(value)
        mem = Memory(hazard=value, t=float(t))
    assert b == [1.0, 0.2, 0.45, 0.7, 0.95, 0.5, 0.75]


def test_the_pd_gate_has_hysteresis() -> None:
    on = True
    seen = []
    for b in [1.0, 0.89, 0.91, 0.94, 0.96, 0.92, 0.89]:
        on = subtarget.gate(b, Memory(pd_on=on), threshold=0.9, band=0.05)
        seen.append(on)
    assert seen == [True, False, False, False, True, True, False]


def test_the_sub_target_moves_with_the_leader_plus_at_most_the_slew() -> None:
    mem = Memory(target=(100.0, 0.0), leader=(0.0, 0.0), leader_id="L", t=0.0)
    # the leader moved 5 m east; the raw target jumped 80 m north: 10 m/s for 0.5 s of it
    aim = subtarget.slew((105.0, 80.0), (5.0, 0.0), "L", mem, 0.5, rate=10.0)
    assert math.isclose(aim[0], 105.0) and math.isclose(aim[1], 5.0)
    # within the bound the raw target stands
    assert subtarget.slew((106.0, 3.0), (5.0, 0.0), "L", mem, 0.5, rate=10.0) == (106.0, 3.0)


def test_a_new_leader_or_a_first_tick_takes_the_target_as_it_is() -> None:
    mem = Memory(target=(100.0, 0.0), leader=(0.0, 0.0), leader_id="L", t=0.0)
    assert subtarget.slew((500.0, 500.0), (0.0, 0.0), "F1", mem, 0.5, rate=10.0) == (500.0, 500.0)
    assert subtarget.slew((500.0, 500.0), (0.0, 0.0), "L", Memory(), 0.5, rate=10.0) == (500.0, 500.0)

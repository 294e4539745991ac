"""The comms fault layer (`fleet.wire.faults.FaultLayer`) against hand-derived outcomes.

Each report's five uniforms come from `np.random.default_rng([seed, 2, src, dst, k]).random(5)`
(src, dst: the vessels' indices in the scenario): u[0] decides independent loss, u[2] steps
the Gilbert-Elliott chain, u[3] decides loss inside a burst, u[1] and u[4] feed Box-Muller.
For seed 7 and the link A (index 0) -> B (index 1) these are, typed from that stream:

    k = 0: 0.4706 0.1383 0.1707 0.5062 0.1187
    k = 1: 0.6841 0.3832 0.7266 0.0161 0.1865
    k = 2: 0.8797 0.4159 0.7489 0.7749 0.6579
    k = 3: 0.0974 0.2696 0.9722 0.0998 0.9200
    k = 4: 0.3831 0.6250 0.2957 0.7563 0.1272
    k = 5: 0.3346 0.5294 0.4300 0.0642 0.3369
"""

import math

import numpy as np
import pytest

from fleet.core.params import Burst, Comms, Link, Partition
from fleet.wire.faults import FaultLayer

IDS = ("A", "B", "C")
SEED = 7


def layer(receiver: str = "B", seed: int = SEED, **comms) -> FaultLayer:
    return FaultLayer(Comms(**comms), seed, receiver, IDS)


def delivered(fl: FaultLayer, sender: str, ticks, dt: float = 1.0) -> list[bool]:
    return [fl.fate(sender, k, k * dt).delivered for k in ticks]


def test_the_draws_are_the_documented_stream():
    u = np.random.default_rng([SEED, 2, 0, 1, 1]).random(5)
    np.testing.assert_allclose(u, [0.6841, 0.3832, 0.7266, 0.0161, 0.1865], atol=5e-5)


def test_half_loss_drops_the_ticks_whose_first_draw_is_below_one_half():
    # u[0] = 0.4706 0.6841 0.8797 0.0974 0.3831 0.3346 against loss 0.5
    assert delivered(layer(loss=0.5), "A", range(6)) == [False, True, True, False, False, False]
    # loss 0.35: only 0.0974 and 0.3346 fall below it
    assert delivered(layer(loss=0.35), "A", range(6)) == [True, True, True, False, True, False]


def test_outcomes_repeat_for_a_seed_and_ignore_the_order_of_arrival():
    forward = delivered(layer(loss=0.5), "A", range(200))
    fl = layer(loss=0.5)
    backward = [fl.fate("A", k, float(k)).delivered for k in reversed(range(200))][::-1]
    assert forward == backward == delivered(layer(loss=0.5), "A", range(200))


def test_seed_and_link_each_change_the_stream():
    base = delivered(layer(loss=0.5), "A", range(200))
    assert delivered(layer(loss=0.5, seed=SEED + 1), "A", range(200)) != base
    assert delivered(layer(loss=0.5), "C", range(200)) != base  # C -> B, another link
    assert delivered(layer("C", loss=0.5), "A", range(200)) != base  # A -> C, another link


def test_no_loss_delivers_everything_and_full_loss_drops_everything():
    fl = layer(loss=0.0)
    assert all(delivered(fl, "A", range(500)))
    assert fl.summary()["A->B"] == {"sent": 500, "delivered": 500, "dropped": 0, "latency_mean": 0.0}
    # u is drawn from [0, 1), so u < 1.0 always: every report is lost
    fl = layer(loss=1.0)
    fates = [fl.fate("A", k, float(k)) for k in range(500)]
    assert not any(f.delivered for f in fates)
    assert all(f.arrival == math.inf for f in fates)
    assert fl.summary()["A->B"]["dropped"] == 500


def test_partition_drops_exactly_the_ticks_inside_its_window():
    part = Partition(("C",), 10.0, 20.0)
    # C hears nothing in [10, 20): ticks 10..19 (t = k * 1 s); t = 20 is outside (end open)
    to_c = delivered(layer("C", partitions=(part,)), "A", range(30))
    assert [k for k in range(30) if not to_c[k]] == list(range(10, 20))
    # ... and is heard by no one
    from_c = layer("B", partitions=(part,))
    assert [k for k, ok in enumerate(delivered(from_c, "C", range(30))) if not ok] == list(range(10, 20))
    # 30 sent, 10 dropped, 20 delivered
    assert from_c.summary()["C->B"] == {"sent": 30, "delivered": 20, "dropped": 10, "latency_mean": 0.0}
    # A -> B involves no partitioned vessel
    assert all(delivered(layer("B", partitions=(part,)), "A", range(30)))


def test_partition_window_is_in_simulation_time_not_ticks():
    # with 0.5 s ticks, [10, 20) s holds ticks 20..39
    fl = layer("C", partitions=(Partition(("C",), 10.0, 20.0),))
    lost = [k for k, ok in enumerate(delivered(fl, "A", range(60), dt=0.5)) if not ok]
    assert lost == list(range(20, 40))


def test_latency_delays_visibility_by_exactly_l():
    fl = layer(latency=2.5)
    for k in range(20):
        fate = fl.fate("A", k, 3.0 * k)
        # sent at 3k s, visible from 3k + 2.5 s
        assert (fate.delivered, fate.delay, fate.arrival) == (True, 2.5, 3.0 * k + 2.5)
    assert fl.summary()["A->B"]["latency_mean"] == 2.5


def test_jitter_is_box_muller_on_the_links_draws():
    fl = layer(latency=1.0, jitter=0.5)
    fate = fl.fate("A", 1, 10.0)
    # k = 1: sqrt(-2 ln 0.38318) * cos(2 pi * 0.18654) = 1.38508 * 0.38828 = 0.53780
    # delay = 1.0 + 0.5 * 0.53780 = 1.26890 s
    assert fate.delay == pytest.approx(1.26890, abs=1e-5)
    assert fate.arrival == pytest.approx(11.26890, abs=1e-5)


def test_jitter_is_clipped_at_zero_delay():
    # k = 2: sqrt(-2 ln 0.41588) * cos(2 pi * 0.65792) = 1.32473 * (-0.54676) = -0.72431
    # 0.2 + 0.5 * (-0.72431) = -0.162 s is clipped to 0: visible when sent
    fate = layer(latency=0.2, jitter=0.5).fate("A", 2, 4.0)
    assert (fate.delay, fate.arrival) == (0.0, 4.0)
    # 0.5 + 0.5 * (-0.72431) = 0.13784 s stays
    assert layer(latency=0.5, jitter=0.5).fate("A", 2, 4.0).delay == pytest.approx(0.13784, abs=1e-5)


def test_gilbert_elliott_chain_at_its_extremes():
    # A bad chain stays bad while u >= leave; a good one turns bad when u < enter (u in [0, 1)).
    # enter = 1, leave = 0: bad from k = 0 on and never leaves
    stuck = layer(burst=Burst(enter=1.0, leave=0.0, loss_in_burst=1.0))
    assert not any(delivered(stuck, "A", range(10)))
    # enter = 1, leave = 1: flips every tick, bad at k = 0, good at 1, bad at 2, ...
    flip = layer(burst=Burst(enter=1.0, leave=1.0, loss_in_burst=1.0))
    assert delivered(flip, "A", range(10)) == [False, True] * 5


def test_gilbert_elliott_loss_in_burst_uses_the_fourth_draw():
    # always bad; lost when u[3] < 0.5: u[3] = 0.5062 0.0161 0.7749 0.0998 0.7563 0.0642
    fl = layer(burst=Burst(enter=1.0, leave=0.0, loss_in_burst=0.5))
    assert delivered(fl, "A", range(6)) == [True, False, True, False, True, False]


def test_gilbert_elliott_chain_ignores_the_order_of_arrival():
    burst = Burst(enter=0.1, leave=0.3, loss_in_burst=1.0)
    forward = delivered(layer(burst=burst), "A", range(300))
    fl = layer(burst=burst)
    backward = [fl.fate("A", k, float(k)).delivered for k in reversed(range(300))][::-1]
    assert backward == forward


def test_gilbert_elliott_long_run_loss_is_its_stationary_probability():
    # P(g->b) = 0.1, P(b->g) = 0.3: stationary P(bad) = 0.1 / (0.1 + 0.3) = 0.25, all lost
    # while bad, so the long-run loss rate is 0.25.
    # Tolerance: a binomial sd over N = 10000 would be sqrt(0.25 * 0.75 / 10000) = 0.00433,
    # but the chain's ticks are correlated with lag-1 coefficient 1 - 0.1 - 0.3 = 0.6, which
    # inflates the variance of the mean by (1 + 0.6) / (1 - 0.6) = 4: sd = 2 * 0.00433 = 0.00866.
    # Four of those: 0.0346.
    n = 10_000
    sd = math.sqrt(0.25 * 0.75 / n) * math.sqrt((1 + 0.6) / (1 - 0.6))
    assert sd == pytest.approx(0.00866, abs=1e-5)
    lost = 1.0 - np.mean(delivered(layer(burst=Burst(enter=0.1, leave=0.3, loss_in_burst=1.0)), "A", range(n)))
    assert abs(lost - 0.25) < 4.0 * sd


def test_per_link_override_beats_the_global_value():
    comms = dict(loss=1.0, latency=1.0, links=(Link("A", "B", loss=0.0, latency=3.0),))
    fl = layer("B", **comms)
    fates = [fl.fate("A", k, float(k)) for k in range(50)]
    # A -> B: loss 0 and latency 3 from the link
    assert all(f.delivered and f.delay == 3.0 for f in fates)
    # C -> B: the global loss 1
    assert not any(delivered(fl, "C", range(50)))
    # the link is directed: A -> C keeps the global loss 1
    assert not any(delivered(layer("C", **comms), "A", range(50)))


def test_override_of_one_field_keeps_the_other_defaults():
    # the link sets latency only: loss 0.5 stays global, so the pattern is the one above
    fl = layer("B", loss=0.5, latency=1.0, links=(Link("A", "B", latency=3.0),))
    fates = [fl.fate("A", k, float(k)) for k in range(6)]
    assert [f.delivered for f in fates] == [False, True, True, False, False, False]
    assert [f.delay for f in fates if f.delivered] == [3.0, 3.0]
    # another sender to B: the global latency 1.0
    assert {f.delay for f in (fl.fate("C", k, float(k)) for k in range(40)) if f.delivered} == {1.0}

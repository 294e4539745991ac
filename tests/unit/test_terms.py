"""Each cost term and clearance source on a tiny hand-made batch, against numbers worked by hand."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.core.model import PSI, U, V, X, Y, initial_state
from fleet.core.params import Controller, VesselModel, Weights
from vessel_agent import cas, terms

P = VesselModel()
TIMES = np.array([0.0, 1.0])


def batch(ends: list[tuple[float, ...]], **extra) -> terms.Context:
    """K candidates that start at the origin and end at (x, y, psi, u, v): rollouts (K, 2, 9)."""
    rollouts = np.zeros((len(ends), 2, 9))
    for k, end in enumerate(ends):
        rollouts[k, -1, [X, Y, PSI, U, V]] = end
    fields = {
        "rollouts": rollouts,
        "commands": np.zeros((len(ends), 2)),
        "times": TIMES,
        "obstacles": np.zeros((2, 0, 2)),
        "obstacle_radii": np.zeros(0),
        "peers": np.zeros((2, 0, 2)),
        "peer_radii": np.zeros(0),
        "aim": np.array([100.0, 0.0]),
        "own_radius": 2.0,
    } | extra
    return terms.Context(**fields)


# A ends at (10, 0), B at (0, 10): the two rollouts the clearance tests share
A_AND_B = [(10.0, 0.0, 0.0, 5.0, 0.0), (0.0, 10.0, math.pi / 2, 5.0, 0.0)]


def test_attainability_is_pi_minus_the_angle_to_the_aim():
    ctx = batch([(0.0, 0.0, 0.0, 5.0, 0.0), (0.0, 0.0, math.pi / 2, 5.0, 0.0), (0.0, 0.0, 0.0, 5.0, 5.0)])
    # aim straight ahead along +x: course 0 -> theta 0 -> pi; heading +y -> theta pi/2 -> pi/2;
    # heading 0 but drifting v = u = 5: course atan2(5, 5) = pi/4 -> pi - pi/4 = 3 pi/4
    assert_allclose(terms.Attainability().score(ctx), [math.pi, math.pi / 2, 3 * math.pi / 4])


def test_obstacle_clearance_is_the_least_edge_distance_capped_at_d_r():
    still = np.array([[30.0, 0.0], [30.0, 0.0]])  # centre (30, 0) at t = 0 and t = 1, radius 5
    ctx = batch(A_AND_B, obstacles=still[:, None, :], obstacle_radii=np.array([5.0]))
    # A: centre distances 30, 20 -> 20 - 5 radius - 2 own = 13
    # B: centre distances 30, hypot(30, 10) = 31.6 -> 30 - 7 = 23, capped at d_r = 20
    assert_allclose(terms.ObstacleClearance(20.0).measure(ctx), [13.0, 20.0])


def test_obstacle_clearance_meets_a_mover_where_it_will_be():
    mover = np.array([[10.0, 30.0], [10.0, 13.0]])  # radius 1, coming down x = 10
    still = np.array([[30.0, 0.0], [30.0, 0.0]])  # radius 5, as above
    ctx = batch(A_AND_B, obstacles=np.stack([still, mover], axis=1), obstacle_radii=np.array([5.0, 1.0]))
    # A at t = 1 sits at (10, 0), the mover at (10, 13): 13 - 1 - 2 = 10 < 13 from the still one
    # B at t = 1 sits at (0, 10): hypot(10, 3) = sqrt(109) -> sqrt(109) - 1 - 2 = 7.440
    assert_allclose(terms.ObstacleClearance(20.0).measure(ctx), [10.0, math.sqrt(109.0) - 3.0])


def test_peer_clearance_measures_the_true_distance_and_reads_it_scaled():
    peer = np.array([[0.0, 20.0], [0.0, 20.0]])  # a peer holding (0, 20), radius 3
    ctx = batch(A_AND_B, peers=peer[:, None, :], peer_radii=np.array([3.0]))
    source = terms.PeerClearance(d_r=200.0, peer_range=50.0)
    # A: centre distances 20, hypot(10, 20) = 22.4 -> 20 - 3 - 2 = 15; B: 20, 10 -> 10 - 5 = 5
    gap = source.measure(ctx)
    assert_allclose(gap, [15.0, 5.0])
    # f2 reads it times d_r / peer_range = 200 / 50 = 4: 60 and 20 (a peer at 50 m reads d_r)
    assert_allclose(source.read(gap), [60.0, 20.0])


def test_no_peers_leave_nothing_to_clear():
    # +inf, so that taking the least over the sources leaves the obstacles' do alone
    assert terms.PeerClearance(200.0, 50.0).measure(batch(A_AND_B)).tolist() == [math.inf, math.inf]


def test_safety_is_the_least_reading_of_every_source_capped_at_d_r():
    sources = (terms.ObstacleClearance(100.0), terms.PeerClearance(100.0, 50.0))
    gaps = {"obstacles": np.array([13.0, 90.0, 250.0]), "peers": np.array([15.0, 5.0, math.inf])}
    ctx = batch([(0.0,) * 5] * 3, clearance=gaps)
    # peers read x 100 / 50 = 2: 30, 10, inf; least with 13, 90, 250: 13, 10, 250;
    # capped at d_r = 100: 13, 10, 100
    assert_allclose(terms.Safety(100.0, sources).score(ctx), [13.0, 10.0, 100.0])


def test_stability_rewards_a_small_rudder():
    ctx = batch([(0.0,) * 5] * 3, commands=np.radians([[10.0, 0.0], [-20.0, 0.0], [0.0, 0.0]]))
    # 30 - |10| = 20 deg, 30 - |-20| = 10 deg, 30 - 0 = 30 deg
    assert_allclose(terms.Stability(math.radians(30.0)).score(ctx), np.radians([20.0, 10.0, 30.0]))


def test_rapidity_is_the_speed_over_ground_at_the_end():
    ctx = batch([(0.0, 0.0, 0.0, 3.0, 4.0), (0.0, 0.0, 0.0, 6.0, -8.0), (0.0,) * 5])
    # hypot(3, 4) = 5, hypot(6, -8) = 10, 0
    assert_allclose(terms.Rapidity().score(ctx), [5.0, 10.0, 0.0])


def test_pruning_holds_the_stop_distance_against_the_true_clearance():
    sources = (terms.ObstacleClearance(200.0), terms.PeerClearance(200.0, 50.0))
    gaps = {"obstacles": np.array([10.0, 30.0]), "peers": np.array([3.0, math.inf])}
    ctx = batch([(0.0, 0.0, 0.0, 2.0, 0.0), (0.0, 0.0, 0.0, 9.5, 0.0)], clearance=gaps)
    # stop distance V m11 / (2 d11) = V * 2530 / 1196.8: 2 m/s -> 4.23 m, 9.5 m/s -> 20.08 m;
    # true clearance min(10, 3) = 3 < 4.23: pruned; min(30, inf) = 30 >= 20.08: kept.
    # (f2's reading of the peer, 3 * 4 = 12 m, would have kept the first)
    assert terms.Pruning(P, sources).keep(ctx).tolist() == [False, True]


def test_measure_fills_the_clearance_of_every_source_by_name():
    still = np.array([[30.0, 0.0], [30.0, 0.0]])
    ctx = batch(A_AND_B, obstacles=still[:, None, :], obstacle_radii=np.array([5.0]))
    measured = terms.measure(ctx, (terms.ObstacleClearance(20.0), terms.PeerClearance(20.0, 50.0)))
    # the obstacle test's 13 and 20; no peers: inf; the context given stays as it was
    assert_allclose(measured.clearance["obstacles"], [13.0, 20.0])
    assert measured.clearance["peers"].tolist() == [math.inf, math.inf]
    assert ctx.clearance == {}


SCORES = {
    "attainability": np.array([3.0, 1.0]),
    "safety": np.array([50.0, 150.0]),
    "stability": np.array([0.5, 0.5]),
    "rapidity": np.array([9.0, 9.0]),
    "tracking": np.array([0.0, 0.0]),  # no reference (the leader): contributes nothing
}


def test_combine_weighs_each_term_by_its_name():
    keep = np.array([True, True])
    # A: 1 * 3/4 + 2 * 50/200 + 0.3 * 1/2 + 2 * 1/2 = 2.4 ; B: 1 * 1/4 + 2 * 3/4 + 0.15 + 1 = 2.9
    assert_allclose(terms.combine(SCORES, Weights(1.0, 2.0, 0.3, 2.0, 3.0), keep), [2.4, 2.9])
    # swap the first two weights by name: A: 2 * 3/4 + 1 * 1/4 + 1.15 = 2.9 ; B: 2 * 1/4 + 3/4 + 1.15 = 2.4
    swapped = Weights(attainability=2.0, safety=1.0, stability=0.3, rapidity=2.0)
    assert_allclose(terms.combine(SCORES, swapped, keep), [2.9, 2.4])


def test_combine_adds_in_one_order_whatever_the_order_of_the_scores():
    keep = np.array([True, True])
    backwards = dict(reversed(SCORES.items()))
    assert terms.combine(backwards, Weights(), keep).tobytes() == terms.combine(SCORES, Weights(), keep).tobytes()


def test_combine_refuses_a_term_without_a_weight():
    with pytest.raises(ValueError, match="do not match"):
        terms.combine({**SCORES, "comfort": np.zeros(2)}, Weights(), np.array([True, True]))


def test_the_objective_has_every_weighted_term_once():
    objective = terms.Objective.of(Controller(), P)
    assert terms.NAMES == ("attainability", "safety", "stability", "rapidity", "tracking", "colregs")
    # the COLREGs term is off by default, and then not even in the objective
    assert tuple(t.name for t in objective.terms) == terms.NAMES[:-1] and not objective.colregs
    assert tuple(s.name for s in objective.sources) == ("obstacles", "peers")
    on = terms.Objective.of(dataclasses.replace(Controller(), weights=Weights(colregs=1.0)), P)
    assert tuple(t.name for t in on.terms) == terms.NAMES and on.colregs


def test_combine_needs_the_colregs_score_only_when_it_weighs():
    keep = np.array([True, True])
    with pytest.raises(ValueError, match="do not match"):
        terms.combine(SCORES, Weights(colregs=1.0), keep)
    with_zero = terms.combine({**SCORES, "colregs": np.array([1.0, 0.0])}, Weights(), keep)
    assert with_zero.tobytes() == terms.combine(SCORES, Weights(), keep).tobytes()


def test_a_decision_reports_its_terms_by_name():
    state = initial_state(0.0, 0.0, 0.0)
    state[U], state[8] = 5.0, 2000.0
    d = cas.decide(state, (0.0, 2000.0), np.array([500.0, 0.0]), np.zeros((0, 5)), [], P, Controller(), 1.0)
    assert tuple(d.terms) == terms.NAMES[:-1]  # the COLREGs term is off
    # open water: nothing to clear, so f2 = d_r = 200 m and eq. 9 prunes nothing
    assert d.do == d.terms["safety"] == 200.0
    assert d.pruned == 0 and not d.fallback
    # f3 of the chosen command: 30 deg - |delta|
    assert d.terms["stability"] == pytest.approx(P.max_delta - abs(d.command[0]))

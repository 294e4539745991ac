"""The referee's formation measures (issue 10, item 6), against numbers worked out by hand."""

import numpy as np

from fleet.core import metrics


def test_in_formation_is_the_share_of_open_water_ticks_within_ten_metres():
    # 3 of 4 finite ticks have E <= 10 m (10.0 itself counts); the nan is no tick
    e_open = np.array([2.0, 10.0, 10.5, 7.0, np.nan])
    assert metrics.in_formation(e_open) == 0.75


def test_in_formation_is_none_without_open_water():
    assert metrics.in_formation(np.array([])) is None
    assert metrics.in_formation(np.array([np.nan])) is None


def test_a_straight_course_and_a_zig_zag_are_no_loop():
    assert metrics.loops(np.full(100, 90.0)) == 0
    # +-40 deg weaves for 400 ticks: every turn is 80 deg, whatever the sum of them
    zig = 40.0 * np.sign(np.sin(np.arange(400) * 0.3))
    assert metrics.loops(zig) == 0


def test_a_spiral_counts_one_loop_per_360_degrees():
    # 3 deg a tick for 250 ticks: 747 deg one way (wrapped to [-180, 180) as psi_deg is) -> 2
    psi = (np.arange(250) * 3.0 + 180.0) % 360.0 - 180.0
    assert metrics.loops(psi) == 2
    assert metrics.loops(-psi) == 2  # the other way round, the same


def test_a_weave_within_the_slack_does_not_split_a_turn():
    # left 200 deg, back 30 (< 45 slack), on to 400: one turn of 400 deg -> 1 loop
    up = np.arange(0.0, 201.0, 5.0)
    back = np.arange(195.0, 169.0, -5.0)
    on = np.arange(175.0, 401.0, 5.0)
    assert metrics.loops(np.concatenate([up, back, on])) == 1


def test_turning_back_past_the_slack_starts_a_new_turn():
    # left 200, back 60 (> 45): then on from 140 to 390 is a 250 deg turn -> none
    up = np.arange(0.0, 201.0, 5.0)
    back = np.arange(195.0, 139.0, -5.0)
    on = np.arange(145.0, 391.0, 5.0)
    assert metrics.loops(np.concatenate([up, back, on])) == 0


def test_left_180_then_right_360_is_one_loop():
    # heading 0 -> 180 -> -180: the second leg sweeps 360 deg one way
    psi = np.concatenate([np.arange(0.0, 181.0, 5.0), np.arange(175.0, -181.0, -5.0)])
    assert metrics.loops(psi) == 1


def test_last_arrival_is_the_latest_time_to_goal_or_none():
    assert metrics.last_arrival({"a": {"time_to_goal": 281.0}, "b": {"time_to_goal": 293.5}}) == 293.5
    assert metrics.last_arrival({"a": {"time_to_goal": 281.0}, "b": {"time_to_goal": None}}) is None
    assert metrics.last_arrival({}) is None


def test_turns_say_where_each_one_way_turn_starts_and_ends():
    # straight for 10 ticks, then 10 deg a tick left for 40 ticks (400 deg), then straight
    psi = np.concatenate([np.zeros(10), np.arange(1, 41) * 10.0, np.full(10, 400.0)])
    psi = (psi + 180.0) % 360.0 - 180.0
    full = [(a, b, round(sweep, 6)) for a, b, sweep in metrics.turns(psi) if sweep >= metrics.LOOP]
    assert full == [(0, 49, 400.0)]
    assert metrics.loops(psi) == 1


def test_a_formation_change_is_open_water_only_where_it_can_be_sailed():
    # Test two's exchange at 120 s (20 s in the scenario) takes 66 s at change_rate 3 m/s
    from pathlib import Path

    from fleet.config import scenario as scenario_io

    test_two = Path(__file__).resolve().parents[2] / "scenarios" / "paper-test-2.toml"
    sc = scenario_io.load(test_two)
    times = np.arange(0.0, 300.0, 1.0)
    changing = metrics.changing(sc, times)
    assert changing[120] and changing[185] and not changing[119]
    assert not changing[195]  # the first exchange is over; the second starts at 200 s
    paper = scenario_io.load(test_two, ['controller.formation="paper"'])
    assert metrics.changing(paper, times)[140] and not metrics.changing(paper, times)[141]
    # quiet water all along, the leader far from its goal: "track" judges the stretched change
    # (E follows its slot as it moves), the paper's 20 s exchange is left out
    quiet, far = np.full(300, 500.0), np.full(300, 1000.0)
    assert metrics.open_water(sc, times, quiet, far)[30:].all()
    assert not metrics.open_water(paper, times, quiet, far)[120:141].any() and metrics.open_water(paper, times, quiet, far)[141:200].all()


def test_stuck_is_twenty_seconds_below_a_metre_a_second_short_of_the_end_area():
    times = np.arange(0.0, 200.0, 1.0)
    speed = np.full(200, 8.0)
    speed[:10] = 0.0  # the start from rest: not stuck
    speed[50:75] = 0.8  # 25 s wedged: one stretch, 50-74 s
    speed[100:110] = 0.1  # 10 s slow: too short
    speed[120:145] = 1.2  # crawling, but over 1 m/s: not stuck
    speed[150:] = 0.0  # stopped at 150 s, never arrives: stuck to the end
    assert metrics.stuck(times, speed, None) == [{"from": 50.0, "to": 74.0}, {"from": 150.0, "to": 199.0}]
    # arrived at 150 s: stopping in the end area is no stuck
    assert metrics.stuck(times, speed, 150.0) == [{"from": 50.0, "to": 74.0}]
    assert metrics.stuck(times, np.full(200, 8.0), None) == []

"""Encounter evaluation (fleet/core/encounters.py): CPA between ticks, ranks at their thresholds,
compliance with rules 13-17 on hand-made tracks, and the pairs and counts of a whole run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fleet.config.scenario import ScenarioError, loads
from fleet.core import colregs, encounters
from fleet.core.encounters import CLEAR, COLLISION, ENCOUNTER, NEAR_MISS, TARGET, VESSEL, Track
from fleet.core.metrics import COLUMNS
from fleet.core.params import Evaluation

EV = Evaluation()
NORTH = math.pi / 2  # the project's frame: courses from +x, counter-clockwise
T = np.arange(0.0, 121.0)


def sail(
    name: str, start: tuple[float, float], legs: list[tuple[float, float, float]], kind: str = VESSEL, size: float = 3.5
) -> Track:
    """A track from (from_t, course rad, speed m/s) legs, each held from its time on: straight
    lines between ticks, as the evaluation reads them."""
    course = np.empty(len(T))
    speed = np.empty(len(T))
    for t0, c, v in legs:
        course[T >= t0], speed[T >= t0] = c, v
    vx, vy = speed * np.cos(course), speed * np.sin(course)
    x = start[0] + np.concatenate([[0.0], np.cumsum(vx[:-1])])
    y = start[1] + np.concatenate([[0.0], np.cumsum(vy[:-1])])
    return Track(name, kind, T, x, y, course, speed, size)


def target(start: tuple[float, float], course: float, speed: float) -> Track:
    return sail("TS1", start, [(0.0, course, speed)], kind=TARGET, size=20.0)


def starboard(deg: float) -> float:
    return NORTH - math.radians(deg)


# --- CPA and rank ------------------------------------------------------------------------


def test_cpa_between_ticks_matches_the_closed_form():
    # own north at 9 m/s from the origin; a target west at 8 m/s crossing 30 m ahead of the meeting point
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0)])
    ts = target((8.0 * 60.3, 9.0 * 60.3 + 30.0), math.pi, 8.0)
    t_cpa, d_cpa, _ = encounters.closest(own, ts)
    # closed form: relative position p = (482.4, 572.7), relative velocity w = (-8, -9)
    p, w = np.array([8.0 * 60.3, 9.0 * 60.3 + 30.0]), np.array([-8.0, -9.0])
    t_exact = -p @ w / (w @ w)
    assert t_cpa == pytest.approx(t_exact, abs=1e-9)
    assert d_cpa == pytest.approx(np.hypot(*(p + w * t_exact)), abs=1e-9)
    assert not float(t_cpa).is_integer()  # between ticks: the tick sampling alone would miss it


def test_cpa_of_parallel_tracks_is_their_spacing():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0)])
    other = sail("f1", (-120.0, 0.0), [(0.0, NORTH, 9.0)])
    assert encounters.closest(own, other)[1] == pytest.approx(120.0)


@pytest.mark.parametrize(
    ("clearance", "expected"),
    [
        (-0.01, COLLISION),
        (0.0, NEAR_MISS),
        (9.99, NEAR_MISS),
        (10.0, ENCOUNTER),
        (99.99, ENCOUNTER),
        (100.0, CLEAR),
        (400.0, CLEAR),
    ],
)
def test_rank_thresholds_are_edge_clearances_below_each_bound(clearance, expected):
    assert encounters.rank(clearance, EV) == expected


def test_rank_follows_the_scenario_thresholds():
    wide = Evaluation(encounter=300.0, near_miss=50.0, collision=5.0)
    assert [encounters.rank(c, wide) for c in (4.0, 5.0, 49.0, 50.0, 299.0, 300.0)] == [
        COLLISION, NEAR_MISS, NEAR_MISS, ENCOUNTER, ENCOUNTER, CLEAR,
    ]  # fmt: skip


def test_clearance_takes_off_both_sizes():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0)])
    ts = target((50.0, 1000.0), -NORTH, 8.0)  # reciprocal course, 50 m to starboard
    record = encounters.pair(own, ts, 500.0, EV)
    assert record["cpa"]["distance"] == pytest.approx(50.0)
    assert record["cpa"]["clearance"] == pytest.approx(50.0 - 3.5 - 20.0)
    assert record["rank"] == ENCOUNTER and record["situation"] == colregs.HEAD_ON
    assert record["detected"] == 30.0  # the first tick within 500 m: 1000 - 17 t <= 500 (centres 500.2 m at t = 29.4)


# --- compliance, head-on (rule 14) ----------------------------------------------------------

HEAD_ON_TS = ((0.0, 1000.0), -NORTH, 8.0)  # meets own at t = 58.8 s


def judged(own: Track, ts: Track) -> dict:
    record = encounters.pair(own, ts, 500.0, EV)
    assert record is not None and record["rank"] == ENCOUNTER, record  # each case is an encounter, no worse
    return record


def test_head_on_early_starboard_alteration_complies():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (35.0, starboard(20), 9.0), (50.0, NORTH, 9.0)])
    r = judged(own, target(*HEAD_ON_TS))
    assert r["situation"] == colregs.HEAD_ON and r["compliant"] is True, r


def test_head_on_alteration_to_port_does_not_comply():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (35.0, starboard(-20), 9.0), (50.0, NORTH, 9.0)])
    r = judged(own, target(*HEAD_ON_TS))
    assert r["compliant"] is False and "port" in r["why"]


def test_head_on_late_alteration_does_not_comply():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (51.0, starboard(70), 9.0)])
    r = judged(own, target(*HEAD_ON_TS))
    assert r["compliant"] is False and r["why"].startswith("late"), r


def test_head_on_slowing_down_is_not_the_alteration_rule_14_asks_for():
    ts = target((40.0, 1000.0), -NORTH, 8.0)  # passes 40 m to starboard whatever own does
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (35.0, NORTH, 3.0)])
    r = judged(own, ts)
    assert r["compliant"] is False and r["why"] == "no clear action before CPA"


# --- compliance, crossing: give-way (rules 15, 16) and stand-on (rule 17) -------------------

FROM_STARBOARD = ((480.0, 540.0), math.pi, 8.0)  # heading west, meets own at (0, 540) at t = 60
FROM_PORT = ((-480.0, 540.0), 0.0, 8.0)  # heading east, the same meeting


def test_give_way_early_starboard_turn_complies():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (25.0, starboard(30), 9.0), (40.0, NORTH, 9.0)])
    r = judged(own, target(*FROM_STARBOARD))
    assert r["situation"] == colregs.GIVE_WAY and r["compliant"] is True, r


def test_give_way_slowing_down_early_complies():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (25.0, NORTH, 6.0)])
    r = judged(own, target(*FROM_STARBOARD))
    assert r["compliant"] is True and r["why"].startswith("slow"), r


def test_give_way_speeding_up_to_cross_ahead_does_not_comply():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (25.0, NORTH, 12.0)])
    r = judged(own, target(*FROM_STARBOARD))
    assert r["compliant"] is False and "fast" in r["why"]


def test_crossing_ahead_is_told_from_crossing_astern():
    ts = target(*FROM_STARBOARD)
    ahead = sail("own", (0.0, 100.0), [(0.0, NORTH, 9.0)])  # reaches y = 540 at t = 49, the target 88 m off
    astern = sail("own", (0.0, -100.0), [(0.0, NORTH, 9.0)])  # reaches it at t = 71, the target past
    assert encounters.crossed_ahead(ahead, ts, 0) is True
    assert encounters.crossed_ahead(astern, ts, 0) is False


def test_give_way_crossing_ahead_after_a_starboard_turn_does_not_comply():
    # a token turn to starboard, back on course at once, then ahead of the target's bow
    own = sail("own", (0.0, 200.0), [(0.0, NORTH, 9.0), (16.0, starboard(20), 9.0), (18.0, NORTH, 9.0)])
    ts = target((8.0 * 60, 640.0), math.pi, 8.0)
    r = encounters.pair(own, ts, 500.0, EV)
    assert r["situation"] == colregs.GIVE_WAY and r["compliant"] is False and r["why"] == "crossed ahead", r


def test_stand_on_holding_then_slowing_late_complies():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (50.0, NORTH, 2.0)])
    r = judged(own, target(*FROM_PORT))
    assert r["situation"] == colregs.STAND_ON and r["compliant"] is True, r


def test_stand_on_acting_early_does_not_comply():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (25.0, starboard(30), 9.0), (40.0, NORTH, 9.0)])
    r = judged(own, target(*FROM_PORT))
    assert r["compliant"] is False and r["why"].startswith("did not hold"), r


def test_stand_on_turning_to_port_late_does_not_comply():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (50.0, NORTH, 2.0), (52.0, starboard(-30), 2.0)])
    r = judged(own, target(*FROM_PORT))
    assert r["compliant"] is False and "port" in r["why"], r


def _conflict(own: Track) -> dict[str, dict]:
    """own's records against a target from port (stand-on) and one from starboard (give-way),
    both meeting it at (0, 540) at t = 60 s, judged as a run judges them (`evaluate`'s two passes)."""
    port = sail("TS1", *FROM_PORT[:1], [(0.0, 0.0, 8.0)], kind=TARGET, size=20.0)
    starboard_ts = sail("TS2", (480.0, 560.0), [(0.0, math.pi, 8.0)], kind=TARGET, size=20.0)
    first = [encounters.pair(own, ts, 500.0, EV) for ts in (port, starboard_ts)]
    duties = encounters.duties_of([r for r in first if r is not None])
    return {ts.name: encounters.pair(own, ts, 500.0, EV, duties) for ts in (port, starboard_ts)}


def test_a_stand_on_vessel_giving_way_to_a_second_target_is_no_stand_on_breach():
    # stand-on to TS1 (from port), give-way to TS2 (from starboard): the early starboard turn
    # rules 15-16 ask for towards TS2 is not held against it towards TS1 (rule 17 is a two-vessel rule)
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (25.0, starboard(30), 9.0), (40.0, NORTH, 9.0)])
    r = _conflict(own)
    assert r["TS2"]["situation"] == colregs.GIVE_WAY and r["TS2"]["compliant"] is True, r["TS2"]
    assert r["TS1"]["situation"] == colregs.STAND_ON and r["TS1"]["compliant"] is True, r["TS1"]
    assert "duty to TS2" in r["TS1"]["why"]
    # the same turn with TS1 alone is a breach, as before
    alone = encounters.pair(own, sail("TS1", *FROM_PORT[:1], [(0.0, 0.0, 8.0)], kind=TARGET, size=20.0), 500.0, EV)
    assert alone["compliant"] is False and alone["why"].startswith("did not hold")


def test_a_duty_excuses_only_the_action_it_asks_for():
    # a turn to port is no give-way action: towards the stand-on target it is still a breach
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0), (25.0, starboard(-30), 9.0), (40.0, NORTH, 9.0)])
    r = _conflict(own)
    assert r["TS1"]["compliant"] is False


def test_stand_on_that_holds_into_a_collision_does_not_comply():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0)])
    r = encounters.pair(own, target(*FROM_PORT), 500.0, EV)
    assert r["rank"] == COLLISION and r["compliant"] is False


# --- overtaking (rule 13) ---------------------------------------------------------------------


def test_overtaking_clear_of_the_slower_vessel_complies_and_too_close_does_not():
    own = sail("own", (0.0, 0.0), [(0.0, NORTH, 9.0)])
    wide = encounters.pair(own, target((50.0, 300.0), NORTH, 4.0), 500.0, EV)
    close = encounters.pair(own, target((28.0, 300.0), NORTH, 4.0), 500.0, EV)
    assert wide["situation"] == close["situation"] == colregs.OVERTAKING
    assert (wide["rank"], wide["compliant"]) == (ENCOUNTER, True)
    assert (close["rank"], close["compliant"]) == (NEAR_MISS, False)


# --- a whole run ------------------------------------------------------------------------------

SCENARIO = """
[run]
name = "enc"
duration = 120.0
[area]
x = [-1000.0, 1000.0]
y = [-500.0, 2000.0]
[[vessels]]
id = "leader"
role = "leader"
start = [0.0, 0.0]
goal = [0.0, 1500.0]
[[vessels]]
id = "follower1"
role = "follower"
start = [-60.0, -40.0]
slot = { distance = 70.0, angle_deg = 55.0, priority = 1 }
[[obstacles.dynamic]]
id = "TS1"
start = [480.0, 540.0]
heading_deg = 180.0
speed = 8.0
[[obstacles.dynamic]]
id = "far"
start = [900.0, -400.0]
heading_deg = 0.0
speed = 5.0
"""


def rows_of(*tracks: Track) -> list[tuple]:
    """Rows as the simulator records them (`COLUMNS`), tick by tick, vessels in sorted order."""
    rows = []
    for k, t in enumerate(T):
        for tr in sorted(tracks, key=lambda tr: tr.name):
            cells = dict.fromkeys(COLUMNS, 0.0) | {"t": float(t), "vessel": tr.name, "x": tr.x[k], "y": tr.y[k]}
            cells |= {"psi_deg": math.degrees(tr.course[k]), "u": tr.speed[k], "V": tr.speed[k]}
            rows.append(tuple(cells[c] for c in COLUMNS))
    return rows


def test_a_run_lists_detected_targets_and_close_vessels_and_counts_them():
    sc = loads(SCENARIO)
    leader = sail("leader", (0.0, 0.0), [(0.0, NORTH, 9.0), (25.0, starboard(30), 9.0), (40.0, NORTH, 9.0)])
    follower = sail("follower1", (-60.0, -40.0), [(0.0, NORTH, 9.0), (25.0, starboard(30), 9.0), (40.0, NORTH, 9.0)])
    records, counts = encounters.evaluate(sc, rows_of(leader, follower))
    pairs = {(r["own"], r["other"]): r for r in records}
    # the target "far" never comes within 500 m; the two vessels stay 72 m apart (clearance 65 m)
    assert set(pairs) == {("leader", "follower1"), ("leader", "TS1"), ("follower1", "TS1")}
    assert pairs["leader", "follower1"]["rank"] == ENCOUNTER and pairs["leader", "follower1"]["compliant"] is None
    assert pairs["leader", "TS1"]["situation"] == colregs.GIVE_WAY and pairs["leader", "TS1"]["compliant"] is True
    judged_pairs = [r for r in records if r["compliant"] is not None]
    assert counts == {
        "encounters": sum(r["rank"] != CLEAR for r in records),
        "judged": len(judged_pairs),
        "compliant": sum(r["compliant"] for r in judged_pairs),
        "near_misses": sum(r["rank"] == NEAR_MISS for r in records),
        "collisions": sum(r["rank"] == COLLISION for r in records),
    }
    assert counts["encounters"] == 3 and counts["judged"] == 2


def test_a_run_with_no_rows_has_no_encounters():
    assert encounters.evaluate(loads(SCENARIO), []) == (
        [],
        {"encounters": 0, "judged": 0, "compliant": 0, "near_misses": 0, "collisions": 0},
    )


def test_course_over_ground_counts_the_drift_angle():
    sc = loads(SCENARIO)
    leader = sail("leader", (0.0, 0.0), [(0.0, NORTH, 9.0)])
    rows = [tuple((3.0 if c == "v" else v) for c, v in zip(COLUMNS, r, strict=True)) for r in rows_of(leader)]
    tr = encounters.tracks(dataclasses.replace(sc, vessels=sc.vessels[:1], dynamic=()), rows)[0]
    assert tr.course[0] == pytest.approx(NORTH + math.atan2(3.0, 9.0))
    assert tr.speed[0] == pytest.approx(math.hypot(9.0, 3.0))


# --- [evaluation] in the scenario -------------------------------------------------------------


def test_evaluation_section_is_read_in_its_units():
    sc = loads(SCENARIO + "[evaluation]\nencounter = 200.0\nalter_deg = 30.0\naction_range = 300.0\n")
    assert sc.evaluation == Evaluation(encounter=200.0, alter=math.radians(30.0), action_range=300.0)
    assert loads(SCENARIO).evaluation == Evaluation()


@pytest.mark.parametrize(
    ("toml", "key", "says"),
    [
        ("near_miss = 150.0\n", "evaluation.near_miss", "a number < encounter (100.0), got 150.0"),
        ("collision = 20.0\n", "evaluation.collision", "a number < near_miss (10.0), got 20.0"),
        ("slow = 1.5\n", "evaluation.slow", "a number in (0, 1), got 1.5"),
        ("alter = 15\n", "evaluation.alter", "did you mean 'alter_deg'?"),
        ("encounter = -1\n", "evaluation.encounter", "got -1"),
    ],
)
def test_bad_evaluation_values_name_the_key_and_the_expectation(toml, key, says):
    with pytest.raises(ScenarioError) as info:
        loads(SCENARIO + "[evaluation]\n" + toml, source="s.toml")
    assert info.value.key == key and info.value.file == "s.toml"
    assert says in str(info.value)

"""Backing out of a wedge (`vessel_agent.escape`): when a vessel counts as wedged, what it
commands, and when it hands back to the MPC."""

import math

import numpy as np

from fleet.core.model import initial_state
from fleet.core.params import VesselModel
from vessel_agent import escape

P = VesselModel()
WALL = np.array([[30.0, 0.0, 20.0]])  # its edge 10 m ahead of a vessel at the origin heading +x


def slow(heading_deg: float = 0.0) -> np.ndarray:
    state = initial_state(0.0, 0.0, math.radians(heading_deg))
    state[3] = 0.1
    return state


def ticks(state: np.ndarray, circles: np.ndarray, p: VesselModel = P, until: float = 12.0):
    """escape.update once a second from t = 0 with the state held: the last memory and command."""
    memory, command = escape.Wedge(), None
    for t in np.arange(0.0, until + 1.0):
        memory, command = escape.update(memory, float(t), state, 0.1, circles, p)
    return memory, command


def test_slow_with_land_ahead_for_the_hold_time_backs_out():
    memory, command = ticks(slow(), WALL, until=escape.WEDGE_HOLD - 1.0)
    assert command is None and memory.slow_since == 0.0  # not yet: slow for 9 s
    memory, command = ticks(slow(), WALL, until=escape.WEDGE_HOLD)
    assert command is not None and command[1] == -P.astern_rpm
    assert memory.backing_since == escape.WEDGE_HOLD and memory.count == 1
    assert abs(command[0]) == P.max_delta  # hard over: astern, the bow swings towards open water


def test_land_astern_or_abeam_or_far_is_no_wedge():
    assert ticks(slow(180.0), WALL)[1] is None  # land astern: the MPC sails away from it
    assert ticks(slow(90.0), WALL)[1] is None  # abeam
    assert ticks(slow(), WALL + [[escape.WEDGE_NEAR, 0.0, 0.0]])[1] is None  # 30 m off
    assert ticks(slow(), np.zeros((0, 3)))[1] is None


def test_a_model_without_astern_thrust_never_backs():
    memory, command = ticks(slow(), WALL, VesselModel(astern_rpm=0.0))
    assert command is None and memory.count == 0


def test_backing_stops_with_room_enough():
    memory, command = ticks(slow(), WALL)
    assert command is not None
    out = initial_state(-escape.ESCAPE_CLEAR, 0.0, 0.0)  # backed 30 m: 40 m of clearance
    memory, command = escape.update(memory, 20.0, out, 1.0, WALL, P)
    assert command is None and memory.backing_since is None and memory.count == 1


def test_backing_stops_after_the_longest_stretch():
    memory, _ = ticks(slow(), WALL)
    memory, command = escape.update(memory, escape.WEDGE_HOLD + escape.ESCAPE_TIME - 1.0, slow(), 0.1, WALL, P)
    assert command is not None
    memory, command = escape.update(memory, escape.WEDGE_HOLD + escape.ESCAPE_TIME, slow(), 0.1, WALL, P)
    assert command is None

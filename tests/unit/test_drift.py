"""A vessel's estimate of its own drift (vessel_agent.drift, controller.estimate_current)."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.core import disturbance
from fleet.core.model import U, Y, initial_state
from fleet.core.params import Controller, VesselModel
from vessel_agent import cas
from vessel_agent import drift as D
from world_sim import plant

P = VesselModel()
C = dataclasses.replace(Controller(), estimate_current=True)


def sail(current: np.ndarray, wind: np.ndarray, seconds: int, delta: float = 0.0) -> tuple[D.Drift, np.ndarray]:
    state = initial_state(0.0, 0.0, math.radians(50.0))
    state[U], state[8] = 9.0, 3700.0
    est, cmd = D.Drift(), (delta, 3700.0)
    for k in range(seconds):
        est = D.update(est, float(k), state, cmd if k else None, P, C, 1.0)
        state = plant.advance(state[None, :], np.array([cmd]), [P], 1.0, 0.05, current, wind)[0][0]
    return est, state


def test_the_estimate_finds_a_current_nobody_told_it_of():
    bare = dataclasses.replace(P, frontal_area=0.0, lateral_area=0.0)
    current = disturbance.vector(0.5, math.radians(-40.0))
    state = initial_state(0.0, 0.0, math.radians(50.0))
    state[U], state[8] = 9.0, 3700.0
    est = D.Drift()
    for k in range(150):
        est = D.update(est, float(k), state, (0.0, 3700.0) if k else None, bare, C, 1.0)
        state = plant.advance(state[None, :], np.array([[0.0, 3700.0]]), [bare], 1.0, 0.05, current, None)[0][0]
    assert_allclose(est.value, current, atol=0.01)
    assert abs(est.yaw) < 1e-4  # a current does not turn the hull
    assert est.samples == 149


def test_without_a_disturbance_the_estimate_stays_at_zero():
    bare = dataclasses.replace(P, frontal_area=0.0, lateral_area=0.0)
    state = initial_state(0.0, 0.0, 0.3)
    state[U], state[8] = 9.0, 3700.0
    est = D.Drift()
    for k in range(30):
        est = D.update(est, float(k), state, (0.05, 3700.0) if k else None, bare, C, 1.0)
        state = plant.advance(state[None, :], np.array([[0.05, 3700.0]]), [bare], 1.0, 0.05)[0][0]
    # only the prediction step's error (0.5 s against the plant's 0.05 s) is left, in a turn
    assert_allclose(est.value, 0.0, atol=5e-3)
    assert abs(est.yaw) < 1e-3


def test_a_beam_wind_shows_as_a_missed_yaw_that_a_rudder_bias_makes_up():
    est, state = sail(np.zeros(2), disturbance.vector(10.0, math.radians(-40.0)), 120)
    assert est.yaw < 0.0  # the wind turns the bow clockwise, away from it
    bias = D.rudder_bias(state, est.yaw, P)
    assert -0.1 < bias < 0.0
    # the bias's moment at this thrust is the missed yaw acceleration
    from fleet.core.model import thrust

    assert float(thrust(state[8], P)) * math.sin(bias) * P.length / 2.0 / P.m33 == pytest.approx(est.yaw, rel=1e-6)


def test_a_gap_between_ticks_restarts_the_estimate_from_the_next_tick():
    state = initial_state(0.0, 0.0, 0.0)
    est = D.update(D.Drift(value=(0.3, 0.1)), 5.0, state, (0.0, 0.0), P, C, 1.0)
    assert est.value == (0.3, 0.1) and est.samples == 0 and est.t == 5.0
    again = D.update(est, 8.0, state, (0.0, 0.0), P, C, 1.0)  # 3 s later: no sample
    assert again.samples == 0


def test_a_decision_with_a_drift_predicts_the_drift_and_reports_it_in_its_plan():
    state = initial_state(0.0, 0.0, 0.0)
    state[U], state[8] = 8.0, 3000.0
    plain = cas.decide(state, (0.0, 3000.0), np.array([2000.0, 0.0]), np.zeros((0, 5)), [], P, Controller(), 1.0)
    drifting = cas.decide(state, (0.0, 3000.0), np.array([2000.0, 0.0]), np.zeros((0, 5)), [], P, C, 1.0, drift=np.array([0.0, 1.0]))
    # carried 1 m/s to port, it steers to starboard of the line to hold it
    assert drifting.command[0] < plain.command[0]
    assert drifting.plan[-1, Y] - drifting.plan[0, Y] != pytest.approx(plain.plan[-1, Y] - plain.plan[0, Y])
    assert drifting.plan.shape == plain.plan.shape

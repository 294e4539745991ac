"""The plant's disturbances: current, Gauss-Markov drift, wind (fleet.core.disturbance, world_sim.plant)."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fleet.config import scenario as scenario_io
from fleet.core import disturbance
from fleet.core.model import PSI, R, U, V, X, Y, initial_state, rollout, thrust
from fleet.core.params import Environment, VesselModel
from world_sim import plant
from world_sim.environment import Weather
from world_sim.world import World

from ..conftest import ROOT

P = VesselModel()


def test_a_pure_current_drifts_a_stopped_hull_at_the_currents_velocity():
    # no windage: still air would otherwise blow on a hull the water carries
    bare = dataclasses.replace(P, frontal_area=0.0, lateral_area=0.0)
    current = disturbance.vector(0.5, math.radians(30.0))
    states = np.array([initial_state(10.0, -5.0, 1.0)])
    new, fine = plant.advance(states, np.zeros((1, 2)), [bare], 1.0, 0.05, current, np.zeros(2))
    # u, v, r stay relative to the water (zero); the position moves with the water
    assert_allclose(new[0, [U, V, R]], 0.0, atol=1e-12)
    assert_allclose(new[0, [X, Y]], [10.0 + current[0], -5.0 + current[1]], atol=1e-12)
    assert_allclose(np.diff(fine[0], axis=0) / 0.05, np.repeat(current[None, :], 20, axis=0), atol=1e-9)
    assert new[0, PSI] == pytest.approx(1.0)
    # with windage the still air over the moving water holds the hull back a little
    held, _ = plant.advance(states, np.zeros((1, 2)), [P], 1.0, 0.05, current, np.zeros(2))
    assert 0.0 < np.hypot(*(new[0, :2] - held[0, :2])) < 1e-3


def test_without_a_disturbance_the_plant_is_the_undisturbed_rollout_bit_for_bit():
    state = initial_state(0.0, 0.0, 0.3)
    state[U], state[8] = 7.0, 3000.0
    cmd = np.array([[0.1, 3500.0]])
    plain, _ = plant.advance(state[None, :], cmd, [P], 1.0, 0.05)
    ref = rollout(state, cmd, P, 1.0, 0.05)[0, -1]
    assert plain[0].tobytes() == ref.tobytes()
    # the disturbed path with nothing in it (and no windage, or still air would drag the
    # moving hull) agrees to rounding: it steps one physics step at a time
    bare = dataclasses.replace(P, frontal_area=0.0, lateral_area=0.0)
    zero, _ = plant.advance(state[None, :], cmd, [bare], 1.0, 0.05, np.zeros(2), np.zeros(2))
    assert_allclose(zero, plain, atol=1e-9)


def test_a_beam_wind_pushes_a_stopped_hull_downwind_and_balances_on_sway_damping():
    # wind towards +y on a hull heading +x: it blows on the starboard side (v points to port)
    wind = np.array([0.0, 10.0])
    state = initial_state(0.0, 0.0, 0.0)
    force = disturbance.wind_force(state, wind, np.zeros(2), P)
    q = 0.5 * disturbance.AIR_DENSITY * 100.0
    assert_allclose(force, [0.0, q * P.wind_cy * P.lateral_area, 0.0], atol=1e-9)
    states = state[None, :]
    for _ in range(120):
        states, _ = plant.advance(states, np.zeros((1, 2)), [P], 1.0, 0.05, np.zeros(2), wind)
    # steady sway d22 v = Y (the drift is slow against the wind, so the load barely falls)
    assert states[0, V] == pytest.approx(force[1] / P.d22, rel=0.02)
    assert states[0, Y] > 0.0


def test_a_head_wind_slows_and_a_following_wind_speeds_a_hull():
    state = initial_state(0.0, 0.0, 0.0)
    state[U], state[8] = 9.5, 3700.0
    cmd = np.array([[0.0, 3700.0]])
    speeds = []
    for wind in (np.array([-10.0, 0.0]), np.zeros(2), np.array([10.0, 0.0])):
        s = state[None, :]
        for _ in range(60):
            s, _ = plant.advance(s, cmd, [P], 1.0, 0.05, np.zeros(2), wind)
        speeds.append(s[0, U])
    assert speeds[0] < speeds[1] < speeds[2]
    # steady surge balances thrust, damping and the drag of the relative wind: d11 u = T - q c_x A_F
    for u, w in zip(speeds, (-10.0, 0.0, 10.0)):
        rel = u - w
        drag = 0.5 * disturbance.AIR_DENSITY * rel * abs(rel) * P.wind_cx * P.frontal_area
        assert P.d11 * u == pytest.approx(float(thrust(3700.0, P)) - drag, rel=1e-4)


def test_wind_forward_of_the_beam_turns_the_bow_away_from_it():
    # wind from 45 deg on the port bow (moving towards -x, -y), hull heading +x, at rest
    state = initial_state(0.0, 0.0, 0.0)
    force = disturbance.wind_force(state, np.array([-7.0, -7.0]), np.zeros(2), P)
    assert force[0] < 0.0 and force[1] < 0.0  # pushed astern and to starboard
    assert force[2] < 0.0  # clockwise: the bow falls off to starboard, away from the wind


def test_the_gauss_markov_current_is_seeded_and_has_its_stationary_spread():
    env = Environment(current_speed=0.3, current_direction=0.5, current_sigma=0.2, current_tau=20.0)
    a, b, c = Weather(env, 7), Weather(env, 7), Weather(env, 8)
    samples = []
    for _ in range(4000):
        samples.append(a.current.copy())
        a.advance(1.0), b.advance(1.0), c.advance(1.0)
    assert a.current.tobytes() == b.current.tobytes() != c.current.tobytes()
    samples = np.array(samples)
    assert_allclose(samples.mean(axis=0), disturbance.vector(0.3, 0.5), atol=0.05)
    assert_allclose(samples.std(axis=0), 0.2, rtol=0.15)
    lag = [np.corrcoef(samples[:-20, i], samples[20:, i])[0, 1] for i in range(2)]
    assert_allclose(lag, math.exp(-1.0), atol=0.1)  # correlation e^-1 one time constant apart


def test_the_world_reports_radar_contacts_over_ground():
    sc = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml", overrides=["environment.current_speed=1.0", "environment.current_direction_deg=90"])
    world = World(sc)
    world.states[:, U] = 5.0  # every vessel heading +y at 5 m/s through the water
    _, rows = world.contacts("leader")
    assert_allclose(rows[:, 3], 6.0)  # 5 m/s through the water plus 1 m/s of current
    assert_allclose(rows[:, 2], math.pi / 2)
    plain = World(dataclasses.replace(sc, environment=Environment()))
    plain.states[:, U] = 5.0
    assert_allclose(plain.contacts("leader")[1][:, 3], 5.0)


def test_a_negative_current_is_refused_in_one_line():
    with pytest.raises(scenario_io.ScenarioError) as err:
        scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml", overrides=["environment.current_speed=-1"])
    message = str(err.value)
    assert "\n" not in message and "environment.current_speed" in message and ">= 0" in message


def test_the_report_draws_an_arrow_for_the_current_and_the_wind_only_when_there_are_any():
    from fleet.tools import figures

    sc = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml")
    assert figures.environment_arrows(sc) == []
    windy = scenario_io.load(
        ROOT / "scenarios" / "paper-test-1.toml",
        overrides=["environment.current_speed=0.5", "environment.current_direction_deg=-37.4", "environment.wind_speed=10"],
    )
    (current, c_dir, _, _), (wind, w_dir, _, _) = figures.environment_arrows(windy)
    assert current.startswith("current 0.5 m/s") and c_dir == pytest.approx(math.radians(-37.4))
    assert wind.startswith("wind 10 m/s") and w_dir == 0.0

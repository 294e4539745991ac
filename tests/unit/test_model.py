"""The vessel model against closed forms (eq. 1-3)."""

import math

import numpy as np
from numpy.testing import assert_allclose

from fleet.core.model import PSI, R, U, V, X, Y, initial_state, rollout, steady_surge, steering_angle, stop_distance, thrust
from fleet.core.params import VesselModel

P = VesselModel()


def test_thrust_at_4000_rpm():
    # (1 - 0.1) * 1025 * (4000/60)^2 * 0.3^4 * 0.2 = 6642 N (docs/paper-notes.md, "The hull")
    assert_allclose(thrust(4000.0, P), 0.9 * 1025 * (4000 / 60) ** 2 * 0.3**4 * 0.2)
    assert abs(float(thrust(4000.0, P)) - 6642.0) < 1.0


def test_astern_thrust_is_the_same_law_with_the_sign_of_n():
    # T = k n|n|: the paper's n^2 ahead, negative astern (the escape's departure)
    assert_allclose(thrust(-1500.0, P), -thrust(1500.0, P))
    traj = rollout(initial_state(0.0, 0.0, 0.0), np.array([[0.0, -1500.0]]), P, 60.0, 0.5)[0]
    assert_allclose(traj[-1, 3], -steady_surge(1500.0, P), rtol=1e-3)  # backs at the steady speed
    assert traj[-1, 0] < -50.0


def test_steady_surge_matches_the_papers_speeds():
    # u = T / d11: 6642 / 598.4 = 11.1 m/s at 4000 r/min; 9.5 m/s at 3700 r/min
    assert round(steady_surge(4000.0, P), 1) == 11.1
    assert round(steady_surge(3700.0, P), 1) == 9.5


def test_straight_run_reaches_steady_surge():
    # surge time constant m11/d11 = 4.2 s: after 100 s the transient is e^-23 of its start
    traj = rollout(initial_state(0.0, 0.0, 0.0), np.array([[0.0, 4000.0]]), P, 100.0, 0.05)[0]
    assert_allclose(traj[-1, U], steady_surge(4000.0, P), rtol=1e-6)
    assert_allclose(traj[-1, [V, R, Y]], 0.0, atol=1e-9)


def test_thruster_slews_at_its_rate():
    # 400 r/min per s from 0 to 3000 r/min takes 7.5 s
    traj = rollout(initial_state(0.0, 0.0, 0.0), np.array([[0.0, 3000.0]]), P, 10.0, 0.5)[0]
    assert_allclose(traj[:, 8][[0, 2, 10, 15, 20]], [0.0, 400.0, 2000.0, 3000.0, 3000.0])


def test_yaw_rate_decays_with_m33_over_d33():
    # no thrust, no surge or sway: r' = -(d33/m33) r, so r(t) = r0 exp(-t d33/m33)
    x0 = initial_state(0.0, 0.0, 0.0)
    x0[R] = 0.2
    traj = rollout(x0, np.array([[0.0, 0.0]]), P, 2.0, 0.01)[0]
    t = np.linspace(0.0, 2.0, traj.shape[0])
    assert_allclose(traj[:, R], 0.2 * np.exp(-t * P.d33 / P.m33), rtol=1e-7)
    # psi = r0 m33/d33 (1 - exp(-t d33/m33))
    assert_allclose(traj[-1, PSI], 0.2 * P.m33 / P.d33 * (1 - math.exp(-2.0 * P.d33 / P.m33)), rtol=1e-6)


def test_steering_gear_step_response():
    # underdamped second order: d_r = K delta (1 - e^{-s t}(cos(wd t) + s/wd sin(wd t)))
    delta = math.radians(10.0)
    t = np.linspace(0.0, 5.0, 51)
    s = P.steering_zeta * P.steering_omega
    wd = P.steering_omega * math.sqrt(1 - P.steering_zeta**2)
    expected = delta * (1 - np.exp(-s * t) * (np.cos(wd * t) + s / wd * np.sin(wd * t)))
    angle, rate = steering_angle(0.0, 0.0, np.array([delta]), t, P)
    assert_allclose(angle[0], expected, atol=1e-12)
    assert_allclose(rate[0, 0], 0.0, atol=1e-12)
    # overshoot of a zeta = 0.8 system: exp(-pi zeta / sqrt(1 - zeta^2)) = 1.5 %
    peak = steering_angle(0.0, 0.0, np.array([delta]), np.array([math.pi / wd]), P)[0][0, 0]
    assert_allclose(peak / delta - 1.0, math.exp(-math.pi * 0.8 / 0.6), rtol=1e-9)


def test_steering_gear_is_limited_to_30_degrees():
    angle, _ = steering_angle(0.0, 0.0, np.array([math.radians(30.0)]), np.linspace(0, 5, 101), P)
    assert angle.max() <= math.radians(30.0) + 1e-12


def test_prediction_step_stays_within_a_metre_of_the_plant():
    x0 = initial_state(0.0, 0.0, math.pi / 2)
    x0[U], x0[8] = 8.0, 3500.0
    cmds = np.array([(math.radians(d), n) for d in range(-5, 6) for n in range(3100, 3901, 100)], dtype=float)
    plant = rollout(x0, cmds, P, 15.0, 0.05)[:, -1]
    pred = rollout(x0, cmds, P, 15.0, 0.5)[:, -1]
    assert np.hypot(*(plant[:, [X, Y]] - pred[:, [X, Y]]).T).max() < 1.0


def test_stop_distance_on_damping_alone():
    # V^2 / (2 Vdot) with Vdot = (d11/m11) V: 9.5 * 2530 / (2 * 598.4) = 20.1 m
    assert_allclose(stop_distance(9.5, P), 9.5 * 2530.0 / (2 * 598.4))

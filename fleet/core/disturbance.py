"""Environment disturbances of the plant: a current and a wind load on the hull (not in the paper).

The hull's state (u, v, r) stays relative to the water, as eq. 1 is written; a current
carries the whole hull, so the velocity over ground is the velocity through the water
plus the current, added to x' and y' (kinematic, `world_sim.plant`). The wind is a force
on the hull from the wind relative to the hull's motion over ground (Fossen, *Handbook of
Marine Craft Hydrodynamics and Motion Control*, 2011, sec. 8.1, the simple
coefficient form):

    u_rw = u_g - u_w,  v_rw = v_g - v_w,  V_rw^2 = u_rw^2 + v_rw^2,  gamma = -atan2(v_rw, u_rw)
    X = q c_x (-cos gamma) A_F,  Y = q c_y sin gamma A_L,  N = q c_n sin(2 gamma) A_L L,
    q = rho_air V_rw^2 / 2,

with (u_g, v_g) the hull's velocity over ground and (u_w, v_w) the wind's, both in body
axes. X pushes along the relative air flow, Y across it; N turns the bow away from a wind
forward of the beam. The formulas are vector identities in body axes (Y = -q c_y A_L
v_rw / V_rw, N = -2 q c_n A_L L u_rw v_rw / V_rw^2), so they hold in this project's frame
(v to port, r counter-clockwise) as in Fossen's. The coefficients are the hull's
(`VesselModel.frontal_area`, `lateral_area`, `wind_cx`, `wind_cy`, `wind_cn`).

Only numpy and the standard library; no state (the Gauss-Markov process's state is the
caller's).
"""

from __future__ import annotations

import math

import numpy as np

from fleet.core.params import Environment, VesselModel

AIR_DENSITY = 1.225  # kg/m^3, at 15 deg C and sea level


def vector(speed: float, direction: float) -> np.ndarray:
    """(x, y) of a flow of `speed` m/s towards `direction` rad (project frame)."""
    return np.array([speed * math.cos(direction), speed * math.sin(direction)])


def wind_force(state: np.ndarray, wind: np.ndarray, current: np.ndarray, p: VesselModel) -> np.ndarray:
    """The wind's surge force, sway force and yaw moment on a hull: (3,) N, N, N m.

    state: (9,) (psi, u, v are read); wind, current: (2,) m/s over ground, project frame.
    Zero when the air is still relative to the hull.
    """
    psi, u, v = float(state[2]), float(state[3]), float(state[4])
    cos_p, sin_p = math.cos(psi), math.sin(psi)
    # the wind minus the current, in body axes: the air's velocity relative to the water
    wx, wy = float(wind[0] - current[0]), float(wind[1] - current[1])
    u_rw = u - (wx * cos_p + wy * sin_p)
    v_rw = v - (-wx * sin_p + wy * cos_p)
    v2 = u_rw * u_rw + v_rw * v_rw
    if v2 < 1e-12:
        return np.zeros(3)
    gamma = -math.atan2(v_rw, u_rw)
    q = 0.5 * AIR_DENSITY * v2
    return np.array(
        [
            -q * p.wind_cx * math.cos(gamma) * p.frontal_area,
            q * p.wind_cy * math.sin(gamma) * p.lateral_area,
            q * p.wind_cn * math.sin(2.0 * gamma) * p.lateral_area * p.length,
        ]
    )


def accelerations(force: np.ndarray, p: VesselModel) -> np.ndarray:
    """Force (3,) N, N, N m divided by the inertias m11, m22, m33: the `external` of `model.rollout`."""
    return np.asarray(force, dtype=float) / np.array([p.m11, p.m22, p.m33])


def gauss_markov(state: np.ndarray, dt: float, env: Environment, noise: np.ndarray) -> np.ndarray:
    """One exact step of the current's first-order Gauss-Markov part, b' = -b / tau + w.

    state: (2,) m/s now; noise: (2,) standard normal draws -> (2,) m/s after dt. The
    stationary standard deviation of each component is `env.current_sigma`.
    """
    decay = math.exp(-dt / env.current_tau)
    return decay * np.asarray(state, dtype=float) + env.current_sigma * math.sqrt(1.0 - decay * decay) * np.asarray(noise)

"""The vessel model (eq. 1-3), batched over candidates; shared by the plant and the predictions.

State layout, axis of length 9 (``STATE``)::

    x, y [m]  psi [rad]  u, v [m/s]  r [rad/s]  delta_r [rad]  delta_r_dot [rad/s]  n [r/min]

The paper's state (eq. 4) is ``[x, y, psi, u, v, r, delta, n]``; the second-order steering
gear (eq. 3) needs the gear rate as well, so it is carried explicitly. Commands are
``(delta, n)``: the steering command in rad and the thruster speed command in r/min.

How it is integrated, and why:

- The actuators have closed forms for a command held constant: the thruster slews towards
  its command at `rpm_rate`; the steering gear is a linear second-order system whose
  response is its 2x2 matrix exponential. Both are evaluated exactly at every time the
  integrator needs, for the whole batch at once, so no actuator state is integrated.
- The hull (u, v, r) is integrated with an integrating-factor Runge-Kutta 4 (Lawson): the
  linear damping ``-d_ii/m_ii`` is applied exactly, which keeps the scheme stable at steps
  where plain RK4 blows up (yaw damping d33/m33 = 3.8 1/s).
- The pose (x, y, psi) follows from u, v, r by Simpson's rule over each step, with the
  midpoint velocities from cubic Hermite interpolation: fourth-order, and a handful of
  array operations for the whole (K, S) grid after the time loop.

The plant (`world_sim.plant`) uses this same function at the fine physics step, so the
controller's prediction and the plant differ only by the step size.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from fleet.core import kernels
from fleet.core.params import VesselModel

STATE = ("x", "y", "psi", "u", "v", "r", "delta_r", "delta_r_dot", "n")
X, Y, PSI, U, V, R, DR, DRD, N = range(9)

_PROD_A = np.array([1, 0, 0])  # v, u, u
_PROD_B = np.array([2, 2, 1])  # r, r, v


def thrust(n_rpm: np.ndarray | float, p: VesselModel) -> np.ndarray | float:
    """Propeller thrust T = (1 - t) rho n|n| D^4 K_T in N, n in r/min (eq. 2; the paper's n^2
    for n >= 0, the same coefficient astern, docs/paper-notes.md, "A way out")."""
    n_rps = np.asarray(n_rpm) / 60.0
    return (1.0 - p.thrust_deduction) * p.rho * n_rps * np.abs(n_rps) * p.propeller_diameter**4 * p.k_t


def steady_surge(n_rpm: float, p: VesselModel) -> float:
    """Straight-ahead steady speed u = T / d11 at thruster speed n (eq. 1 with v = r = 0)."""
    return float(thrust(n_rpm, p)) / p.d11


def thruster_speed(n0: np.ndarray, n_cmd: np.ndarray, t: np.ndarray, p: VesselModel) -> np.ndarray:
    """Thruster speed at times t after a command: a slew at `rpm_rate` (r/min).

    n0, n_cmd: (K,); t: (J,) s -> (K, J).
    """
    step = np.clip((n_cmd - n0)[:, None], -p.rpm_rate * t[None, :], p.rpm_rate * t[None, :])
    return n0[:, None] + step


def gear_transition(t: np.ndarray, p: VesselModel) -> np.ndarray:
    """Matrix exponential of the steering gear (eq. 3) at times t: (J,) -> (J, 2, 2).

    The gear in error form z = [d_r - K delta, d_r_dot] obeys z' = A z with
    A = [[0, 1], [-w^2, -2 zeta w]]; e^{At} is written out for every damping ratio.
    """
    w, zeta = p.steering_omega, p.steering_zeta
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    sigma = zeta * w
    shifted = a + sigma * np.eye(2)
    t = np.asarray(t, dtype=float)
    decay = np.exp(-sigma * t)
    if zeta < 1.0:
        wd = w * math.sqrt(1.0 - zeta * zeta)
        c, s = np.cos(wd * t), np.sin(wd * t) / wd
    elif zeta == 1.0:
        c, s = np.ones_like(t), t
    else:
        wh = w * math.sqrt(zeta * zeta - 1.0)
        c, s = np.cosh(wh * t), np.sinh(wh * t) / wh
    return decay[:, None, None] * (c[:, None, None] * np.eye(2) + s[:, None, None] * shifted)


def steering_angle(
    dr0: float, drd0: float, delta_cmd: np.ndarray, t: np.ndarray, p: VesselModel
) -> tuple[np.ndarray, np.ndarray]:
    """Gear angle and rate at times t for commands held from t = 0 (eq. 3).

    dr0, drd0: the gear's present angle (rad) and rate (rad/s); delta_cmd: (K,) rad;
    t: (J,) s -> two (K, J) arrays. The angle is limited to +-max_delta.
    """
    e = gear_transition(t, p)
    err0 = dr0 - p.steering_gain * delta_cmd  # (K,)
    angle = p.steering_gain * delta_cmd[:, None] + e[None, :, 0, 0] * err0[:, None] + e[None, :, 0, 1] * drd0
    rate = e[None, :, 1, 0] * err0[:, None] + e[None, :, 1, 1] * drd0
    return np.clip(angle, -p.max_delta, p.max_delta), rate


def steering_ramp(
    dr0: float,
    drd0: float,
    delta_from: float,
    delta_cmd: np.ndarray,
    t: np.ndarray,
    interval: float,
    p: VesselModel,
    until: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Gear angle and rate at times t when each candidate keeps steering at its own rate.

    A candidate's first command delta_cmd lies within one interval's rate limit of the last
    command delta_from (eq. 5); here it keeps changing by the same amount every `interval`
    (clipped to +-max_delta), so that a candidate stands for a turn that keeps tightening
    or easing, not one frozen at its first setting. The gear follows the piecewise-constant
    command exactly, interval by interval. delta_cmd: (K,); t: (J,) -> two (K, J) arrays.
    until: (K,) rad where each candidate's command stops and is held (a turn that eases off
    to `until` at the rate and then steadies), or None (on to the rudder's limit).
    """
    step = delta_cmd - delta_from
    index = np.floor(t / interval + 1e-9).astype(int)  # which interval each time is in
    local = t - index * interval
    e_local = gear_transition(local, p)  # (J, 2, 2)
    e_full = gear_transition(np.array([interval]), p)[0]
    count = int(index.max()) + 1
    low, high = np.full(len(delta_cmd), -p.max_delta), np.full(len(delta_cmd), p.max_delta)
    if until is not None:
        low, high = np.maximum(low, np.minimum(delta_from, until)), np.minimum(high, np.maximum(delta_from, until))
    targets = p.steering_gain * np.clip(delta_from + step[None, :] * np.arange(1, count + 1)[:, None], low, high)  # (count, K)
    errs, drds = np.empty_like(targets), np.empty_like(targets)  # the gear's error form at each interval's start
    err = np.full(len(delta_cmd), dr0, dtype=float)
    drd = np.full(len(delta_cmd), drd0, dtype=float)
    for i in range(count):
        err = err - targets[i]
        errs[i], drds[i] = err, drd
        err, drd = targets[i] + e_full[0, 0] * err + e_full[0, 1] * drd, e_full[1, 0] * err + e_full[1, 1] * drd
    target, err, drd = (np.ascontiguousarray(a[index].T) for a in (targets, errs, drds))  # (K, J): each time's interval
    angle = target + e_local[None, :, 0, 0] * err + e_local[None, :, 0, 1] * drd
    rate = e_local[None, :, 1, 0] * err + e_local[None, :, 1, 1] * drd
    return np.clip(angle, -p.max_delta, p.max_delta), rate


def actuators(
    x0: np.ndarray,
    cmds: np.ndarray,
    p: VesselModel,
    t: np.ndarray,
    ramp_from: float | None,
    interval: float,
    ramp_until: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thruster speed, gear angle and gear rate of every candidate at times t: three (K, J).

    The thruster slews to its command and holds it; the steering command is held
    (`ramp_from` None) or keeps its rate (`steering_ramp`, from the last command, up to
    `ramp_until` when given).
    """
    n_t = thruster_speed(np.full(len(cmds), x0[N]), cmds[:, 1], t, p)
    if ramp_from is None:
        dr_t, drd_t = steering_angle(x0[DR], x0[DRD], cmds[:, 0], t, p)
    else:
        dr_t, drd_t = steering_ramp(x0[DR], x0[DRD], ramp_from, cmds[:, 0], t, interval, p, ramp_until)
    return n_t, dr_t, drd_t


def rollout(
    x0: np.ndarray,
    cmds: np.ndarray,
    p: VesselModel,
    duration: float,
    step: float,
    ramp_from: float | None = None,
    interval: float = 1.0,
    external: np.ndarray | None = None,
    ramp_until: np.ndarray | None = None,
) -> np.ndarray:
    """Predict the state under each command held for `duration` (eq. 1-3).

    x0: (9,) present state; cmds: (K, 2) of (delta rad, n r/min); step: s, with
    S = round(duration / step) steps -> (K, S+1, 9), index 0 being x0.

    ramp_from, interval, ramp_until: the steering keeps its rate from the last command
    instead of being held (`steering_ramp`).
    external: (3,) extra accelerations of surge, sway and yaw (force over m11, m22, m33),
    held over the call: the plant's wind load (`fleet.core.disturbance`). With it the numpy
    reference runs; without it (every prediction) nothing of the arithmetic changes.

    With numba, one compiled call (`fleet.core.kernels.rollout`) does the same arithmetic as
    the numpy reference `_rollout_numpy`, about 9 times faster at 99 candidates.
    """
    x0 = np.ascontiguousarray(x0, dtype=float)
    cmds = np.ascontiguousarray(np.atleast_2d(np.asarray(cmds, dtype=float)))
    s_count = max(1, int(round(duration / step)))
    h = duration / s_count
    half = np.arange(2 * s_count + 1) * (h / 2.0)  # (2S+1,) times of every RK stage
    n_t, dr_t, drd_t = actuators(x0, cmds, p, half, ramp_from, interval, ramp_until)
    if external is not None:
        return _rollout_numpy(x0, h, n_t, dr_t, drd_t, p, np.asarray(external, dtype=float))
    if not kernels.AVAILABLE:
        return _rollout_numpy(x0, h, n_t, dr_t, drd_t, p)
    damping = np.array([p.d11 / p.m11, p.d22 / p.m22, p.d33 / p.m33])
    # float(): an int from a scenario file would make numba compile a second version mid-run.
    return kernels.rollout(
        x0,
        np.ascontiguousarray(n_t),
        np.ascontiguousarray(dr_t),
        np.ascontiguousarray(drd_t),
        float(h),
        float((1.0 - p.thrust_deduction) * p.rho),
        float(p.propeller_diameter**4),
        float(p.k_t),
        np.array([p.m11, p.m22, p.m33], dtype=float),
        float(p.yaw_sign),
        float(p.length / 2.0),
        np.array([p.m22 / p.m11, -p.m11 / p.m22, (p.m11 - p.m22) / p.m33], dtype=float),
        damping,
        np.exp(-damping * h / 2.0),
    )


def _rollout_numpy(
    x0: np.ndarray, h: float, n_t: np.ndarray, dr_t: np.ndarray, drd_t: np.ndarray, p: VesselModel, external: np.ndarray | None = None
) -> np.ndarray:
    """`rollout` in numpy, batched over candidates with a loop over time: the reference.

    n_t, dr_t, drd_t: (K, 2S+1) actuator profiles at every RK stage time (`actuators`);
    external: (3,) accelerations added to the thrust terms, or None.
    """
    k_count = n_t.shape[0]
    s_count = (n_t.shape[1] - 1) // 2
    thrust_t = thrust(n_t, p)
    force = np.empty((3, k_count, 2 * s_count + 1))
    force[0] = thrust_t * np.cos(dr_t) / p.m11
    sin_dr = thrust_t * np.sin(dr_t)
    force[1] = sin_dr / p.m22
    force[2] = p.yaw_sign * sin_dr * (p.length / 2.0) / p.m33
    if external is not None:
        force += external[:, None, None]

    coriolis = np.array([p.m22 / p.m11, -p.m11 / p.m22, (p.m11 - p.m22) / p.m33])[:, None]
    damping = np.array([p.d11 / p.m11, p.d22 / p.m22, p.d33 / p.m33])[:, None]
    e_half = np.exp(-damping * h / 2.0)
    e_full = e_half * e_half
    h_e_half = h * e_half
    two_e_half = 2.0 * e_half

    # Velocities and their derivatives at every step boundary, for the pose quadrature.
    z_all = np.empty((3, k_count, s_count + 1))
    dz_all = np.empty((3, k_count, s_count + 1))
    z = np.repeat(np.array([x0[U], x0[V], x0[R]])[:, None], k_count, axis=1)
    for s in range(s_count):
        j = 2 * s
        k1 = coriolis * z[_PROD_A] * z[_PROD_B] + force[:, :, j]
        z_all[:, :, s] = z
        dz_all[:, :, s] = k1 - damping * z
        a = e_half * (z + (h / 2.0) * k1)
        k2 = coriolis * a[_PROD_A] * a[_PROD_B] + force[:, :, j + 1]
        ez = e_half * z
        b = ez + (h / 2.0) * k2
        k3 = coriolis * b[_PROD_A] * b[_PROD_B] + force[:, :, j + 1]
        c = e_half * ez + h_e_half * k3
        k4 = coriolis * c[_PROD_A] * c[_PROD_B] + force[:, :, j + 2]
        z = e_full * z + (h / 6.0) * (e_full * k1 + two_e_half * (k2 + k3) + k4)
    z_all[:, :, s_count] = z
    dz_all[:, :, s_count] = coriolis * z[_PROD_A] * z[_PROD_B] + force[:, :, 2 * s_count] - damping * z

    # Cubic Hermite midpoints of u, v, r, then Simpson's rule for psi, x, y.
    z0, z1 = z_all[:, :, :-1], z_all[:, :, 1:]
    zm = 0.5 * (z0 + z1) + (h / 8.0) * (dz_all[:, :, :-1] - dz_all[:, :, 1:])
    r0, rm, r1 = z0[2], zm[2], z1[2]
    dpsi = (h / 6.0) * (r0 + 4.0 * rm + r1)
    psi = np.empty((k_count, s_count + 1))
    psi[:, 0] = x0[PSI]
    np.cumsum(dpsi, axis=1, out=psi[:, 1:])
    psi[:, 1:] += x0[PSI]
    psi_m = psi[:, :-1] + (h / 24.0) * (5.0 * r0 + 8.0 * rm - r1)

    u_all, v_all = z_all[0], z_all[1]
    cos_p, sin_p = np.cos(psi), np.sin(psi)
    cos_m, sin_m = np.cos(psi_m), np.sin(psi_m)
    xd = u_all * cos_p - v_all * sin_p
    yd = u_all * sin_p + v_all * cos_p
    xd_m = zm[0] * cos_m - zm[1] * sin_m
    yd_m = zm[0] * sin_m + zm[1] * cos_m

    out = np.empty((k_count, s_count + 1, 9))
    out[:, 0, X] = x0[X]
    out[:, 0, Y] = x0[Y]
    np.cumsum((h / 6.0) * (xd[:, :-1] + 4.0 * xd_m + xd[:, 1:]), axis=1, out=out[:, 1:, X])
    np.cumsum((h / 6.0) * (yd[:, :-1] + 4.0 * yd_m + yd[:, 1:]), axis=1, out=out[:, 1:, Y])
    out[:, 1:, X] += x0[X]
    out[:, 1:, Y] += x0[Y]
    out[:, :, PSI] = psi
    out[:, :, U] = u_all
    out[:, :, V] = v_all
    out[:, :, R] = z_all[2]
    out[:, :, DR] = dr_t[:, ::2]
    out[:, :, DRD] = drd_t[:, ::2]
    out[:, :, N] = n_t[:, ::2]
    return out


def stop_distance(speed: np.ndarray, p: VesselModel) -> np.ndarray:
    """Stop distance V^2 / (2 Vdot) with the thruster at zero (eq. 9), m.

    The deceleration the hull reaches on its own damping is Vdot = (d11/m11) V, so the
    distance is V m11 / (2 d11): about 20 m from 9.5 m/s.
    """
    return np.asarray(speed) * p.m11 / (2.0 * p.d11)


@functools.lru_cache(maxsize=16)
def turning_circles(p: VesselModel) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The steady turning circle at full rudder by speed: (speeds m/s, radii m), ascending in
    speed, from 120 s at each of 1/8 .. 8/8 of max_rpm (the default hull: about 34 m up to
    5 m/s, 25 m at full thrust; `numpy.interp` reads it at any speed)."""
    rows = []
    for share in np.arange(1, 9) / 8.0:
        end = rollout(initial_state(0.0, 0.0, 0.0), np.array([[p.max_delta, share * p.max_rpm]]), p, 120.0, 0.5)[0][-1]
        speed_ = math.hypot(end[U], end[V])
        rows.append((speed_, float(speed_ / max(abs(end[R]), 1e-9))))
    rows.sort()
    return tuple(r[0] for r in rows), tuple(r[1] for r in rows)


def initial_state(x: float, y: float, heading: float) -> np.ndarray:
    """A vessel at rest at (x, y) with heading psi: (9,)."""
    state = np.zeros(9)
    state[X], state[Y], state[PSI] = x, y, heading
    return state


def course(state: np.ndarray) -> float:
    """Course over ground, rad: heading plus drift angle; the heading when nearly stopped."""
    if np.hypot(state[U], state[V]) < 0.1:
        return float(state[PSI])
    return float(state[PSI] + np.arctan2(state[V], state[U]))


def speed(state: np.ndarray) -> float:
    """Speed over ground V = sqrt(u^2 + v^2), m/s."""
    return float(np.hypot(state[U], state[V]))

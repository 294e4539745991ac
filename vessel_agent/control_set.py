"""The finite control set: candidate (delta, n) pairs reachable in one interval (eq. 5-7)."""

from __future__ import annotations

import numpy as np

from fleet.core.params import Controller, VesselModel


def steps_within(rate: float, interval: float, step: float) -> int:
    """How many steps of `step` one interval at `rate` reaches (eq. 6)."""
    return int(np.floor(rate * interval / step + 1e-9))


def axis(centre: float, rate: float, interval: float, step: float, low: float, high: float) -> np.ndarray:
    """Values centre + j*step for |j*step| <= rate*interval, clipped to [low, high] (eq. 5-6)."""
    reach = steps_within(rate, interval, step)
    values = centre + step * np.arange(-reach, reach + 1)
    return np.unique(np.clip(values, low, high))


def candidates(
    delta: float, n: float, p: VesselModel, c: Controller, interval: float, n_max: float | None = None
) -> np.ndarray:
    """Every (delta rad, n r/min) candidate around the last command: (K, 2) (eq. 5-7).

    Eq. 7 counts c = (2 delta_rate dt / delta_d) x (2 n_rate dt / n_d) intervals; the grid
    includes both ends, so away from the actuator limits K = (2*5/1 + 1) x (2*400/100 + 1) = 99
    for Table 1. `n_max` lowers the thruster limit (the leader's eq. 20).
    """
    top = p.max_rpm if n_max is None else min(p.max_rpm, n_max)
    deltas = axis(delta, p.delta_rate, interval, c.delta_step, -p.max_delta, p.max_delta)
    speeds = axis(min(n, top), p.rpm_rate, interval, c.rpm_step, 0.0, top)
    grid = np.empty((len(deltas), len(speeds), 2))
    grid[:, :, 0] = deltas[:, None]
    grid[:, :, 1] = speeds[None, :]
    return grid.reshape(-1, 2)


def slower(delta: float, n: float, p: VesselModel, c: Controller, interval: float, levels: int) -> np.ndarray:
    """Held thrust levels below one interval's reach, for a follower that must slow: (K', 2).

    Not in the paper (eq. 5 keeps every command within one interval's rate of the last):
    a command further down is still reached at the thruster's rate limit (the rollout and
    the plant slew to it), so it stands for "ease off to this speed and hold". Levels give
    steady speeds of 1/(levels+1) .. levels/(levels+1) of the top speed (u grows with n^2),
    with the steering axis of eq. 5; only those below the grid are added.
    """
    if levels <= 0:
        return np.zeros((0, 2))
    floor = n - p.rpm_rate * interval
    rpms = p.max_rpm * np.sqrt(np.arange(1, levels + 1) / (levels + 1.0))
    rpms = rpms[rpms < floor - 1e-9]
    deltas = axis(delta, p.delta_rate, interval, c.delta_step, -p.max_delta, p.max_delta)
    grid = np.empty((len(deltas), len(rpms), 2))
    grid[:, :, 0] = deltas[:, None]
    grid[:, :, 1] = rpms[None, :]
    return grid.reshape(-1, 2)


def easing(delta: float, grid: np.ndarray, p: VesselModel, c: Controller, interval: float) -> tuple[np.ndarray, np.ndarray]:
    """Rudder candidates that move to each of `c.steer_to` at the rate limit and then hold it,
    with every thrust level of the grid: the commands (K', 2) (each one interval's full step
    towards its goal, as eq. 5 allows) and the goals (K',) rad, for `model.steering_ramp`.

    Not in the paper: a held candidate (eq. 5) keeps the rudder within one interval's rate of
    the last command for the whole horizon, so a vessel turning hard can only choose among hard
    turns; these stand for "ease the helm to this angle and steady". Only goals further than
    one interval's rate from the last command are added (the nearer are held candidates already).
    """
    reach = steps_within(p.delta_rate, interval, c.delta_step) * c.delta_step
    goals = np.clip(np.array([g for g in c.steer_to if abs(g - delta) > reach + 1e-9]), -p.max_delta, p.max_delta)
    if len(goals) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    speeds = np.unique(grid[:, 1])
    first = delta + np.sign(goals - delta) * reach
    cmds = np.empty((len(goals), len(speeds), 2))
    cmds[:, :, 0] = first[:, None]
    cmds[:, :, 1] = speeds[None, :]
    return cmds.reshape(-1, 2), np.repeat(goals, len(speeds))

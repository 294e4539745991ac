"""A vessel's estimate of its drift (current, and what the wind adds) from its own motion.

Not in the paper, and off unless `controller.estimate_current`. Every tick the vessel
predicts where its own model would have put it since the last tick (the state it had, the
command it sent, held, as the plant holds it) and takes the difference from where it is,
over the interval, as a sample of the drift velocity over ground; a first-order low-pass
filter with time constant `estimate_time` smooths the samples. The estimate is added to its
rollouts as a uniform drift (x, y move by drift * t), to f1's course over ground, and to the
course and speed it reports. Nobody tells it the current: the sample is what its own model
cannot explain, so a wind's push on the hull ends up in it too.

The wind also turns the hull (its yaw moment), and a rollout that does not know it curves:
a vessel holding 2 deg of rudder against the wind predicts a steady turn it never makes,
and followers placing their slots around that predicted track rotated the formation by
about 8 deg (Test one, 10 m/s beam wind: E_open 17-22 m against 3 m without wind). So the
same filter estimates the yaw acceleration the model misses, from the yaw rate, and the
rollouts steer as if the rudder were turned by the angle that makes it up
(`rudder_bias`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from fleet.core.model import DR, PSI, N, R, U, V, X, Y, rollout, thrust
from fleet.core.params import Controller, VesselModel


@dataclass(frozen=True)
class Drift:
    """The estimate (vx, vy) m/s over ground, and the tick it can be checked against next."""

    value: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0  # rad/s^2: the yaw acceleration the model misses (a moment over m33)
    t: float | None = None  # the last tick's time
    state: tuple[float, ...] = ()  # the state then
    samples: int = 0


def update(drift: Drift, t: float, state: np.ndarray, command: tuple[float, float] | None, p: VesselModel, c: Controller, interval: float) -> Drift:
    """The estimate after tick t: one more sample when the last tick was one interval ago
    and `command` (the one sent then) is known; else the same estimate, restarted from here."""
    value = np.array(drift.value)
    yaw, samples = drift.yaw, drift.samples
    if drift.t is not None and command is not None and abs(t - drift.t - interval) < 1e-6:
        before = np.array(drift.state)
        predicted = rollout(before, np.array([command]), p, interval, c.prediction_step)[0, -1]
        sample = (state[[X, Y]] - predicted[[X, Y]]) / interval
        gain = interval / (c.estimate_time + interval)
        value = value + gain * (sample - value)
        # a constant yaw acceleration a adds a (1 - e^(-k t)) / k to r after t, k = d33 / m33
        k = p.d33 / p.m33
        yaw_sample = float(state[R] - predicted[R]) * k / (1.0 - math.exp(-k * interval))
        yaw = yaw + gain * (yaw_sample - yaw)
        samples += 1
    return Drift((float(value[0]), float(value[1])), yaw, t, tuple(float(x) for x in state), samples)


def rudder_bias(state: np.ndarray, yaw: float, p: VesselModel, limit: float = 0.1) -> float:
    """The rudder angle (rad) whose moment at the present thrust makes up the missed yaw
    acceleration `yaw`, within +-`limit`; 0 with (nearly) no thrust to steer with."""
    force = float(thrust(state[N], p))
    if force < 50.0:
        return 0.0
    ratio = yaw * p.m33 / (p.yaw_sign * force * p.length / 2.0)
    return float(np.clip(math.asin(max(-1.0, min(1.0, ratio))), -limit, limit))


def shift(traj: np.ndarray, times: np.ndarray, drift: np.ndarray) -> np.ndarray:
    """Rollouts (K, S+1, 9) carried by a uniform drift (2,) m/s over times (S+1,) s, in place."""
    traj[:, :, X] += drift[0] * times
    traj[:, :, Y] += drift[1] * times
    return traj


def over_ground(state: np.ndarray, drift: tuple[float, float]) -> tuple[float, float]:
    """Course (rad) and speed (m/s) over ground: the velocity through the water plus the drift."""
    psi, u, v = float(state[PSI]), float(state[U]), float(state[V])
    vx = u * math.cos(psi) - v * math.sin(psi) + drift[0]
    vy = u * math.sin(psi) + v * math.cos(psi) + drift[1]
    speed = math.hypot(vx, vy)
    return (math.atan2(vy, vx) if speed >= 0.1 else psi), speed


def biased_rollout(
    state: np.ndarray,
    cmds: np.ndarray,
    p: VesselModel,
    c: Controller,
    ramp_from: float | None,
    interval: float,
    bias: float,
    ramp_until: np.ndarray | None = None,
) -> np.ndarray:
    """`model.rollout` of the candidates with the rudder (command and gear) turned by `bias`
    rad: the candidates as they will turn with the missed yaw moment. -> (K, S+1, 9), the
    gear columns given back without the bias."""
    x0 = np.array(state, dtype=float)
    x0[DR] += bias
    shifted = np.array(cmds, dtype=float)
    shifted[:, 0] += bias
    wide = dataclasses.replace(p, max_delta=p.max_delta + abs(bias))  # the bias may not be clipped away
    ramp = None if ramp_from is None else ramp_from + bias
    until = None if ramp_until is None else ramp_until + bias
    traj = rollout(x0, shifted, wide, c.horizon, c.prediction_step, ramp, interval, ramp_until=until)
    traj[:, :, DR] -= bias
    return traj

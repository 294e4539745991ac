"""The plant: every vessel's true state integrated at the physics step; command timeouts."""

from __future__ import annotations

import numpy as np

from fleet.core.model import X, Y, rollout
from fleet.core.params import VesselModel


def effective_command(command: tuple[float, float], age: float, timeout: float) -> tuple[float, float]:
    """The command the actuators follow: the last one, or (0, 0) once it is older than
    `timeout` (a silent agent's thruster winds down and the rudder returns amidships)."""
    return command if age <= timeout else (0.0, 0.0)


def advance(
    states: np.ndarray, commands: np.ndarray, models: list[VesselModel], interval: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate N vessels over one control interval with commands held (eq. 1-3).

    states: (N, 9); commands: (N, 2) -> new states (N, 9) and positions at every physics
    step (N, F+1, 2), F = interval / step, for collision checks between ticks.
    """
    new = np.empty_like(states)
    fine = np.empty((len(states), int(round(interval / step)) + 1, 2))
    for k, (state, cmd, model) in enumerate(zip(states, commands, models)):
        traj = rollout(state, cmd[None, :], model, interval, step)[0]
        new[k] = traj[-1]
        new[k, 2] = np.angle(np.exp(1j * traj[-1, 2]))  # keep psi in (-pi, pi]
        fine[k] = traj[:, [X, Y]]
    return new, fine

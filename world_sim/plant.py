"""The plant: every vessel's true state integrated at the physics step; command timeouts.

Undisturbed (no `[environment]`), one `rollout` per vessel over the control interval, the
controller's own model at the fine step. Disturbed, the same rollout in pieces of
`LOAD_HOLD` s, each with the wind load of the piece's start held over it (`model.rollout`'s
`external`), and the current added to x and y: u, v, r stay relative to the water (eq. 1),
the positions are over ground. The controllers are told nothing of either.

The hold: the load moves with the hull's heading and speed, by a few per cent in a quarter
second of a hard turn (6 deg/s), and it is small beside thrust and damping (about 500 N
across a beam wind of 10 m/s against 6600 N of thrust); holding it per physics step
instead moved no position by more than a millimetre per interval (0.25 m after a minute of
full-rudder turning in a 10 m/s wind) and cost four times as
much.
"""

from __future__ import annotations

import numpy as np

from fleet.core import disturbance
from fleet.core.model import X, Y, rollout
from fleet.core.params import VesselModel

LOAD_HOLD = 0.25  # s: how long the plant holds one evaluation of the wind load


def effective_command(command: tuple[float, float], age: float, timeout: float) -> tuple[float, float]:
    """The command the actuators follow: the last one, or (0, 0) once it is older than
    `timeout` (a silent agent's thruster winds down and the rudder returns amidships)."""
    return command if age <= timeout else (0.0, 0.0)


def advance(
    states: np.ndarray,
    commands: np.ndarray,
    models: list[VesselModel],
    interval: float,
    step: float,
    current: np.ndarray | None = None,
    wind: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate N vessels over one control interval with commands held (eq. 1-3).

    states: (N, 9); commands: (N, 2) -> new states (N, 9) and positions at every physics
    step (N, F+1, 2), F = interval / step, for collision checks between ticks. current,
    wind: (2,) m/s over ground, held over the interval, or None (the paper's plant).
    """
    hold = max(1, int(round(LOAD_HOLD / step)))
    new = np.empty_like(states)
    fine = np.empty((len(states), int(round(interval / step)) + 1, 2))
    for k, (state, cmd, model) in enumerate(zip(states, commands, models)):
        if current is None and wind is None:
            traj = rollout(state, cmd[None, :], model, interval, step)[0]
        else:
            traj = disturbed(state, cmd, model, fine.shape[1] - 1, step, current, wind, hold)
        new[k] = traj[-1]
        new[k, 2] = np.angle(np.exp(1j * traj[-1, 2]))  # keep psi in (-pi, pi]
        fine[k] = traj[:, [X, Y]]
    return new, fine


def disturbed(
    state: np.ndarray,
    cmd: np.ndarray,
    model: VesselModel,
    steps: int,
    step: float,
    current: np.ndarray | None,
    wind: np.ndarray | None,
    hold: int = 1,
) -> np.ndarray:
    """One vessel's states at every physics step, (steps+1, 9), under a current and a wind,
    the wind load re-evaluated every `hold` physics steps."""
    c = np.zeros(2) if current is None else np.asarray(current, dtype=float)
    w = np.zeros(2) if wind is None else np.asarray(wind, dtype=float)
    traj = np.empty((steps + 1, 9))
    traj[0] = state
    for s in range(0, steps, hold):
        n = min(hold, steps - s)
        load = disturbance.accelerations(disturbance.wind_force(traj[s], w, c, model), model)
        piece = rollout(traj[s], cmd[None, :], model, n * step, step, external=load)[0]
        piece[:, X] += c[0] * step * np.arange(n + 1)
        piece[:, Y] += c[1] * step * np.arange(n + 1)
        traj[s : s + n + 1] = piece
    return traj

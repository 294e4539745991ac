"""The run's weather: the current (constant plus a seeded Gauss-Markov part) and the wind.

The simulator holds one `Weather`; the plant reads the current and the wind from it and
the simulator advances it once per control interval. Its random stream is seeded by
(run.seed, `_ENVIRONMENT_STREAM`), apart from the random field's and the comms' streams, so
that switching the current on moves no obstacle and no lost report.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fleet.core import disturbance
from fleet.core.params import Environment

_ENVIRONMENT_STREAM = 2  # the weather's stream (world_sim.obstacles uses 1)


@dataclass
class Weather:
    """The disturbance now: `current` and `wind`, each (2,) m/s over ground, project frame."""

    env: Environment
    seed: int
    drift: np.ndarray = field(init=False)  # the Gauss-Markov part of the current, (2,) m/s
    rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.seed, _ENVIRONMENT_STREAM])
        # started from its stationary distribution, so the statistics hold from t = 0
        self.drift = self.env.current_sigma * self.rng.standard_normal(2)

    @property
    def current(self) -> np.ndarray:
        return disturbance.vector(self.env.current_speed, self.env.current_direction) + self.drift

    @property
    def wind(self) -> np.ndarray:
        return disturbance.vector(self.env.wind_speed, self.env.wind_direction)

    def advance(self, dt: float) -> None:
        """Move the Gauss-Markov part on by dt s (one control interval)."""
        self.drift = disturbance.gauss_markov(self.drift, dt, self.env, self.rng.standard_normal(2))

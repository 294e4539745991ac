"""The simulator's lockstep barrier: tick k waits for its obstacle report and every live agent's command.

An agent whose liveliness token drops is not waited for (the simulator takes it out of
`alive`); one that has not answered after `resend` s gets its tick again (a node that has
just thawed may have missed it while its links came back); one silent for `step_timeout`
s is dropped from the barrier for good. With a deadline instead (realtime), the tick
takes whatever came by then.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from fleet.wire.messages import Command, Obstacles

log = logging.getLogger(__name__)
RESEND = 0.5  # s of wall time before a late agent gets its tick again


class Barrier:
    """What the ticks are waiting for, filled as commands and obstacle reports arrive.

    alive: the agents with a live token (the simulator keeps it current); rejoining: agents
    back from a fault, owed an answer this tick even if their token flickers meanwhile.
    """

    def __init__(self, step_timeout: float, resend: float = RESEND, clock: Callable[[], float] = time.monotonic) -> None:
        self.step_timeout, self.resend, self.clock = step_timeout, resend, clock
        self.alive: set[str] = set()
        self.rejoining: set[str] = set()
        self.commands: dict[str, Command] = {}  # each agent's newest
        self.obstacles: dict[int, Obstacles] = {}  # by tick

    def take(self, msg: Command | Obstacles) -> None:
        """File a command or an obstacle report."""
        match msg:
            case Command():
                self.commands[msg.sender] = msg
            case Obstacles():
                self.obstacles[msg.k] = msg

    def collect(
        self,
        k: int,
        poll: Callable[[], None],
        resend: Callable[[set[str]], None],
        generator_alive: Callable[[], bool],
        deadline: float | None = None,
    ) -> tuple[dict[str, Command], Obstacles]:
        """Tick k's commands by agent and its obstacle report, once every live agent has answered.

        poll: take in what has arrived (or wait a little); resend(agents): publish tick k
        again to those agents; generator_alive: whether the obstacle generator holds its
        token. deadline: a wall-clock time (realtime) instead of the barrier.
        """
        lockstep = deadline is None
        end = self.clock() + self.step_timeout if deadline is None else deadline
        resend_at = self.clock() + self.resend
        while True:
            fresh = {v: c for v, c in self.commands.items() if c.k == k}
            owed = (self.alive | self.rejoining) - set(fresh)
            if lockstep and k in self.obstacles and not owed:
                self.rejoining.clear()
                return fresh, self.pop(k)
            if lockstep and self.clock() >= resend_at:
                resend(owed)
                resend_at = self.clock() + self.resend
            if self.clock() >= end:
                self.rejoining.clear()
                if owed and lockstep:
                    late = sorted(owed)
                    log.warning("world-sim: tick %d: no command from %s in %.0f s; not waiting for them again", k, late, self.step_timeout)
                    self.alive -= owed
                if k in self.obstacles:
                    return fresh, self.pop(k)
                if not generator_alive():
                    raise RuntimeError(f"no obstacle report for tick {k}: the obstacle generator is gone")
            poll()

    def pop(self, k: int) -> Obstacles:
        """Tick k's obstacle report; older ones are dropped with it."""
        obs = self.obstacles.pop(k)
        for old in [j for j in self.obstacles if j < k]:
            del self.obstacles[old]
        return obs

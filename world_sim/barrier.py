"""The simulator's lockstep barrier: tick k waits for its obstacle report and every live agent's command.

An agent whose liveliness token drops is not waited for (the simulator takes it out of
`alive`); while some have not answered, the tick goes out again (a node that has just
thawed may have missed it while its links came back) after `resend` s or three of the run's
usual ticks, whichever is longer, and then at doubling intervals up to `RESEND_CAP`; one
silent for `step_timeout` s is dropped from the barrier for good. Every agent that has
decided the tick answers a resend by republishing its reports and command (a peer may be
waiting on one), so at 100 vessels a fixed 0.5 s resend of ticks that take seconds was
most of the bus's traffic; a resend never changes what is decided. With a deadline instead
(realtime), the tick takes whatever came by then.

In lockstep a token that drops without a fault to explain it is held in doubt for `grace`
s before the agent counts as lost (`down`, `confirm`): a process starved past its lease
(on a loaded machine, in a large peer mesh) loses its links and tokens for a moment and
gets them back, and taking it out of the barrier then would make the run depend on timing.
The tick waits meanwhile; an agent back in time was never lost. A fault's token (a kill,
a pause, announced by the simulator) and a realtime run's go at once.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from fleet.wire.messages import Command, Obstacles

log = logging.getLogger(__name__)
RESEND = 0.5  # s of wall time before a late agent gets its tick again, at the least
RESEND_CAP = 4.0  # s: the longest interval between two resends of one tick
USUAL_TICKS = 3.0  # a first resend waits at least this many usual (smoothed) ticks
USUAL_GAIN = 0.1  # the smoothing of the usual tick's wait for its answers
GRACE = 10.0  # s a lockstep agent's token may be gone, without a fault, before the agent is lost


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
        self.doubtful: dict[str, float] = {}  # agents whose token went without a fault: since when
        self.grace = GRACE
        self.usual = 0.0  # s: a lockstep tick's usual wait for its answers, smoothed
        self.resends = 0  # how many times a tick went out again

    def down(self, vessel: str, at_once: bool) -> bool:
        """An agent's token went: True if it is lost now (at_once: a fault, or realtime), else held in doubt."""
        if at_once or self.grace <= 0.0:
            self.doubtful.pop(vessel, None)
            self.alive.discard(vessel)
            return True
        self.doubtful.setdefault(vessel, self.clock())
        return False

    def up(self, vessel: str) -> bool:
        """An agent's token is there: True if it was lost (it is back), False if it never was."""
        was_lost = vessel not in self.alive and vessel not in self.doubtful
        self.doubtful.pop(vessel, None)
        self.alive.add(vessel)
        return was_lost

    def confirm(self) -> list[str]:
        """The agents in doubt for longer than the grace, now lost (out of `alive`)."""
        now = self.clock()
        gone = sorted(v for v, since in self.doubtful.items() if now - since > self.grace)
        for v in gone:
            del self.doubtful[v]
            self.alive.discard(v)
        return gone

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
        started = self.clock()
        interval = max(self.resend, USUAL_TICKS * self.usual)
        resend_at = started + interval
        while True:
            fresh = {v: c for v, c in self.commands.items() if c.k == k}
            owed = (self.alive | self.rejoining) - set(fresh)
            if lockstep and k in self.obstacles and not owed:
                self.rejoining.clear()
                self.usual += USUAL_GAIN * (self.clock() - started - self.usual)
                return fresh, self.pop(k)
            if lockstep and self.clock() >= resend_at:
                resend(owed)
                self.resends += 1
                interval = max(interval, min(2.0 * interval, RESEND_CAP))  # doubling, not past the cap (a longer first wait stays)
                resend_at = self.clock() + interval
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

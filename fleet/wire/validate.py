"""What a receiver accepts of a well-typed message: shapes, finite numbers, ranges, senders, ticks.

`messages.decode` checks types; a `Validator`, built from the scenario the receiver holds,
checks what a message says, so that no single message (an outsider's with the run key, a
buggy node's) reaches a node's logic unless it could have come from the run. The bus asks
it about every decoded message (`Bus.use`) and counts a refusal by key kind and reason:

- ``sender``: not the sender the key names (a state of another vessel, a tick not from
  the simulator), ``unknown_sender``: a vessel or node the scenario does not have;
- ``shape``: an array of the wrong shape, or lists that do not match it;
- ``nonfinite``: NaN or inf anywhere; ``range``: outside physical limits (a generous
  box around the scenario's area, the models' speeds, r/min and rudder plus a margin,
  plans no longer than the horizon), or a tick whose time is not its number's;
- ``stale`` / ``ahead``: a tick outside the window the receiver expects, ``duplicate``:
  the same message bytes it has already taken (a replay, or the simulator's resend of a
  state to a late agent that already holds it). The clock's own ticks are exempt: the
  simulator resends tick k to a node that may have missed it, and the obstacle generator
  answers a resent tick with its report again.

The window follows the clock: the newest tick taken (agents, the obstacle generator), or
the tick the simulator is at (`at`). Older than that is refused (reports may be as old as
the horizon); ahead of it is taken up to the run's last tick, since whether a message comes
before or after the tick that opens it depends on the network (a receiver frozen by SIGSTOP
wakes to the run's newer ticks and reports in any order): a rule on how far ahead, or on
how long the receiver was silent, would make a lockstep run depend on timing.
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fleet.core.model import steady_surge
from fleet.core.params import Scenario
from fleet.wire import messages
from fleet.wire.messages import Command, Event, Keys, Obstacles, Report, State, Stats, Tick

SIMULATOR, GENERATOR = "world-sim", "obstacle-gen"  # the fixed sender names of the two world nodes
MODES = frozenset({"fresh", "stale", "contact", "none"})
ROLES = frozenset({"leader", "follower"})


@dataclass(frozen=True)
class Limits:
    """The physical envelope of one scenario, generous on purpose: a bound, not a model.

    box: x0, x1, y0, y1 in m (the area grown by its own size, the detection range and
    how far a mover sails in the run);
    speed m/s; rpm r/min; delta rad; yaw rate rad/s; plan_points: the longest plan (J).
    """

    vessels: frozenset[str]
    box: tuple[float, float, float, float]
    speed: float
    rpm: float
    delta: float
    yaw_rate: float
    obstacle_speed: float
    radius: float
    interval: float
    last_tick: int
    plan_points: int
    plan_step: tuple[float, float]
    back: int

    @classmethod
    def of(cls, sc: Scenario) -> Limits:
        (x0, x1), (y0, y1) = sc.area
        c, run = sc.controller, sc.run
        movers = max((m.speed for m in sc.dynamic), default=0.0)
        grow = max(x1 - x0, y1 - y0) + c.detection_range + movers * run.duration  # movers may sail off
        models = [v.model for v in sc.vessels]
        top = max(steady_surge(p.max_rpm, p) for p in models)
        return cls(
            vessels=frozenset(v.id for v in sc.vessels),
            box=(x0 - grow, x1 + grow, y0 - grow, y1 + grow),
            speed=2.0 * top + 5.0,
            rpm=1.1 * max(p.max_rpm for p in models) + c.rpm_step,
            delta=1.5 * max(p.max_delta for p in models),
            yaw_rate=5.0,
            obstacle_speed=2.0 * movers + 5.0,
            radius=2.0 * grow,
            interval=run.control_interval,
            last_tick=math.ceil(run.duration / run.control_interval) + 1,
            plan_points=round(c.horizon / c.prediction_step) + 1,
            plan_step=(0.5 * c.prediction_step, 2.0 * c.prediction_step),
            back=math.ceil(c.horizon / run.control_interval) + 2,
        )

    def inside(self, x: float, y: float) -> bool:
        """Whether one position is inside the box (NaN never is); a table's rows: `holds`."""
        here = [float(x), float(y)]
        return self.spans(here, here)

    def holds(self, table: np.ndarray) -> bool:
        """Whether every row's x, y (its first two columns) is inside the box (`inside`, in two reductions)."""
        return not len(table) or self.spans(*_span(table[:, :2]))

    def spans(self, lo: list[float], hi: list[float]) -> bool:
        """Whether the box holds the rectangle of corners lo = [x, y] and hi = [x, y]."""
        x0, x1, y0, y1 = self.box
        return x0 <= lo[0] and hi[0] <= x1 and y0 <= lo[1] and hi[1] <= y1


def _span(table: np.ndarray) -> tuple[list[float], list[float]]:
    """Each column's least and greatest value (NaN when the column holds one) of a non-empty table."""
    return table.min(axis=0).tolist(), table.max(axis=0).tolist()


def _finite(*values: Any) -> bool:
    return all(bool(np.all(np.isfinite(v))) for v in values)


def _table(arr: np.ndarray, width: int, rows: int | None = None) -> bool:
    return arr.ndim == 2 and arr.shape[1] == width and (rows is None or arr.shape[0] == rows)


class Validator:
    """One receiving node's judge of what it hears (thread-safe: Zenoh calls it on its threads).

    It reads no clock: what it accepts is a function of the messages alone, so that a
    lockstep run does not depend on timing.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.limits = Limits.of(scenario)
        self.ref: int | None = None  # the receiver's tick
        self.taken: dict[int, set[tuple[str, str, bytes]]] = {}  # by tick: (sender, kind, digest)
        self._lock = threading.Lock()
        self._checks: dict[type, Callable[[str, Any], str | None]] = {
            Tick: self._tick,
            State: self._state,
            Obstacles: self._obstacles,
            Command: self._command,
            Report: self._report,
            Event: self._event,
            Stats: self._stats,
        }

    def at(self, k: int) -> None:
        """The receiver's own clock is at tick k (the simulator, which makes the ticks)."""
        with self._lock:
            self._advance(k)

    def check(self, key: str, msg: Any, body: bytes = b"", digest: bytes | None = None) -> str | None:
        """Why `msg`, heard on `key`, is refused (a reason of the module docstring), or None.

        body: the message's encoded bytes; a duplicate is the same bytes again. digest: a
        digest of them the caller already holds (the payload's HMAC tag, which names the
        bytes as well as a hash does), so that they are not hashed twice; else BLAKE2b."""
        judge = self._checks.get(type(msg))
        reason = judge(key, msg) if judge is not None else None
        if reason is not None or not hasattr(msg, "k"):
            return reason
        if digest is None:
            digest = hashlib.blake2b(body, digest_size=16).digest()
        with self._lock:
            return self._window(msg, digest)

    # -- the window -------------------------------------------------------------------

    def _advance(self, k: int) -> None:
        if self.ref is None or k > self.ref:
            self.ref = k
            floor = k - self.limits.back - 1
            for j in [j for j in self.taken if j < floor]:
                del self.taken[j]

    def _window(self, msg: Any, digest: bytes) -> str | None:
        k, kind = msg.k, messages.KINDS[type(msg)]
        if not 0 <= k <= self.limits.last_tick:
            return "ahead" if k > 0 else "stale"
        # the same bytes again: a replay, or a resend the receiver already holds. A different
        # message under the same (sender, kind, tick) is not a duplicate: were it one, a
        # forgery that came first would shut out the real message; the node's own checks
        # (the simulator's admission, the agents' newest-report rule) decide between them.
        mark, taken = (msg.sender, kind, digest), self.taken.get(k)
        if taken is not None and mark in taken and not isinstance(msg, Tick):
            return "duplicate"
        if self.ref is not None:
            oldest = self.ref if isinstance(msg, Tick) else self.ref - self.limits.back
            if k < oldest:
                return "stale"
        self.taken.setdefault(k, set()).add(mark)
        if isinstance(msg, Tick):
            self._advance(k)
        return None

    # -- per kind ---------------------------------------------------------------------

    def _tick(self, key: str, msg: Tick) -> str | None:
        lim = self.limits
        if msg.sender != SIMULATOR:
            return "sender"
        if not set(msg.alive) <= lim.vessels:
            return "unknown_sender"
        if abs(msg.t - msg.k * lim.interval) > 1e-6 * max(1, abs(msg.k)):
            return "range"
        return None

    def _state(self, key: str, msg: State) -> str | None:
        lim = self.limits
        if msg.sender != SIMULATOR or msg.vessel != Keys.vessel_of(key):
            return "sender"
        if msg.vessel not in lim.vessels or not set(msg.contact_ids) <= lim.vessels:
            return "unknown_sender"
        x, rows = msg.x, msg.contacts
        if x.shape != (9,) or not _table(rows, 4, len(msg.contact_ids)):
            return "shape"
        if not _finite(msg.t, x, rows):
            return "nonfinite"
        fast = max(abs(x[3]), abs(x[4])) > lim.speed or abs(x[5]) > lim.yaw_rate
        if not lim.inside(x[0], x[1]) or fast or abs(x[6]) > lim.delta or abs(x[8]) > lim.rpm:
            return "range"
        if not lim.holds(rows) or bool(np.any(np.abs(rows[:, 3]) > lim.speed)):
            return "range"
        return None

    def _obstacles(self, key: str, msg: Obstacles) -> str | None:
        lim = self.limits
        if msg.sender != GENERATOR:
            return "sender"
        c = msg.circles
        if not _table(c, 5, len(msg.ids)):
            return "shape"
        if not _finite(msg.t, c):
            return "nonfinite"
        if not lim.holds(c) or bool(np.any((c[:, 2] < 0) | (c[:, 2] > lim.radius))):
            return "range"
        if bool(np.any(np.hypot(c[:, 3], c[:, 4]) > lim.obstacle_speed)):
            return "range"
        return None

    def _command(self, key: str, msg: Command) -> str | None:
        lim = self.limits
        if msg.sender not in lim.vessels:
            return "unknown_sender"
        if msg.target.shape != (2,):
            return "shape"
        if not _finite(msg.target):
            return "nonfinite"
        if abs(msg.delta) > lim.delta or abs(msg.n) > lim.rpm or not 0.0 <= msg.T < 3600.0:
            return "range"
        if not lim.inside(msg.target[0], msg.target[1]):
            return "range"
        if not set(msg.peer_modes) <= lim.vessels or not all(m in MODES for m in msg.peer_modes.values()):
            return "range"
        return None

    def _report(self, key: str, msg: Report) -> str | None:
        lim = self.limits
        if msg.sender not in lim.vessels:
            return "unknown_sender"
        plan = msg.plan
        if not _table(plan, 2) or not 2 <= len(plan) <= lim.plan_points:
            return "shape"
        lo, hi = _span(plan)  # NaN and inf show in a column's least or greatest value
        if not all(map(math.isfinite, lo + hi)):
            return "nonfinite"
        if msg.role not in ROLES or not lim.plan_step[0] <= msg.plan_step <= lim.plan_step[1]:
            return "range"
        if not lim.inside(msg.x, msg.y) or not lim.spans(lo, hi):
            return "range"
        if abs(msg.speed) > lim.speed or abs(msg.n) > lim.rpm or abs(msg.t - msg.k * lim.interval) > 1e-6 * max(1, abs(msg.k)):
            return "range"
        return None

    def _event(self, key: str, msg: Event) -> str | None:
        members = self.limits.vessels | {SIMULATOR, GENERATOR}
        if msg.sender not in members:
            return "unknown_sender"
        if Keys.kind_of(key) == "links":
            if Keys.sender_of(key) != msg.sender:
                return "sender"
            hears = msg.data.get("hears")
            if msg.kind != "agent_ready" or msg.data.get("vessel") != msg.sender or msg.sender not in self.limits.vessels:
                return "sender"
            if not isinstance(hears, list) or not all(isinstance(h, str) and h in members for h in hears):
                return "shape"
        return None

    def _stats(self, key: str, msg: Stats) -> str | None:
        vessel = msg.name.removeprefix("vessel-agent:")
        if not (msg.sender == msg.name == GENERATOR or (msg.name != vessel and vessel == msg.sender)):
            return "sender"
        if Keys.sender_of(key) not in (None, msg.sender):
            return "sender"
        if msg.sender not in self.limits.vessels | {GENERATOR}:
            return "unknown_sender"
        return None if counters_ok(msg.counters) else "shape"


def _count(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value >= 0


def counters_ok(counters: dict[str, Any]) -> bool:
    """Whether a node's end-of-run counters have the shapes the simulator sums (numbers,
    ``links`` of per-link numbers, ``rejections`` of per-kind counts)."""
    for name, value in counters.items():
        if name == "links":
            if not isinstance(value, dict) or not all(isinstance(v, dict) and all(_count(n) for n in v.values()) for v in value.values()):
                return False
            if not all({"sent", "delivered", "dropped", "latency_mean"} <= set(v) for v in value.values()):
                return False
        elif name == "rejections":
            if not isinstance(value, dict) or not all(isinstance(v, dict) and all(_count(n) for n in v.values()) for v in value.values()):
                return False
        elif not _count(value):
            return False
    return True

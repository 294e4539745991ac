"""The node processes of a Zenoh run: started, waited for, watched, faulted and stopped.

`Child` is one node process; `Supervisor` holds the children of a run. Entering it starts
every child, leaving it stops every one (SIGTERM to its process group, SIGKILL after
`STOP_GRACE`), however the block ends. `Supervisor.run` waits for the nodes' liveliness
tokens, plays the scenario's process faults when the simulator's announcement matches one
(`fleet.tools.fault_plan`: never a fault a message alone asks for), and returns when the simulator
has ended and the others have left. On Ctrl-C or a crash every child is sent SIGTERM at
once, before this process closes its own Zenoh session, so the nodes wind down while it does.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable, Sized
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from fleet.tools.fault_plan import FaultPlan

if TYPE_CHECKING:
    from fleet.wire import messages

STOP_GRACE = 3.0  # s between SIGTERM and SIGKILL when stopping a child
POLL = 0.05  # s between two looks at the children while the run goes on
STARTUP_POLL = 0.02  # s between two looks while waiting for the tokens
# An agent ended by one of these was stopped from outside (an operator, a test, the OOM
# killer), not by its own fault: while this session has not yet heard the clock, the
# simulator (which may already have started it) decides whether the agent is lost to the
# run or never came up, and `wait_up` names it in either case. Any other exit at start-up
# (a Python error, SIGSEGV, SIGABRT) is a crash of the start.
KILLED_FROM_OUTSIDE = frozenset({signal.SIGKILL, signal.SIGTERM, signal.SIGINT, signal.SIGHUP})

Progress = Callable[[float, float], None]


def _die_with_parent() -> None:
    """In the child, before exec: ask the kernel for SIGTERM when the launcher dies."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


@dataclass
class Child:
    """A node process of the run."""

    name: str
    argv: list[str]
    proc: subprocess.Popen | None = None
    critical: bool = False  # the run cannot go on without it
    optional: bool = False  # a viewer: its exit never fails the run
    log: list[str] = field(default_factory=list)
    stopping: bool = False  # SIGTERM sent: a second one could cut its clean-up short

    def start(self, env: dict[str, str], log_dir: Path) -> None:
        log_dir.mkdir(parents=True, exist_ok=True)
        stream = open(log_dir / f"{self.name.replace(':', '-')}.log", "wb")
        self.proc = subprocess.Popen(
            self.argv, stdout=stream, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
            start_new_session=True, preexec_fn=_die_with_parent,
        )
        stream.close()

    def stop(self) -> None:
        """SIGTERM its process group, once; a paused node is continued first so it hears it."""
        if self.stopping or self.proc is None or self.proc.poll() is not None:
            return
        self.stopping = True
        try:
            os.killpg(self.proc.pid, signal.SIGCONT)
            os.killpg(self.proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass


def node_argv(module: str, *args: str) -> list[str]:
    """A fresh interpreter running a node's entry point (never a fork of this process)."""
    return [sys.executable, "-m", module, *args]


def stop_all(children: list[Child], grace: float = STOP_GRACE) -> None:
    """SIGTERM every child's process group, then SIGKILL what is left after `grace`."""
    for ch in children:
        ch.stop()
    deadline = time.monotonic() + grace
    for ch in children:
        if ch.proc is None:
            continue
        try:
            ch.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(ch.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        ch.proc.wait()


def ended(ch: Child) -> str:
    """' (killed by signal N)' or ' (exit status N)' for a child that has ended, else ''."""
    code = None if ch.proc is None else ch.proc.poll()
    if code is None:
        return ""
    return f" (killed by signal {-code})" if code < 0 else f" (exit status {code})"


def wait_until(deadline: float, children: list[Child]) -> None:
    """Wait for each child's exit, all of them by `deadline` (monotonic s); never raises."""
    for ch in children:
        if ch.proc is not None:
            try:
                ch.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


class Supervisor:
    """The children of one run on this machine; a context manager that starts and stops them.

    children[0] is the simulator: the run lasts as long as it does. agent_args: each
    vessel's agent arguments, to start a fresh agent when the simulator announces a rejoin.
    """

    def __init__(
        self, children: list[Child], env: dict[str, str], log_dir: Path, agent_args: dict[str, list[str]], plan: FaultPlan | None = None
    ) -> None:
        self.children = children
        self.plan = plan or FaultPlan((), 1.0)
        self.env = env
        self.log_dir = log_dir
        self.agent_args = agent_args
        self.started = time.monotonic()  # reset when the children start

    def __enter__(self) -> Supervisor:
        self.started = time.monotonic()
        try:
            for ch in self.children:
                ch.start(self.env, self.log_dir)
        except BaseException:  # Ctrl-C half-way through: `with` will not call __exit__
            stop_all(self.children)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        stop_all(self.children)

    @property
    def sim(self) -> Child:
        return self.children[0]

    def run(self, conf: object, keys: messages.Keys, holders: dict[str, Child], startup_timeout: float, progress: Progress | None, duration: float) -> None:
        """Supervise the run over a Zenoh session of its own (`conf`), to the simulator's end.

        holders: liveliness key -> the child that declares it; every one must come up within
        `startup_timeout` s of the children's start, except an optional child that exited meanwhile.
        Raises RuntimeError when a node crashes, fails to come up, or the simulator fails;
        on any exception (Ctrl-C too) every child is sent SIGTERM before the session closes.
        """
        from fleet.wire import messages, zenoh_bus

        ticks: deque[messages.Tick] = deque()
        faults: deque[messages.Event] = deque()
        alive: set[str] = set()
        key = self.env.get("FLEET_RUN_KEY", "").encode() or None  # the run's key: hear the signed clock and events
        with zenoh_bus.ZenohBus("fleet", conf, key=key) as bus:  # type: ignore[arg-type]
            try:
                bus.subscribe(keys.clock, messages.Tick, ticks.append)
                bus.subscribe(keys.events, messages.Event, lambda m: faults.append(m) if m.kind == "fault" else None)
                bus.watch(keys.alive_all, lambda key, up: (alive.add if up else alive.discard)(key))
                self.wait_up(alive, dict(holders), startup_timeout, ticks)
                while self.sim.proc is not None and self.sim.proc.poll() is None:
                    while ticks:
                        tick = ticks.popleft()
                        self.plan.hear_tick(tick.sender, tick.t)
                    while faults:
                        event = faults.popleft()
                        # the simulator announces a fault at its own time, sealed with the run's
                        # key like its ticks: its clock has reached t, whatever order this
                        # session's subscriber threads delivered the two in (any other sender
                        # moves no clock, and `admit` refuses it)
                        self.plan.hear_tick(event.sender, event.t)
                        planned = self.plan.admit(event.sender, event.t, event.data)
                        if planned is not None:
                            self.play_fault(*planned)
                    self.check(during_startup=False)
                    if progress is not None and self.plan.clock > 0:
                        progress(self.plan.clock, duration)
                    time.sleep(POLL)
                self.finish()
            except BaseException:
                self.terminate()  # the nodes stop while this session closes, not after
                raise

    def wait_up(self, alive: set[str], holders: dict[str, Child], timeout: float, ticks: Sized = ()) -> None:
        """Return once every key of `holders` is in `alive` (filled by a liveliness watcher),
        or once the clock has been heard (`ticks`): the simulator starts it only when it has
        seen every node up, and this session's view of the tokens may lag behind (an agent
        killed after the run began is then lost to the run, not a crash of the start)."""
        while not holders.keys() <= alive and not len(ticks):
            for key, ch in list(holders.items()):
                if ch.optional and ch.proc is not None and ch.proc.poll() is not None:
                    del holders[key]  # a viewer that could not start never holds up the run
            self.check(during_startup=True)
            if time.monotonic() - self.started > timeout:
                from fleet.wire import messages

                missing = sorted(holders.keys() - alive, key=lambda k: messages.Keys.token_of(k)[1])
                names = ", ".join(messages.Keys.token_of(k)[1] + ended(holders[k]) for k in missing)
                raise RuntimeError(f"nodes did not come up within {timeout:.0f} s: {names}")
            time.sleep(STARTUP_POLL)

    def finish(self) -> None:
        """The simulator has ended: raise if it failed, else give every other node time to leave."""
        sim = self.sim
        if sim.proc is not None and sim.proc.returncode != 0:
            raise RuntimeError(f"world-sim exited with status {sim.proc.returncode}; see {self.log_dir}")
        for ch in self.children:
            if ch.optional and ch.proc is not None:
                try:
                    ch.proc.wait(timeout=30)  # a viewer drains the last ticks and writes its footer
                except subprocess.TimeoutExpired:
                    pass
        # The run is over: the other nodes leave on their own once they hear it.
        wait_until(time.monotonic() + STOP_GRACE, self.children)

    def terminate(self) -> None:
        """SIGTERM every child now, without waiting (leaving the block waits, then kills)."""
        for ch in self.children:
            ch.stop()

    def play_fault(self, vessel: str, what: str) -> None:
        """Carry out a process fault of the scenario: signals, or a fresh agent."""
        name = f"vessel-agent:{vessel}"
        if what == "rejoin" and vessel in self.agent_args:
            generation = sum(ch.name.startswith(name) for ch in self.children)
            child = Child(f"{name}#{generation}", node_argv("vessel_agent.main", *self.agent_args[vessel]))
            child.start(self.env, self.log_dir)
            self.children.append(child)
            return
        signum = {"kill": signal.SIGKILL, "restart": signal.SIGKILL, "pause": signal.SIGSTOP, "resume": signal.SIGCONT}.get(what)
        running = [ch for ch in self.children if ch.name.split("#")[0] == name and ch.proc is not None and ch.proc.poll() is None]
        if signum is None or not running:
            return
        try:
            os.killpg(running[-1].proc.pid, signum)  # type: ignore[union-attr]
        except ProcessLookupError:
            pass

    def check(self, during_startup: bool) -> None:
        """Raise if a child crashed: any exit of a critical node, a non-zero exit of an agent."""
        for ch in self.children:
            if ch.proc is None or ch.optional:
                continue
            code = ch.proc.poll()
            if code is None:
                continue
            if ch.critical and code != 0:
                raise RuntimeError(f"{ch.name} exited with status {code}")
            if code > 0 or (during_startup and code != 0 and -code not in KILLED_FROM_OUTSIDE):
                raise RuntimeError(f"{ch.name} crashed (exit status {code})")

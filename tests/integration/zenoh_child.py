"""A ZenohBus in a child process, driven step by step from a test (`tests/integration/test_zenoh_bus.py`).

The child is a fresh interpreter running this file as a script (``python zenoh_child.py
child NAME CONFIG_JSON``; never a fork after `zenoh.open`). It reads one JSON command a line
on stdin and answers with JSON lines on stdout. `Child` starts one and waits on its answers;
`Collector` records what this process's callbacks received. Every wait is bounded by `TIMEOUT`.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fleet.wire import messages

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve()
TIMEOUT = 10.0  # the bound of every wait: a healthy run takes milliseconds


# -- messages ---------------------------------------------------------------------


def sample_report(sender: str = "a", k: int = 3) -> messages.Report:
    return messages.Report(
        sender=sender,
        k=k,
        t=k * 0.5,
        role="leader",
        x=12.5,
        y=-3.25,
        course=0.7853981633974483,
        speed=2.1,
        n=850.0,
        arrived=False,
        plan=np.linspace(0.0, 1.0, 60).reshape(30, 2) * np.pi,
        plan_step=0.5,
    )


def sample_tick(k: int = 4) -> messages.Tick:
    return messages.Tick(sender="world-sim", k=k, t=k * 0.5, alive=("a", "b"), done=False)


EXPECT = {"report": messages.Report, "tick": messages.Tick, "none": None}


# -- the child process ------------------------------------------------------------


def child_main(name: str, conf_json: str) -> None:
    """A ZenohBus driven by JSON lines on stdin; events as JSON lines on stdout."""
    from fleet.wire import zenoh_bus

    out_lock = threading.Lock()

    def emit(**event: Any) -> None:
        with out_lock:
            sys.stdout.write(json.dumps(event) + "\n")
            sys.stdout.flush()

    bus = zenoh_bus.ZenohBus(name, zenoh_bus.config(**json.loads(conf_json)))
    try:
        emit(ev="ready", pid=os.getpid())
        for line in sys.stdin:
            cmd = json.loads(line)
            op = cmd["op"]
            if op == "exit":
                break
            if op == "token":
                bus.token(cmd["key"])
            elif op == "watch":
                bus.watch(cmd["pattern"], lambda key, alive: emit(ev="alive", key=key, alive=alive))
            elif op == "subscribe":

                def on_msg(msg: Any, tag: str = cmd.get("tag", "")) -> None:
                    emit(ev="msg", tag=tag, hex=messages.encode(msg).hex())

                bus.subscribe(cmd["pattern"], EXPECT[cmd.get("expect", "none")], on_msg)
            elif op == "publish":
                bus.publish(cmd["key"], messages.decode(bytes.fromhex(cmd["hex"])))
            elif op == "publish_raw":
                bus.publish_raw(cmd["key"], bytes.fromhex(cmd["hex"]))
            elif op == "serve":
                bus.serve(cmd["key"], bytes.fromhex(cmd["hex"]))
            elif op == "query":
                got = bus.query(cmd["key"], timeout=cmd.get("timeout", 1.0))
                emit(ev="reply", hex=None if got is None else got.hex())
            elif op == "rejected":
                emit(ev="rejected", counts=dict(bus.rejected))
            else:
                raise ValueError(f"unknown op {op!r}")
            emit(ev="ok", op=op)
    finally:
        bus.close()
        emit(ev="closed")


class Child:
    """A child process running `child_main`, with its events on a queue."""

    def __init__(self, name: str, **conf: Any) -> None:
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.name = name
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE), "child", name, json.dumps(conf)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            cwd=str(ROOT),
        )
        self.events: queue.Queue[dict[str, Any]] = queue.Queue()
        self.backlog: list[dict[str, Any]] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.expect(lambda e: e["ev"] == "ready")

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.events.put(json.loads(line))
        self.events.put({"ev": "eof"})

    def send(self, op: str, **args: Any) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps({"op": op, **args}) + "\n")
        self.proc.stdin.flush()

    def do(self, op: str, **args: Any) -> dict[str, Any]:
        """Send a command and wait for its acknowledgement (an answer event comes before it)."""
        self.send(op, **args)
        return self.expect(lambda e: e["ev"] == "ok" and e["op"] == op)

    def expect(self, pred: Callable[[dict[str, Any]], bool], timeout: float = TIMEOUT) -> dict[str, Any]:
        """The first event (kept ones first) that satisfies pred; the others are kept."""
        for i, e in enumerate(self.backlog):
            if pred(e):
                return self.backlog.pop(i)
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"{self.name}: no matching event within {timeout} s; kept {self.backlog}")
            try:
                e = self.events.get(timeout=left)
            except queue.Empty:
                continue
            if e["ev"] == "eof":
                raise AssertionError(f"{self.name}: exited (rc {self.proc.poll()}) while waiting; kept {self.backlog}")
            if pred(e):
                return e
            self.backlog.append(e)

    def stop(self) -> None:
        """Ask the child to close its bus and exit; kill it if it does not."""
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, signal.SIGCONT)
                self.send("exit")
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired, ValueError):
                self.proc.kill()
                self.proc.wait(timeout=5)
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                if f is not None:
                    f.close()
            except OSError:
                pass


class Collector:
    """Thread-safe record of what callbacks received, with bounded waits on it."""

    def __init__(self) -> None:
        self.items: list[Any] = []
        self.cond = threading.Condition()

    def __call__(self, *item: Any) -> None:
        with self.cond:
            self.items.append(item[0] if len(item) == 1 else item)
            self.cond.notify_all()

    def wait_for(self, pred: Callable[[list[Any]], bool], timeout: float = TIMEOUT) -> list[Any]:
        deadline = time.monotonic() + timeout
        with self.cond:
            while not pred(self.items):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"condition not met within {timeout} s; got {self.items}")
                self.cond.wait(left)
            return list(self.items)


def alive_state(events: list[tuple[str, bool]], key: str) -> bool | None:
    """The last liveliness state seen for key."""
    last = None
    for k, alive in events:
        if k == key:
            last = alive
    return last


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "child":
        child_main(sys.argv[2], sys.argv[3])
    else:
        sys.exit(f"usage: python {HERE.name} child NAME CONFIG_JSON")

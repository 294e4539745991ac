"""What one received message costs its receiver, in one process: unseal, decode, check.

    python benchmarks/codec.py [--rounds 200] [--vessels 30]

Builds the messages an agent of `fleet-30` hears in a tick (the peers' reports with a
31-point plan, its state with radar contacts, the obstacles), sealed with a run key, and
times each step of `Bus.deliver` on them with the run's validator, as thread CPU (so
preemption by other processes is not in it). Prints a markdown table, us per message.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from fleet.config.scenario import load
from fleet.core.report import Report
from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus
from fleet.wire.messages import Obstacles, State
from fleet.wire.validate import Validator

ROOT = Path(__file__).resolve().parent.parent


def inputs(vessels: int, rounds: int) -> list[tuple[str, type, object]]:
    """(key, class, message) of every message heard in `rounds` ticks."""
    keys, plan = messages.Keys("bench"), np.cumsum(np.ones((31, 2)), axis=0) * 5.0
    out: list[tuple[str, type, object]] = []
    for k in range(1, rounds + 1):
        for i in range(1, vessels):
            r = Report(sender=f"f{i:02d}", k=k, t=float(k), role="follower", x=10.0 * i, y=20.0, course=0.3, speed=9.0, n=3000.0, arrived=False, plan=plan + i, plan_step=0.5)
            out.append((keys.report(r.sender), Report, r))
        ids = tuple(f"f{i:02d}" for i in range(2, 8))
        state = State(sender="world-sim", k=k, t=float(k), vessel="f01", x=np.r_[0.0, 0.0, 1.0, 9.0, 0.0, 0.0, 0.0, 0.0, 3000.0], contact_ids=ids, contacts=np.ones((len(ids), 4)))
        out.append((keys.state("f01"), State, state))
        out.append((keys.obstacles, Obstacles, Obstacles(sender="obstacle-gen", k=k, t=float(k), ids=tuple(f"o{j}" for j in range(30)), circles=np.ones((30, 5)))))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=200)
    ap.add_argument("--vessels", type=int, default=30)
    a = ap.parse_args()
    scenario, run_key = load(ROOT / "scenarios" / "fleet-30.toml"), os.urandom(32)
    heard = [(key, cls, msg, messages.seal(messages.encode(msg), key, run_key)) for key, cls, msg in inputs(a.vessels, a.rounds)]
    bodies = [messages.unseal(p, key, run_key) for key, _, _, p in heard]
    judge = Validator(scenario)
    steps = {
        "encode + seal": lambda: [messages.seal(messages.encode(m), key, run_key) for key, _, m, _ in heard],
        "unseal": lambda: [messages.unseal(p, key, run_key) for key, _, _, p in heard],
        "decode": lambda: [messages.decode(b, cls) for (_, cls, _, _), b in zip(heard, bodies, strict=True)],
        # the tag names the bytes, as in `Bus.deliver`
        "check": lambda: [judge.check(key, m, b, p[len(b) :]) for (key, _, m, p), b in zip(heard, bodies, strict=True)],
    }
    rows = []
    for name, step in steps.items():
        started = time.thread_time()
        step()
        rows.append((name, 1e6 * (time.thread_time() - started) / len(heard)))
    bus = MemoryBus(Hub(), "bench", key=run_key)
    bus.use(Validator(scenario))
    started = time.thread_time()
    for key, cls, _, payload in heard:
        bus.deliver(key, payload, cls, lambda _msg: None)
    rows.append(("Bus.deliver (unseal, decode, check, meters)", 1e6 * (time.thread_time() - started) / len(heard)))
    print(f"{len(heard)} messages: {a.vessels - 1} reports, a state and the obstacles per tick, {a.rounds} ticks; thread CPU per message\n")
    print("| step | us per message |\n|---|---:|")
    for name, us in rows:
        print(f"| {name} | {us:.1f} |")


if __name__ == "__main__":
    main()

"""Round-trip latency of `fleet.wire.zenoh_bus.ZenohBus` between two OS processes on loopback.

This process listens on a free port and publishes a ~600 B `messages.Report`; an echo
process (a fresh interpreter, this file with ``--echo``) connects to it, receives the
Report through its subscriber callback, hands it to its main loop through a queue (as
every node does), and publishes it back; the clock stops when this process's subscriber
has decoded the echo. Codec included, both ways. Every round trip waits for the previous
one (lockstep), so this is latency, not throughput.

Variants (`VARIANTS`): the publishers' ``priority`` and ``express`` (sent at once, not
batched), interleaved round trip by round trip so that they share the machine's load; and
``via_router`` (both ends clients of a `fleet.wire.zenoh_bus.router` in a third process,
instead of peer to peer). `fleet.wire.zenoh_bus` uses REAL_TIME + express for the lockstep keys.

Measured (2 cores, other work running, load 4-6; n = 1000 per variant), p50 / p99 µs:
peer-peer REAL_TIME+express 280-500 / 1000-4000; REAL_TIME without express 400-1200
(consistently the slowest); DATA with or without express about as REAL_TIME+express;
through the router about 600 / 2000-7000.

Run ``python benchmarks/bus_latency.py [-n 500]``: prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

RUN = "bench"
# Variant name -> (priority, express). Each variant has its own ping and pong keys, and the
# round trips cycle through the variants, so they share whatever load the machine has.
VARIANTS: dict[str, tuple[str, bool]] = {
    "rt-express": ("REAL_TIME", True),
    "rt": ("REAL_TIME", False),
    "data": ("DATA", False),
    "data-express": ("DATA", True),
}


def _ping(variant: str) -> str:
    return f"fleet/{RUN}/{variant}/vessel/a/report"  # what this process publishes


def _pong(variant: str) -> str:
    return f"fleet/{RUN}/{variant}/vessel/b/report"  # what the echo publishes back


def _qos(key: str) -> dict[str, Any]:
    import zenoh

    priority, express = VARIANTS[key.split("/")[2]]
    return {
        "congestion_control": zenoh.CongestionControl.BLOCK,
        "priority": getattr(zenoh.Priority, priority),
        "express": express,
    }


def _report(sender: str, k: int):  # noqa: ANN202
    import numpy as np

    from fleet.wire import messages

    return messages.Report(
        sender=sender, k=k, t=0.5 * k, role="follower", x=1.0, y=2.0, course=0.3, speed=2.0, n=800.0,
        arrived=False, plan=np.linspace(0.0, 100.0, 60).reshape(30, 2), plan_step=0.5,
    )  # fmt: skip


def _echo(conf: dict[str, Any]) -> None:
    import dataclasses

    from fleet.wire import messages, zenoh_bus

    bus = zenoh_bus.ZenohBus("echo", zenoh_bus.config(**conf), qos=_qos)
    inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
    try:
        for v in VARIANTS:
            bus.subscribe(_ping(v), messages.Report, lambda m, v=v: inbox.put((v, m)))
        bus.token(f"fleet/{RUN}/alive/agent/b")
        print("ready", flush=True)
        while True:
            v, msg = inbox.get()
            if msg.k < 0:
                break
            bus.publish(_pong(v), dataclasses.replace(msg, sender="b"))
    finally:
        bus.close()


def round_trip_latency(n: int = 500, via_router: bool = False, warmup: int = 50) -> dict:
    """p50/p99/mean/max µs of n publish -> echo process -> publish-back round trips, per variant.

    Returns {"bytes": ..., "via_router": ..., "n": ..., variant: {"p50_us", "p99_us",
    "mean_us", "max_us"}} for each of `VARIANTS`; "p50_us"/"p99_us" at the top level are
    those of what `fleet.wire.zenoh_bus` uses for lockstep keys (REAL_TIME, express).
    """
    import numpy as np

    from fleet.wire import messages, zenoh_bus

    endpoint = f"tcp/127.0.0.1:{zenoh_bus.free_port()}"
    procs: list[subprocess.Popen] = []
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))

    def spawn(*args: str) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, __file__, *args], stdout=subprocess.PIPE, text=True, env=env)
        procs.append(p)
        assert p.stdout is not None and p.stdout.readline().strip() == "ready", f"{args[0]} did not start"
        return p

    if via_router:
        spawn("--router", endpoint)
        mine = theirs = {"mode": "client", "connect": [endpoint]}
    else:
        mine, theirs = {"mode": "peer", "listen": [endpoint]}, {"mode": "peer", "connect": [endpoint]}
    bus = zenoh_bus.ZenohBus("ping", zenoh_bus.config(**mine), qos=_qos)
    try:
        got = threading.Event()
        alive = threading.Event()
        for v in VARIANTS:
            bus.subscribe(_pong(v), messages.Report, lambda m: got.set())
        bus.watch(f"fleet/{RUN}/alive/agent/b", lambda k, a: alive.set() if a else None)
        spawn("--echo", json.dumps(theirs))
        if not alive.wait(10.0):
            raise TimeoutError("the echo process never showed up")
        msg = _report("a", 0)
        names = list(VARIANTS)
        times: dict[str, list[float]] = {v: [] for v in names}
        for i in range(len(names) * (warmup + n)):
            v = names[i % len(names)]
            got.clear()
            t0 = time.perf_counter_ns()
            bus.publish(_ping(v), msg)
            if not got.wait(5.0):
                raise TimeoutError(f"round trip {i} lost")
            if i >= len(names) * warmup:
                times[v].append((time.perf_counter_ns() - t0) / 1e3)
        bus.publish(_ping(names[0]), _report("a", -1))
        out: dict[str, Any] = {"n": n, "bytes": len(messages.encode(msg)), "via_router": via_router}
        for v, ts in times.items():
            us = np.array(ts)
            out[v] = {
                "p50_us": float(np.percentile(us, 50)),
                "p99_us": float(np.percentile(us, 99)),
                "mean_us": float(us.mean()),
                "max_us": float(us.max()),
            }
        out["p50_us"], out["p99_us"] = out["rt-express"]["p50_us"], out["rt-express"]["p99_us"]
        return out
    finally:
        bus.close()
        for p in procs[::-1]:  # the echo ends on its own (k < 0); the router on SIGTERM
            try:
                if "--router" in p.args:
                    p.terminate()
                p.wait(timeout=3)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=3)


def _router(endpoint: str) -> None:
    import signal

    from fleet.wire import zenoh_bus

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = zenoh_bus.router([endpoint])
    try:
        print("ready", flush=True)
        while not stop.wait(0.2):
            pass
    finally:
        session.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=500, help="round trips per variant (default 500)")
    ap.add_argument("--echo", metavar="CONF", help=argparse.SUPPRESS)
    ap.add_argument("--router", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.echo:
        _echo(json.loads(args.echo))
        return
    if args.router:
        _router(args.router)
        return
    print("| topology | priority, express | bytes | p50 µs | p99 µs | mean µs | max µs |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: |")
    for via_router in (False, True):
        r = round_trip_latency(args.n, via_router=via_router)
        topo = "client-router-client" if via_router else "peer-peer"
        for v, (priority, express) in VARIANTS.items():
            q = r[v]
            print(
                f"| {topo} | {priority}{', express' if express else ''} | {r['bytes']} | {q['p50_us']:.0f} "
                f"| {q['p99_us']:.0f} | {q['mean_us']:.0f} | {q['max_us']:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()

"""Round-trip latency of `fleet.zenoh_bus.ZenohBus` between two OS processes on loopback.

This process listens on a free port and publishes a ~600 B `messages.Report`; an echo
process (a fresh interpreter, this file with ``--echo``) connects to it, receives the
Report through its subscriber callback, hands it to its main loop through a queue (as
every node does), and publishes it back; the clock stops when this process's subscriber
has decoded the echo. Codec included, both ways. Every round trip waits for the previous
one (lockstep), so this is latency, not throughput.

Variants: ``express`` (True: not held for batching) and ``priority`` of the publishers,
and ``via_router`` (both ends are clients of a `fleet.zenoh_bus.router` in a third
process, instead of peer to peer).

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
PING_KEY = f"fleet/{RUN}/vessel/a/report"  # what this process publishes
PONG_KEY = f"fleet/{RUN}/vessel/b/report"  # what the echo publishes back


def _qos(express: bool, priority: str):  # noqa: ANN202
    import zenoh

    def qos(key: str) -> dict[str, Any]:
        return {
            "congestion_control": zenoh.CongestionControl.BLOCK,
            "priority": getattr(zenoh.Priority, priority),
            "express": express,
        }

    return qos


def _report(sender: str, k: int):  # noqa: ANN202
    import numpy as np

    from fleet import messages

    return messages.Report(
        sender=sender, k=k, t=0.5 * k, role="follower", x=1.0, y=2.0, course=0.3, speed=2.0, n=800.0,
        arrived=False, plan=np.linspace(0.0, 100.0, 60).reshape(30, 2), plan_step=0.5,
    )  # fmt: skip


def _echo(conf: dict[str, Any], express: bool, priority: str) -> None:
    import dataclasses

    from fleet import messages, zenoh_bus

    bus = zenoh_bus.ZenohBus("echo", zenoh_bus.config(**conf), qos=_qos(express, priority))
    inbox: queue.Queue[Any] = queue.Queue()
    try:
        bus.subscribe(PING_KEY, messages.Report, inbox.put)
        bus.token(f"fleet/{RUN}/alive/agent/b")
        print("ready", flush=True)
        while True:
            msg = inbox.get()
            if msg.k < 0:
                break
            bus.publish(PONG_KEY, dataclasses.replace(msg, sender="b"))
    finally:
        bus.close()


def round_trip_latency(n: int = 500, express: bool = True, priority: str = "REAL_TIME", via_router: bool = False, warmup: int = 50) -> dict:
    """p50/p99/mean/max µs of n publish -> echo process -> publish-back round trips."""
    import numpy as np

    from fleet import messages, zenoh_bus

    port = zenoh_bus.free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    procs: list[subprocess.Popen] = []
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))

    def spawn(*args: str) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, __file__, *args], stdout=subprocess.PIPE, text=True, env=env)
        procs.append(p)
        return p

    if via_router:
        router = spawn("--router", endpoint)
        assert router.stdout is not None and router.stdout.readline().strip() == "ready"
        mine = {"mode": "client", "connect": [endpoint]}
        theirs = mine
    else:
        mine = {"mode": "peer", "listen": [endpoint]}
        theirs = {"mode": "peer", "connect": [endpoint]}
    bus = zenoh_bus.ZenohBus("ping", zenoh_bus.config(**mine), qos=_qos(express, priority))
    try:
        got = threading.Event()
        alive = threading.Event()
        bus.subscribe(PONG_KEY, messages.Report, lambda m: got.set())
        bus.watch(f"fleet/{RUN}/alive/agent/b", lambda k, a: alive.set() if a else None)
        echo = spawn("--echo", json.dumps(theirs), json.dumps(express), priority)
        assert echo.stdout is not None and echo.stdout.readline().strip() == "ready"
        if not alive.wait(10.0):
            raise TimeoutError("the echo process never showed up")
        msg = _report("a", 0)
        size = len(messages.encode(msg))
        times = []
        for i in range(warmup + n):
            got.clear()
            t0 = time.perf_counter_ns()
            bus.publish(PING_KEY, msg)
            if not got.wait(5.0):
                raise TimeoutError(f"round trip {i} lost")
            if i >= warmup:
                times.append((time.perf_counter_ns() - t0) / 1e3)
        bus.publish(PING_KEY, _report("a", -1))
        us = np.array(times)
        return {
            "n": n,
            "bytes": size,
            "express": express,
            "priority": priority,
            "via_router": via_router,
            "p50_us": float(np.percentile(us, 50)),
            "p99_us": float(np.percentile(us, 99)),
            "mean_us": float(us.mean()),
            "max_us": float(us.max()),
        }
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

    from fleet import zenoh_bus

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
    ap.add_argument("-n", type=int, default=500)
    ap.add_argument("--echo", nargs=3, metavar=("CONF", "EXPRESS", "PRIORITY"), help=argparse.SUPPRESS)
    ap.add_argument("--router", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.echo:
        _echo(json.loads(args.echo[0]), json.loads(args.echo[1]), args.echo[2])
        return
    if args.router:
        _router(args.router)
        return
    print("| topology | priority | express | bytes | p50 µs | p99 µs | mean µs | max µs |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: |")
    for via_router, priority, express in (
        (False, "REAL_TIME", True),
        (False, "REAL_TIME", False),
        (False, "DATA", False),
        (True, "REAL_TIME", True),
    ):
        r = round_trip_latency(args.n, express=express, priority=priority, via_router=via_router)
        topo = "client-router-client" if via_router else "peer-peer"
        print(
            f"| {topo} | {priority} | {express} | {r['bytes']} | {r['p50_us']:.0f} | {r['p99_us']:.0f} "
            f"| {r['mean_us']:.0f} | {r['max_us']:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

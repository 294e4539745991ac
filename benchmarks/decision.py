"""Time one CAS decision (`vessel_agent.cas.decide`) per prediction step and backend.

The paper's control set (99 candidates, 15 s horizon), 30 obstacles (3 of them moving) and
2 peers, every obstacle inside the safety range so none is dropped. Each (step, backend)
runs in its own process pinned to CPU 0, so that the numpy backend never imports numba
(``FLEET_NO_NUMBA=1``) and start-up is measured as a vessel process would pay it.

Prints two markdown tables: decision time, and start-up (import plus the first decision)
with a cold numba cache, a warm one, and numpy. Run as ``python benchmarks/decision.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported inside the functions, so that the worker can time its imports
    import numpy as np

    from vessel_agent.cas import Peer

ROOT = Path(__file__).resolve().parent.parent
STEPS = (0.5, 0.2)
PLANT_STEP = 0.05  # the plant's physics step (`Run.physics_step`)


def scenario(seed: int = 7) -> tuple[list[np.ndarray], np.ndarray, list[Peer]]:
    """States (9,), obstacles (M, 5) and peers for the benchmark, seeded."""
    import numpy as np

    from fleet.core.model import initial_state
    from vessel_agent.cas import Peer

    rng = np.random.default_rng(seed)
    # Inside d_r + reach of the start, so `cas.relevant` keeps all 30, and clear of the
    # start by 60 m as Test one's random field is, so that eq. 9 does not prune every
    # candidate.
    obstacles = np.zeros((30, 5))
    count = 0
    while count < 30:
        x, y, radius = rng.uniform(40.0, 320.0), rng.uniform(-170.0, 170.0), rng.uniform(5.0, 25.0)
        if np.hypot(x, y) - radius >= 60.0:
            obstacles[count, :3] = x, y, radius
            count += 1
    obstacles[:3, 3:] = rng.uniform(-5.0, 5.0, (3, 2))  # 3 movers
    states = []
    for _ in range(16):
        x0 = initial_state(0.0, rng.uniform(-20.0, 20.0), rng.uniform(-0.3, 0.3))
        x0[3], x0[5], x0[8] = rng.uniform(6.0, 9.0), rng.uniform(-0.05, 0.05), 3000.0
        states.append(x0)
    times = np.arange(31) * 0.5
    peers = [
        Peer("f1", times, np.c_[-60.0 + 8.0 * times, -60.0 + 0.5 * times], 3.51 + 10.0),
        Peer("f2", times, np.c_[-60.0 + 8.0 * times, 60.0 - 0.5 * times], 3.51 + 10.0),
    ]
    return states, obstacles, peers


def worker(
    step: float, decisions: int, warmup: int, follower: bool = False, colregs: bool = False, unwind: bool = False, hard: bool = False, slots: int = 0
) -> dict:
    """Time decisions at one prediction step in this process; return the numbers.

    follower: a follower's decision instead ("track"): a slot track for f5, which also adds
    the slower held thrust levels, from 4000 r/min: 55 of eq. 5-7 (the top of the thrust axis) plus 33 slower, 88 candidates.
    colregs: the COLREGs term on (weight 1), with a target ship head-on 400 m ahead at 8 m/s
    besides the 3 movers (which are target ships too). unwind: a follower deep in a one-way
    turn (`vessel_agent.turning`), every rudder step also weighed as a ramp. hard: a follower
    whose last rudder command is 20 deg, so that easing the helm to 0 is beyond one interval's
    reach and its candidates (`control_set.easing`, 9 of them) are in the decision. slots:
    the leader's formation window over this many followers' slots, a V at 70 m spacing
    (`cost.formation_window`; 0: none)."""
    t_start = time.perf_counter()
    import numpy as np

    from fleet.core import kernels
    from fleet.core.model import rollout
    from fleet.core.params import Controller, VesselModel
    from vessel_agent import control_set
    from vessel_agent.cas import decide

    t_import = time.perf_counter()
    p = VesselModel()
    c = dataclasses.replace(Controller(), prediction_step=step)
    states, obstacles, peers = scenario()
    if colregs:
        c = dataclasses.replace(c, weights=dataclasses.replace(c.weights, colregs=1.0))
        obstacles = np.vstack([obstacles, [400.0, 5.0, 20.0, -8.0, 0.0]])
    target = np.array([1500.0, 0.0])
    last = ((math.radians(20.0) if hard else 0.0), 4000.0) if follower else (0.0, 3000.0)
    steps = int(round(c.horizon / step))
    ref = np.c_[np.linspace(0.0, 9.5 * c.horizon, steps + 1), np.full(steps + 1, 20.0)] if follower else None
    rank, side = np.arange(slots) // 2 + 1, np.where(np.arange(slots) % 2, -1.0, 1.0)
    window = (np.c_[-70.0 * rank * math.cos(0.7), 70.0 * side * rank * math.sin(0.7)], np.full(slots, 11.1)) if slots else None
    kw = {"reference": ref, "unwind": unwind, "slots": window}

    t0 = time.perf_counter()
    first = decide(states[0], last, target, obstacles, peers, p, c, 1.0, **kw)
    t_first = time.perf_counter() - t0
    t1 = time.perf_counter()
    decide(states[0], last, target, obstacles, peers, p, c, 1.0, **kw)
    t_second = time.perf_counter() - t1

    for i in range(warmup):
        decide(states[i % len(states)], last, target, obstacles, peers, p, c, 1.0, **kw)
    samples = np.empty(decisions)
    cpu = np.empty(decisions)  # this thread's CPU time: what the decision costs without preemption
    for i in range(decisions):
        c0 = time.thread_time()
        t0 = time.perf_counter()
        decide(states[i % len(states)], last, target, obstacles, peers, p, c, 1.0, **kw)
        samples[i] = time.perf_counter() - t0
        cpu[i] = time.thread_time() - c0

    cmds = control_set.candidates(last[0], last[1], p, c, 1.0)
    error = 0.0
    for x0 in states:
        fine = rollout(x0, cmds, p, c.horizon, PLANT_STEP)[:, -1]
        coarse = rollout(x0, cmds, p, c.horizon, step)[:, -1]
        error = max(error, float(np.hypot(fine[:, 0] - coarse[:, 0], fine[:, 1] - coarse[:, 1]).max()))
    return {
        "backend": ("numba" if kernels.AVAILABLE else "numpy") + (", follower" if follower else "") + (", COLREGs on" if colregs else "") + (f", unwinding: {first.candidates} candidates" if unwind else "")
        + (f", helm hard over: {first.candidates} candidates" if hard else "")
        + (f", formation window: {slots} slots" if slots else ""),
        "step": step,
        "candidates": first.candidates,
        "median_ms": float(np.median(samples)) * 1e3,
        "p99_ms": float(np.percentile(samples, 99)) * 1e3,
        "max_ms": float(samples.max()) * 1e3,
        "cpu_median_ms": float(np.median(cpu)) * 1e3,
        "cpu_p99_ms": float(np.percentile(cpu, 99)) * 1e3,
        "error_m": error,
        "import_s": t_import - t_start,
        "first_s": t_first,
        "second_ms": t_second * 1e3,
    }


def spawn(
    step: float,
    numba: bool,
    decisions: int,
    warmup: int,
    cache_dir: str,
    follower: bool = False,
    colregs: bool = False,
    unwind: bool = False,
    hard: bool = False,
    slots: int = 0,
) -> dict:
    """Run `worker` in a fresh interpreter pinned to CPU 0 and read its JSON line."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=cache_dir)
    env.pop("FLEET_NO_NUMBA", None)
    if not numba:
        env["FLEET_NO_NUMBA"] = "1"
    cmd = [sys.executable, __file__, "--worker", str(step), "--decisions", str(decisions), "--warmup", str(warmup)]
    cmd += (["--follower"] if follower else []) + (["--colregs"] if colregs else []) + (["--unwind"] if unwind else [])
    cmd += (["--hard"] if hard else []) + (["--slots", str(slots)] if slots else [])
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(decisions: int, warmup: int) -> int:
    load = os.getloadavg()
    rows = []
    startup = []
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache_dir:
        for step in STEPS:
            # A fresh cache directory per step: the first numba run compiles, the second loads.
            step_cache = os.path.join(cache_dir, f"step-{step}")
            cold = spawn(step, True, decisions, warmup, step_cache)
            warm = spawn(step, True, decisions, warmup, step_cache)
            plain = spawn(step, False, decisions, warmup, step_cache)
            rows += [warm, plain, spawn(step, True, decisions, warmup, step_cache, True), spawn(step, False, decisions, warmup, step_cache, True)]
            if step == STEPS[0]:
                rows.append(spawn(step, True, decisions, warmup, step_cache, colregs=True))
                rows.append(spawn(step, True, decisions, warmup, step_cache, True, unwind=True))
                rows.append(spawn(step, True, decisions, warmup, step_cache, True, hard=True))
                rows += [spawn(step, True, decisions, warmup, step_cache, slots=n) for n in (2, 29)]
            startup += [("numba, cold cache", cold), ("numba, warm cache", warm), ("numpy", plain)]

    print(
        f"{rows[0]['candidates']} candidates ({rows[2]['candidates']} in the follower rows: slot track and slower levels), 15 s horizon, 30 obstacles (3 moving), 2 peers; "
        f"{decisions} decisions after {warmup} warm-up, one process per row, pinned to CPU 0. "
        f"Load average {load[0]:.2f} before, {os.getloadavg()[0]:.2f} after: wall-clock times "
        "include preemption by other processes on CPU 0, CPU times do not.\n"
    )
    print(
        "| step (s) | backend | median (ms) | p99 (ms) | max (ms) | CPU median (ms) | CPU p99 (ms) | rollout error at 15 s (m) |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['step']} | {r['backend']} | {r['median_ms']:.3f} | {r['p99_ms']:.3f} | {r['max_ms']:.2f} "
            f"| {r['cpu_median_ms']:.3f} | {r['cpu_p99_ms']:.3f} | {r['error_m']:.4f} |"
        )
    print("\nStart-up per process: imports, then the first and second decision.\n")
    print("| step (s) | run | import (s) | first decision (s) | second decision (ms) |")
    print("|---:|---|---:|---:|---:|")
    for name, r in startup:
        print(f"| {r['step']} | {name} | {r['import_s']:.3f} | {r['first_s']:.3f} | {r['second_ms']:.2f} |")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--decisions", type=int, default=2000)
    parser.add_argument("--warmup", type=int, default=100)
    parser.add_argument("--worker", type=float, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--follower", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--colregs", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--unwind", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--hard", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--slots", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        os.sched_setaffinity(0, {0})
        print(json.dumps(worker(args.worker, args.decisions, args.warmup, args.follower, args.colregs, args.unwind, args.hard, args.slots)))
        sys.exit(0)
    sys.exit(main(args.decisions, args.warmup))

"""`fleet run | check | report | sweep | router`: what a user runs (docs/spec.md, "Commands")."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from fleet.config import scenario as scenario_io
from fleet.core.params import Scenario

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2


class Progress:
    """A one-line progress bar on stderr, redrawn at most ten times a second."""

    def __init__(self, label: str, stream=sys.stderr) -> None:
        self.label, self.stream = label, stream
        self.last = 0.0
        self.last_step = -1
        self.started = time.monotonic()

    def __call__(self, t: float, total: float) -> None:
        now = time.monotonic()
        # On a terminal, redraw ten times a second; in a log, a line every 10 %.
        tty = self.stream.isatty()
        if tty and now - self.last < 0.1 and t < total:
            return
        if not tty:
            step = int(10 * min(1.0, t / total)) if total > 0 else 10
            if step <= self.last_step and t < total:
                return
            self.last_step = step
        self.last = now
        frac = min(1.0, t / total) if total > 0 else 1.0
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        end = "" if tty else "\n"
        self.stream.write(f"\r{self.label} [{bar}] {t:6.0f}/{total:.0f} s sim, {now - self.started:5.1f} s wall{end}")
        self.stream.flush()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def _fmt(stats: dict | None, key: str, digits: int) -> str:
    if not stats:
        return "-"
    return f"{stats[key]:.{digits}f}"


def summary(result: dict) -> str:
    """The outcome line and a table like the paper's Table 2 (max/min/mean of V, n, delta, T, D)."""
    vessels = result["vessels"]
    reached = sum(v["reached_goal"] for v in vessels.values())
    lines = [
        f"{result['scenario']}: {'completed' if result['completed'] else 'FAILED'} at t = {result['sim_time']:.0f} s "
        f"in {result['wall_time']:.1f} s wall; collisions: {len(result['collisions'])}; "
        f"goals reached: {reached}/{len(vessels)}; min separation: {result['min_separation']} m",
        "",
        f"{'vessel':<12} {'index':<8} {'V (m/s)':>8} {'n (r/min)':>10} {'delta (deg)':>12} {'T (s)':>9} {'D (m)':>8} {'E (m)':>8}",
    ]
    columns = (("V", 1), ("n_rpm", 0), ("delta_deg", 1), ("T", 4), ("D", 1), ("E", 1))
    for vid, v in vessels.items():
        for key, label in (("max", "maximum"), ("min", "minimum"), ("mean", "average")):
            cells = [_fmt(v[c], key, d) for c, d in columns]
            name = vid if key == "max" else ""
            lines.append(f"{name:<12} {label:<8} {cells[0]:>8} {cells[1]:>10} {cells[2]:>12} {cells[3]:>9} {cells[4]:>8} {cells[5]:>8}")
        extra = f"{'':<12} goal: {'yes' if v['reached_goal'] else 'NO'}"
        if v["time_to_goal"] is not None:
            extra += f" at {v['time_to_goal']:.0f} s"
        extra += f"; min clearance {v['min_clearance']} m"
        if v.get("E_open"):
            extra += f"; open-water E mean {v['E_open']['mean']:.1f} m"
        lines.append(extra)
    return "\n".join(lines)


def load_or_exit(path: str, overrides: Sequence[str]) -> Scenario:
    """Load a scenario; on bad input print one line and exit 2."""
    try:
        return scenario_io.load(path, overrides)
    except scenario_io.ScenarioError as exc:
        print(f"fleet: {exc}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT) from None


def cmd_check(args: argparse.Namespace) -> int:
    sc = load_or_exit(args.scenario, args.set)
    print(f"{args.scenario}: ok ({len(sc.vessels)} vessels, {sc.run.duration:.0f} s)")
    return EXIT_OK


def default_out(sc: Scenario) -> Path:
    return Path("runs") / f"{sc.run.name}-{time.strftime('%Y%m%d-%H%M%S')}"


def cmd_run(args: argparse.Namespace) -> int:
    overrides = list(args.set) + ([f"run.seed={args.seed}"] if args.seed is not None else [])
    sc = load_or_exit(args.scenario, overrides)
    out = Path(args.out) if args.out else default_out(sc)
    progress = Progress(sc.run.name)
    from fleet.runtime import shell

    shell.install_signals()  # SIGTERM too stops the nodes and closes the run directory
    try:
        if args.bus == "memory":
            from fleet.tools.launcher import run_memory

            result = run_memory(sc, out, progress, viz=args.viewer)
        else:
            from fleet.tools.launcher import run_zenoh

            topology = args.topology if args.topology != "auto" else ("router" if len(sc.vessels) > 10 else "peer")
            result = run_zenoh(sc, out, progress, realtime=args.realtime, viz=args.viewer, topology=topology)
    except (KeyboardInterrupt, shell.Stop) as exc:
        progress.close()
        print(f"fleet: interrupted; every node stopped; partial results in {out}", file=sys.stderr)
        return 143 if str(exc) == "SIGTERM" else 130
    except RuntimeError as exc:
        progress.close()
        print(f"fleet: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    progress.close()
    print(summary(result))
    print(f"\nrun directory: {out}")
    return EXIT_OK


def cmd_router(args: argparse.Namespace) -> int:
    import threading

    from fleet.runtime import shell
    from fleet.wire import zenoh_bus

    listen = args.listen or ["tcp/0.0.0.0:7447"]
    stop = threading.Event()
    shell.install_signals()
    print(f"fleet router: listening on {', '.join(listen)} (Ctrl-C to stop)", flush=True)
    try:
        from fleet.wire.messages import Keys

        until = Keys(args.until_done).alive("world-sim", "*") if args.until_done else None
        zenoh_bus.run_router(listen, stop, config_file=args.zenoh_config, until_gone=until)
    except shell.Stop:
        stop.set()
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    try:
        from fleet.tools.report import ReportError, report

        path = report(Path(args.dir))
    except ImportError as exc:
        print(f"fleet: fleet report needs matplotlib ({exc.name}): pip install -e '.[report]'", file=sys.stderr)
        return EXIT_FAILURE
    except ReportError as exc:
        print(f"fleet: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{path} (figures in {path.parent / 'figures'})")
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    from fleet.tools import sweep as sweep_cmd

    return int(sweep_cmd.command(args))


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="fleet", description="Distributed FCS-MPC formation collision avoidance for USVs.")
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario and print its summary")
    run.add_argument("scenario")
    run.add_argument("--out", help="run directory (default runs/<scenario>-<timestamp>)")
    run.add_argument("--bus", choices=("zenoh", "memory"), default="zenoh")
    run.add_argument("--realtime", nargs="?", type=float, const=1.0, default=None, metavar="SCALE")
    run.add_argument("--viewer", choices=("none", "spawn", "web", "rrd"), default="none", help="Rerun viewer of the run (default none)")
    run.add_argument("--seed", type=int)
    run.add_argument(
        "--topology",
        choices=("auto", "peer", "router"),
        default="auto",
        help="Zenoh: peers linked to each other, or clients of a router; auto: router above 10 vessels",
    )
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one scenario value")
    run.set_defaults(func=cmd_run)

    check = sub.add_parser("check", help="validate a scenario; exit 2 with one line if it is bad")
    check.add_argument("scenario")
    check.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    check.set_defaults(func=cmd_check)

    rep = sub.add_parser("report", help="tables and figures from a finished run")
    rep.add_argument("dir", metavar="DIR")
    rep.set_defaults(func=cmd_report)

    from fleet.tools import sweep as sweep_cmd

    sw = sub.add_parser("sweep", help="run a scenario over a grid of report loss x latency x seed")
    sweep_cmd.add_arguments(sw)
    sw.set_defaults(func=cmd_sweep)

    router = sub.add_parser("router", help="a Zenoh router for runs that span machines")
    router.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="default tcp/0.0.0.0:7447")
    router.add_argument("--zenoh-config", metavar="FILE")
    router.add_argument("--until-done", metavar="RUN", help="exit when the simulator of this run has come and gone")
    router.set_defaults(func=cmd_router)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    args = parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())

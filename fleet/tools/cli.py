"""`fleet run | check | report | sweep | router | compose`: what a user runs (docs/spec.md, "Commands")."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from fleet.config import limits as caps
from fleet.config import scenario as scenario_io
from fleet.core.params import Scenario
from fleet.tools import topology as topologies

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
        frac = min(1.0, max(0.0, t / total)) if total > 0 else 1.0
        # On a terminal, redraw ten times a second (and once at the end); in a log, one line
        # per new 10 % step and never the same step twice (the end is reported over and over
        # while the nodes shut down).
        tty = self.stream.isatty()
        if tty:
            done = frac >= 1.0
            if (now - self.last < 0.1 and not done) or (done and self.last_step == 10):
                return
            self.last_step = 10 if done else self.last_step
        else:
            step = int(10 * frac)
            if step <= self.last_step:
                return
            self.last_step = step
        self.last = now
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        line = f"{self.label} [{bar}] {t:6.0f}/{total:.0f} s sim, {now - self.started:5.1f} s wall"
        self.stream.write(f"\r{line}" if tty else f"{line}\n")
        self.stream.flush()

    def close(self) -> None:
        if self.stream.isatty() and self.last:  # end the redrawn line; a log's lines are ended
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


def load_or_exit(path: str, overrides: Sequence[str], args: argparse.Namespace | None = None, memory: bool = False) -> Scenario:
    """Load a scenario within the limits `args` gives (``--max-vessels``, ``--max-obstacles``);
    memory: also refuse a run over Zenoh that would not fit in memory. On bad input print one line and exit 2.
    """
    limits = caps.Limits(
        max_vessels=getattr(args, "max_vessels", caps.MAX_VESSELS),
        max_obstacles=getattr(args, "max_obstacles", caps.MAX_OBSTACLES),
    )
    try:
        sc = scenario_io.load(path, overrides, limits)
        if memory:
            caps.check_memory(path, sc, caps.available_mib())
        return sc
    except scenario_io.ScenarioError as exc:
        print(f"fleet: {exc}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT) from None


def cmd_check(args: argparse.Namespace) -> int:
    sc = load_or_exit(args.scenario, args.set, args, memory=args.bus == "zenoh")
    print(f"{args.scenario}: ok ({len(sc.vessels)} vessels, {sc.run.duration:.0f} s)")
    return EXIT_OK


def default_out(sc: Scenario) -> Path:
    return Path("runs") / f"{sc.run.name}-{time.strftime('%Y%m%d-%H%M%S')}"


def cmd_run(args: argparse.Namespace) -> int:
    overrides = list(args.set) + ([f"run.seed={args.seed}"] if args.seed is not None else [])
    sc = load_or_exit(args.scenario, overrides, args, memory=args.bus == "zenoh")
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

            topology = topologies.resolve(args.topology, sc).text
            warning = topologies.mesh_warning(args.topology, sc)
            if warning is not None:
                print(warning, file=sys.stderr)
            if args.secure and args.topology.kind == "routers":
                print(f"fleet: --topology {args.topology.text}: a --secure run has one router (docs/security.md)", file=sys.stderr)
                return EXIT_BAD_INPUT
            certs = Path(args.certs) if args.certs else (out / "certs" if args.secure else None)
            if args.secure and not args.certs:
                from fleet.tools import certs as certs_tool

                certs_tool.issue_for(certs, [v.id for v in sc.vessels])
            if certs is not None:
                topology = "router"  # a secure run is a star of TLS clients around the router (docs/security.md)
            result = run_zenoh(sc, out, progress, realtime=args.realtime, viz=args.viewer, topology=topology, certs=certs)
    except (KeyboardInterrupt, shell.Stop) as exc:
        progress.close()
        print(f"fleet: interrupted; every node stopped; partial results in {out}", file=sys.stderr)
        return 143 if str(exc) == "SIGTERM" else 130
    except RuntimeError as exc:
        progress.close()
        print(f"fleet: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except ValueError as exc:  # certificates that cannot work (fleet.wire.secure.SecurityError, certs.CertsError)
        progress.close()
        print(f"fleet: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    progress.close()
    print(summary(result))
    print(f"\nrun directory: {out}")
    return EXIT_OK


def cmd_router(args: argparse.Namespace) -> int:
    import threading

    from fleet.runtime import shell
    from fleet.wire import zenoh_bus
    from fleet.wire.messages import Keys

    listen = args.listen or ["tls/0.0.0.0:7447" if args.secure else "tcp/0.0.0.0:7447"]
    try:
        extra = router_security(args, listen)
    except ValueError as exc:
        print(f"fleet router: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    stop = threading.Event()
    shell.install_signals()

    def ready() -> None:
        print(f"fleet router: listening on {', '.join(listen)} (Ctrl-C to stop)", flush=True)

    try:
        until = Keys(args.until_done).alive("world-sim", "*") if args.until_done else None
        zenoh_bus.run_router(listen, stop, config_file=args.zenoh_config, until_gone=until, ready=ready, extra=extra, connect=args.connect)
    except shell.Stop:
        stop.set()
    except zenoh_bus.ConfigError as exc:
        print(f"fleet router: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_OK


def router_security(args: argparse.Namespace, listen: list[str]) -> dict:
    """A ``--secure`` router's TLS listener and ACL (none without it); ValueError, one line, for what cannot work."""
    from fleet.wire import secure

    if not args.secure:
        return {}
    if not args.certs or not args.scenario:
        raise ValueError("--secure: expected --certs DIR and --scenario FILE (the ACL is made from the scenario's vessels)")
    plain = [e for e in listen if not e.startswith("tls/")]
    if plain:
        raise ValueError(f"--secure: expected tls/HOST:PORT listen endpoints only, got {', '.join(plain)}")
    sc = load_or_exit(args.scenario, [])
    run = args.run or sc.run.name
    return secure.router_tls(args.certs) | {"access_control": secure.acl([v.id for v in sc.vessels], run)}


def cmd_certs(args: argparse.Namespace) -> int:
    from fleet.tools import certs

    vessels = [v.id for v in load_or_exit(args.scenario, []).vessels] if args.scenario else []
    try:
        files = certs.issue_for(Path(args.dir), vessels, args.host, force=args.force)
    except (certs.CertsError, OSError) as exc:
        print(f"fleet certs: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{args.dir}: a CA and {len(files) // 2 - 1} certificates ({', '.join(p.stem for p in files[2::2])}); keep ca.key on this machine")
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


def _topology(text: str) -> topologies.Topology:
    try:
        return topologies.parse(text)
    except topologies.TopologyError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix(f"--topology {text}: ")) from None


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return n


def add_limit_options(ap: argparse.ArgumentParser) -> None:
    """``--max-vessels``, ``--max-obstacles`` (docs/spec.md, "Limits")."""
    ap.add_argument("--max-vessels", type=_count, default=caps.MAX_VESSELS, metavar="N", help=f"refuse more vessels (default {caps.MAX_VESSELS})")
    ap.add_argument(
        "--max-obstacles", type=_count, default=caps.MAX_OBSTACLES, metavar="N", help=f"refuse more obstacles in all (default {caps.MAX_OBSTACLES})"
    )


def cmd_compose(args: argparse.Namespace) -> int:
    from fleet.tools import compose

    sc = load_or_exit(args.scenario, [])
    out = Path(args.output) if args.output and args.output != "-" else None
    try:
        # A secure file runs its nodes as this user, who is meant to own the 0600 keys of `fleet certs`.
        user = (os.getuid(), os.getgid())
        text = compose.render(args.scenario, sc, out.parent if out else Path("."), viewer=args.viewer, secure=args.secure, user=user, routers=args.routers)
    except ValueError as exc:
        print(f"fleet: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if out is None:
        sys.stdout.write(text)
    else:
        out.write_text(text)
        if args.secure:  # made now, by its owner: one that Docker makes for the volume is root's, and a node runs as this user
            (out.parent / "runs" / "compose").mkdir(parents=True, exist_ok=True)
        print(f"{out}: {len(sc.vessels)} vessel services; run it with docker compose -f {out} up", file=sys.stderr)
    return EXIT_OK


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
        type=_topology,
        default=topologies.Topology("auto"),
        metavar="auto|peer|router|routers:N",
        help="Zenoh: peers linked to each other, clients of a router, or of N meshed routers; auto: router above 10 vessels",
    )
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one scenario value")
    run.add_argument("--secure", action="store_true", help="every node a mutual-TLS client of a router with an ACL (docs/security.md)")
    run.add_argument("--certs", metavar="DIR", help="with --secure: a `fleet certs` directory (default: made in the run directory)")
    add_limit_options(run)
    run.set_defaults(func=cmd_run)

    check = sub.add_parser("check", help="validate a scenario; exit 2 with one line if it is bad")
    check.add_argument("scenario")
    check.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    check.add_argument("--bus", choices=("zenoh", "memory"), default="zenoh", help="check as for a run on this bus (memory: no memory estimate)")
    add_limit_options(check)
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
    router.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT", help="another router to link with (repeatable): routers so linked route for each other's clients"
    )
    router.add_argument("--zenoh-config", metavar="FILE")
    router.add_argument("--until-done", metavar="RUN", help="exit when the simulator of this run has come and gone (for 3 s)")
    router.add_argument("--secure", action="store_true", help="mutual TLS only, and an ACL made from --scenario (default listen tls/0.0.0.0:7447)")
    router.add_argument("--certs", metavar="DIR", help="with --secure: a `fleet certs` directory holding router.crt, router.key, ca.crt")
    router.add_argument("--scenario", metavar="FILE", help="with --secure: the scenario whose vessels the ACL names")
    router.add_argument("--run", metavar="NAME", help="with --secure: the run the ACL covers (default: the scenario's name)")
    router.set_defaults(func=cmd_router)

    crt = sub.add_parser("certs", help="a CA and one certificate per node identity, for --secure runs")
    crt.add_argument("dir", metavar="DIR")
    crt.add_argument("--scenario", metavar="FILE", help="issue one for each of its vessels too")
    crt.add_argument("--host", action="append", default=[], metavar="H", help="a host name or address to add to every certificate's SANs (repeatable)")
    crt.add_argument("--force", action="store_true", help="replace existing keys and certificates")
    crt.set_defaults(func=cmd_certs)

    comp = sub.add_parser("compose", help="write a compose file that runs a scenario as one container per node")
    comp.add_argument("scenario")
    comp.add_argument("-o", "--output", metavar="FILE", help="where to write it (default: standard output)")
    comp.add_argument("--viewer", action="store_true", help="add the Rerun web viewer service (profile viz)")
    comp.add_argument("--secure", action="store_true", help="mutual TLS and the ACL; certificates from ./certs as a volume (docs/security.md)")
    comp.add_argument(
        "--routers", type=_count, default=1, metavar="N", help="N router services in a mesh, each node the client of one (default 1: a star)"
    )
    comp.set_defaults(func=cmd_compose)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    args = parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())

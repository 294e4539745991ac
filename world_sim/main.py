"""`world-sim`: the world simulator as its own process."""

from __future__ import annotations

import argparse
import json
import logging
from collections.abc import Sequence
from pathlib import Path

from fleet.config import scenario as scenario_io
from fleet.runtime import shell
from fleet.wire import secure
from world_sim import sim_node

DESCRIPTION = """The world simulator of a fleet run: plant physics, the clock, collisions, the run directory.

Start it first; it serves the scenario to the other nodes on fleet/<run>/scenario.
On one machine `fleet run` starts it for you. By hand, each node on another machine:

  world-sim --scenario scenarios/paper-test-1.toml --run demo --listen tcp/0.0.0.0:7447 --out runs/demo
  obstacle-gen --run demo --connect tcp/SIM_HOST:7447
  vessel-agent --id leader --run demo --connect tcp/SIM_HOST:7447     (one per vessel)
"""


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="world-sim", description=DESCRIPTION, epilog=shell.ENDPOINT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", required=True, help="the scenario file (TOML)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one scenario value")
    ap.add_argument("--out", required=True, help="the run directory to write")
    ap.add_argument("--realtime", type=float, default=None, metavar="SCALE", help="pace by the wall clock times SCALE")
    ap.add_argument("--startup-timeout", type=float, default=60.0, help="s to wait for every node's liveliness token")
    ap.add_argument("--meta", default="{}", help=argparse.SUPPRESS)
    shell.add_bus_options(ap)
    args = ap.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(message)s")

    def body() -> None:
        sc = scenario_io.load(args.scenario, args.set)
        run = args.run or sc.run.name
        meta = {"bus": "zenoh", "clock": "realtime" if args.realtime else "lockstep"} | json.loads(args.meta)
        if args.certs:  # a TLS client of a secure router (checked by open_bus): say so in metrics.json
            meta["security"] = secure.record(args.certs, [v.id for v in sc.vessels], ", ".join(args.connect), run)
        with shell.open_bus(sim_node.NAME, args) as bus:
            sim = sim_node.Simulator(bus, sc, run, Path(args.out), realtime=args.realtime, startup_timeout=args.startup_timeout, meta=meta)
            try:
                sim.run()
            except sim_node.StartupError as exc:  # partial metrics are written; the user gets one line, exit 1
                raise SystemExit(f"world-sim: {exc}") from None

    return shell.main_guard(body)


if __name__ == "__main__":
    raise SystemExit(main())

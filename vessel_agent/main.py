"""`vessel-agent`: one vessel's agent as its own process."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence

from fleet.runtime import shell
from vessel_agent import node

DESCRIPTION = """One vessel's agent: its CAS (leader) or FCAS (follower), deciding every control tick.

It fetches the scenario from the simulator, so on another machine it needs only its id,
the run name and an endpoint:

  vessel-agent --id follower1 --run demo --connect tcp/SIM_HOST:7447
"""


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="vessel-agent", description=DESCRIPTION, epilog=shell.ENDPOINT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--id", required=True, help="the vessel's id in the scenario")
    ap.add_argument("--realtime", action="store_true", help="act on whatever has arrived instead of waiting for peers")
    shell.add_bus_options(ap)
    args = ap.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(message)s")
    if not args.run:
        ap.error("--run is required")

    def body() -> None:
        with shell.open_bus(f"vessel-agent:{args.id}", args) as bus:
            sc = shell.fetch_scenario(bus, args.run, args.connect_timeout)
            if args.id not in [v.id for v in sc.vessels]:
                raise SystemExit(f"vessel-agent: no vessel {args.id!r} in run {args.run!r}")
            node.run(bus, sc, args.id, args.run, realtime=args.realtime)

    return shell.main_guard(body)


if __name__ == "__main__":
    raise SystemExit(main())

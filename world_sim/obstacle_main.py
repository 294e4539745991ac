"""`obstacle-gen`: the obstacle generator as its own process."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence

from fleet.runtime import shell
from world_sim import obstacle_node

DESCRIPTION = """The obstacle generator of a fleet run: static field, map, moving obstacles.

It fetches the scenario from the simulator, so on another machine it needs only the run
name and an endpoint:

  obstacle-gen --run demo --connect tcp/SIM_HOST:7447
"""


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="obstacle-gen", description=DESCRIPTION, epilog=shell.ENDPOINT_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    shell.add_bus_options(ap)
    args = ap.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(message)s")
    if not args.run:
        ap.error("--run is required")

    def body() -> None:
        with shell.open_bus(obstacle_node.NAME, args) as bus:
            sc = shell.fetch_scenario(bus, args.run, args.connect_timeout)
            obstacle_node.run(bus, sc, args.run)

    return shell.main_guard(body)


if __name__ == "__main__":
    raise SystemExit(main())

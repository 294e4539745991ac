"""`python -m fleet.viewer`: the viewer node as its own process."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from pathlib import Path

from fleet.runtime import shell
from fleet.viewer.node import NAME, VIEWERS, run
from fleet.viewer.sinks import VIEWER_PORT, WEB_PORT

DESCRIPTION = """The visualiser of a fleet run: logs the run's bus to Rerun on the sim_time timeline.

  python -m fleet.viewer --viewer rrd --out DIR --run NAME --connect tcp/SIM_HOST:7447

--viewer spawn opens a native viewer (needs a display), --viewer web serves the web viewer
and prints its address, --viewer rrd writes DIR/recording.rrd; with --out every viewer
writes it.
"""


def parser() -> argparse.ArgumentParser:
    """The viewer's options: the bus options every node shares, then its own."""
    ap = argparse.ArgumentParser(
        prog="python -m fleet.viewer",
        description=DESCRIPTION,
        epilog=shell.ENDPOINT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    shell.add_bus_options(ap)
    ap.add_argument("--viewer", choices=VIEWERS, default="rrd", help="spawn | web | rrd (default rrd)")
    ap.add_argument("--out", help="run directory: recording.rrd goes there")
    ap.add_argument(
        "--viewer-port",
        type=int,
        help=f"gRPC port of the native viewer or the web viewer's server (default {VIEWER_PORT}, or a free one)",
    )
    ap.add_argument("--web-port", type=int, help=f"HTTP port of the web viewer (default {WEB_PORT}, or a free one)")
    ap.add_argument("--linger", type=float, default=0.0, help="seconds to keep serving a viewer after the run (web, spawn)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the options, join the run's bus, fetch its scenario and serve the viewer."""
    ap = parser()
    args = ap.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(message)s")
    if not args.run:
        ap.error("--run is required")
    if args.viewer == "rrd" and not args.out:
        ap.error("--viewer rrd needs --out DIR")
    out = Path(args.out) if args.out else None

    def body() -> None:
        with shell.open_bus(NAME, args) as bus:
            sc = shell.fetch_scenario(bus, args.run)
            run(bus, sc, args.run, args.viewer, out, viewer_port=args.viewer_port, web_port=args.web_port, linger=args.linger)

    return shell.main_guard(body)


if __name__ == "__main__":
    raise SystemExit(main())

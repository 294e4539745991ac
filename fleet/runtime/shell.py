"""What every process shell shares: endpoint options, signals, fetching the scenario.

A node started by hand on another machine needs only the run name and an endpoint: it
fetches the scenario from the simulator's queryable (`fleet/<run>/scenario`), and the run's
key (``FLEET_RUN_KEY``, or ``--key-file``) if the run is authenticated.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from types import FrameType

from fleet.config import scenario as scenario_io
from fleet.core.params import Scenario
from fleet.wire.bus import Bus
from fleet.wire.messages import Keys

log = logging.getLogger(__name__)

ENDPOINT_HELP = """
Endpoints are Zenoh locators such as tcp/192.168.1.10:7447. Multicast scouting is off:
name at least one endpoint to connect to (a `fleet router`, or the simulator's --listen).
With a run key (FLEET_RUN_KEY in the environment, which `fleet run` sets for its nodes, or
--key-file) every payload is signed and checked; without one the bus is unauthenticated.
With --certs DIR (from `fleet certs`) the node is a mutual-TLS client of a secure `fleet
router` (connect to tls/ROUTER_HOST:7447) and runs as its own certificate's identity.
"""
KEY_ENV = "FLEET_RUN_KEY"


CONNECT_TIMEOUT = 30.0  # s a node waits for its endpoints, then for the scenario


class Stop(Exception):
    """SIGTERM or SIGINT: leave the node's loop and close the session cleanly."""


class BadOptions(Exception):
    """Session options that cannot work (`--zenoh-config`, `--connect`, `--listen`): one line, exit 2."""


def _raise_stop(signum: int, frame: FrameType | None) -> None:
    raise Stop(signal.Signals(signum).name)


def install_signals() -> None:
    """Turn SIGTERM and SIGINT into `Stop`, so that `finally` closes the Zenoh session."""
    signal.signal(signal.SIGTERM, _raise_stop)
    signal.signal(signal.SIGINT, _raise_stop)


def add_bus_options(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--run", help="run name: every key lives under fleet/<run>/ (default: the scenario's name)")
    ap.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="Zenoh endpoint to connect to (repeatable)")
    ap.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="Zenoh endpoint to listen on (repeatable)")
    ap.add_argument("--mode", choices=("peer", "client"), default="peer", help="Zenoh session mode (default peer)")
    ap.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh JSON5 config file; the options above override it")
    ap.add_argument(
        "--connect-timeout",
        type=float,
        default=CONNECT_TIMEOUT,
        metavar="S",
        help=f"s to wait for a client's router, then for the scenario, before exit 1 (default {CONNECT_TIMEOUT:g})",
    )
    ap.add_argument("--certs", metavar="DIR", help="a `fleet certs` directory: be a TLS client of a secure router as this node's identity")
    ap.add_argument("--key-file", metavar="FILE", help=f"the run key, to sign and check every message (default: ${KEY_ENV})")
    ap.add_argument("--log-level", default="WARNING")


def run_key(key_file: str | None, env: Mapping[str, str] = os.environ) -> bytes | None:
    """The run key from `key_file` (its text, stripped) or the environment; None: no key."""
    text = Path(key_file).read_text().strip() if key_file else env.get(KEY_ENV, "").strip()
    return text.encode() if text else None


def open_bus(name: str, args: argparse.Namespace) -> Bus:
    """A Zenoh bus from the shared options (imported here: only shells open sessions).

    `BadOptions` for options Zenoh refuses; `SystemExit` with one line when a client's
    router has not answered within ``--connect-timeout``. Signals interrupt the wait.
    """
    from fleet.wire import zenoh_bus

    timeout = getattr(args, "connect_timeout", CONNECT_TIMEOUT)
    if not timeout > 0:
        raise BadOptions(f"--connect-timeout: expected a number of seconds > 0, got {timeout!r}")
    source = f"{args.zenoh_config}: --zenoh-config" if args.zenoh_config else "--connect/--listen"
    mode, extra = args.mode, secure_options(name, args)
    if extra:
        mode, source = "client", f"{args.certs}: --certs"
    try:
        conf = zenoh_bus.config(
            mode=mode,
            connect=args.connect,
            listen=args.listen,
            config_file=args.zenoh_config,
            connect_timeout_ms=int(timeout * 1000) if mode == "client" else None,
            extra=extra,
        )
        try:
            key = run_key(getattr(args, "key_file", None))
        except OSError as exc:
            raise BadOptions(f"{args.key_file}: --key-file: cannot read the run key ({exc.strerror})") from None
        if key is None:
            log.warning("%s: no run key (%s or --key-file): the bus is unauthenticated", name, KEY_ENV)
        return zenoh_bus.ZenohBus(name, conf, open_timeout=timeout if mode == "client" else None, source=source, key=key)
    except zenoh_bus.ConfigError as exc:
        raise BadOptions(str(exc)) from None
    except zenoh_bus.ConnectTimeout:
        where = ", ".join(args.connect) or "the config's endpoints"
        raise SystemExit(f"{name}: no router answered on {where} within {timeout:g} s (--connect-timeout)") from None


def secure_options(name: str, args: argparse.Namespace) -> dict[str, object]:
    """The TLS entries of a ``--certs`` node (none without it); `BadOptions` for files or options that cannot work.

    A secure node is a client of the router and nothing else: a listener or a peer link
    would let others reach it past the router's ACL (docs/security.md).
    """
    from fleet.wire import secure

    certs = getattr(args, "certs", None)
    if not certs:
        return {}
    if args.listen:
        raise BadOptions(f"--certs {certs}: expected no --listen (a secure node is only a client of the router), got {', '.join(args.listen)}")
    plain = [e for e in args.connect if not e.startswith("tls/")]
    if plain or not (args.connect or args.zenoh_config):
        raise BadOptions(f"--certs {certs}: expected --connect tls/ROUTER_HOST:PORT, got {', '.join(plain) or 'no --connect'}")
    try:
        return secure.client_tls(certs, secure.identity_of(name))
    except secure.SecurityError as exc:
        raise BadOptions(str(exc)) from None


def fetch_scenario(bus: Bus, run: str, timeout: float = 30.0) -> Scenario:
    """The scenario the simulator of `run` serves; waits for it up to `timeout`."""
    deadline = time.monotonic() + timeout
    key = Keys(run).scenario
    while time.monotonic() < deadline:
        payload = bus.query(key, timeout=1.0)
        if payload:
            return scenario_io.loads(payload.decode(), source=f"zenoh:{key}")
        time.sleep(0.2)
    raise SystemExit(f"no scenario served on {key} within {timeout:.0f} s: is the simulator of run {run!r} reachable?")


def main_guard(body: Callable[[], None]) -> int:
    """Run a shell's body: exit 0 on Stop, 2 on a bad scenario or bad session options, never a traceback."""
    install_signals()
    try:
        body()
    except Stop:
        return 0
    except (scenario_io.ScenarioError, BadOptions) as exc:
        print(f"{exc}", file=sys.stderr)
        return 2
    return 0

"""Where a recording goes besides its file: a native viewer (spawned) or the web viewer.

Ports, addresses and the viewer processes. A viewer that cannot start raises
`ViewerError`; the node then records to the file only, and never holds up the run.
"""

from __future__ import annotations

import os
import socket
import subprocess
import time
import urllib.parse
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

VIEWER_PORT = 9876  # Rerun's default gRPC port (native viewer, or the web mode's server)
WEB_PORT = 9090  # Rerun's default web viewer port

Say = Callable[[str], None]  # one line for the user


class ViewerError(RuntimeError):
    """The requested viewer could not start."""


def web_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    """The address that opens the web viewer on a web-mode node's gRPC server."""
    grpc = f"rerun+http://{host}:{grpc_port}/proxy"
    return f"http://{host}:{web_port}/?url={urllib.parse.quote(grpc, safe='')}"


def port_open(port: int, host: str = "127.0.0.1") -> bool:
    """Whether something accepts TCP connections on host:port."""
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


def free_port() -> int:
    """A TCP port that was free a moment ago (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def pick_port(wanted: int | None, default: int) -> int:
    """The port asked for; else the default if it is free; else a free one."""
    if wanted:
        return wanted
    return default if not port_open(default) else free_port()


def viewer_binary() -> Path:
    """The Rerun viewer executable itself (not the pip ``rerun`` wrapper, which forks it)."""
    if os.environ.get("RERUN_CLI_PATH"):
        return Path(os.environ["RERUN_CLI_PATH"])
    import rerun_cli

    return Path(rerun_cli.__file__).resolve().parent / "rerun"


def spawn_viewer(port: int, log_path: Path, say: Say, wait: float = 15.0) -> tuple[str, subprocess.Popen | None]:
    """The gRPC address of a native viewer, and its process: one already listening (None), or one started now."""
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    if port_open(port):
        say(f"using the Rerun viewer already listening on port {port}")
        return url, None
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerError("no DISPLAY or WAYLAND_DISPLAY to open a window on (try --viewer web or --viewer rrd)")
    exe = viewer_binary()
    if not exe.exists():
        raise ViewerError(f"no viewer binary at {exe}")
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "ab") as stream:
        # Its own session: the window outlives the run (and the launcher's stop signal).
        proc = subprocess.Popen(
            [str(exe), "--port", str(port), "--hide-welcome-screen", "--expect-data-soon"],
            stdout=stream,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        code = proc.poll()
        if code is not None:
            raise ViewerError(f"the viewer exited with status {code}: {last_line(log_path)}")
        if port_open(port):
            say(f"Rerun viewer started, pid {proc.pid}, port {port}")
            return url, proc
        time.sleep(0.1)
    proc.terminate()
    raise ViewerError(f"the viewer did not open port {port} within {wait:.0f} s")


class WebServer(NamedTuple):
    """A gRPC server sink with the web viewer on it."""

    sink: Any  # rr.GrpcServerSink
    grpc_port: int
    web_port: int
    url: str  # what to open in a browser


def serve_web(rr: Any, grpc_port: int | None, web_port: int | None, say: Say) -> WebServer:
    """A gRPC server sink and the web viewer on it (ports: asked for, default, or free); prints the address to open."""
    grpc = pick_port(grpc_port, VIEWER_PORT)
    web = pick_port(web_port, WEB_PORT)
    try:
        sink = rr.GrpcServerSink(port=grpc)
        rr.serve_web_viewer(web_port=web, open_browser=False, connect_to=f"rerun+http://127.0.0.1:{grpc}/proxy")
    except Exception as exc:  # a port taken, a bind refused: say so, do not fail the run
        raise ViewerError(f"{type(exc).__name__}: {exc}") from None
    server = WebServer(sink, grpc, web, web_url(web, grpc))
    say(f"web viewer at {server.url}")
    return server


def last_line(path: Path) -> str:
    """The last non-empty line of a log file (at most 300 characters)."""
    try:
        lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return "(no log)"
    return lines[-1][-300:] if lines else "(no output)"

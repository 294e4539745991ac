"""`fleet sweep --cluster ADDRESS`: the cells of a sweep as tasks of a Dask distributed cluster.

``--cluster tcp://HOST:8786`` (or ``HOST:8786``, or ``tls://...`` with Dask's own TLS
settings) sends the cells to the scheduler of an existing cluster; ``--cluster local:N``
starts a `distributed.LocalCluster` of N worker processes of one thread each on this
machine for the sweep's duration (tests, or a machine without the local pool's limits).
Dask distributed is an optional extra (``pip install -e '.[cluster]'``), imported only here
and only when ``--cluster`` is given.

Why Dask and not Ray: both run Python functions on remote worker processes, but Dask
distributed is pure Python from PyPI (a scheduler is one ``dask scheduler`` command, a
worker ``dask worker tcp://HOST:8786 --nthreads 1``), while Ray brings a native runtime
(raylet, its object store, a GCS server) that a handful of minute-long tasks do not need.

The rules are the local pool's (`fleet.tools.sweep`), only the place differs:

- A fresh interpreter per cell. A task does not run the cell in the worker's own process
  (its numba and Zenoh state, its threads): it starts ``python -m fleet.tools.sweep_cluster
  WORK`` with the cell's scenario on standard input, which calls `fleet.tools.sweep.run_cell`,
  so a cell writes code.txt (the worker's code fingerprint), cell.log, error.txt exactly as
  in the local pool. ``--timeout`` is counted from the cell's start on its worker; the task
  kills the cell then.
- No shared filesystem. The cell runs in a temporary directory of its worker; the task
  returns the exit status and the bytes of every file the cell wrote (a cell of Test one is
  tens of kB), and this process writes them into ``<cell>.partial`` and settles it as the
  local pool does: renamed to the cell's name when it completed, else to ``<cell>.failed``
  with error.txt. A shared filesystem would need the same mount path on every worker and
  would let a worker on another machine half-write into the sweep directory; returning the
  bytes needs nothing but the scheduler's connections, and only this process ever writes.
- Resume and fingerprints: which cells are finished is decided here, before any task is
  sent (a finished cell is never sent again); each worker's code fingerprint is asked for
  once, and workers whose code differs from this process's are named in a warning (their
  cells are then flagged as run with other code, as any such cell is).
- A task that the cluster loses (its worker died, it was cancelled) fails its cell with
  the cluster's reason, as a crashed cell process does in the local pool.
- Ctrl-C sets a Dask `Event` that every running task polls each second: the task kills its
  cell and returns. A local cluster is shut down with the sweep either way.

The workers need the same Python packages (fleet installed, with the cluster extra) and,
for fingerprints to agree, the same code.
"""

from __future__ import annotations

import logging
import re
import secrets
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fleet.tools.sweep_grid import Cell, SweepError

log = logging.getLogger(__name__)

ADDRESS = re.compile(r"^(?:(?:tcp|tls)://)?(?:[A-Za-z0-9_.-]+|\[[0-9A-Fa-f:.]+\]):\d{1,5}$")
LOCAL = re.compile(r"^local:(-?\d+)$")
POLL = 1.0  # s between a task's looks at its cell and at the stop event

Settle = Callable[[Path, Cell, "int | None", "str | None"], "str | None"]


class ClusterError(RuntimeError):
    """The cluster failed under the sweep (a local one that did not start); `fleet sweep` exits 1."""


@dataclass(frozen=True)
class ClusterSpec:
    """Where the cells run: a scheduler's address, or a local cluster of `local` workers."""

    text: str
    address: str | None = None
    local: int = 0


def parse(value: str) -> ClusterSpec:
    """``local:N`` or a scheduler address; SweepError (one line) for anything else."""
    text = value.strip()
    expected = "expected local:N (N >= 1 worker processes on this machine) or a Dask scheduler address such as tcp://HOST:8786"
    local = LOCAL.match(text)
    if local:
        n = int(local.group(1))
        if n < 1:
            raise SweepError(f"--cluster {value}: {expected}")
        return ClusterSpec(text, local=n)
    if not ADDRESS.match(text) or not 0 < int(text.rsplit(":", 1)[1]) < 65536:
        raise SweepError(f"--cluster {value}: {expected}")
    return ClusterSpec(text, address=text if "://" in text else f"tcp://{text}")


@contextmanager
def connect(spec: ClusterSpec, timeout: float = 10.0) -> Iterator[Any]:
    """A `distributed.Client` of the cluster (a local one started and, after, shut down).

    SweepError when Dask distributed is not installed or no scheduler answers in `timeout` s.
    """
    try:
        import distributed
    except ImportError:
        raise SweepError(f"--cluster {spec.text}: needs Dask distributed, the cluster extra: pip install -e '.[cluster]'") from None
    chatty = logging.getLogger("distributed")  # Dask's own handler, at INFO: every connection and worker
    level, chatty.level = chatty.level, max(chatty.level, logging.WARNING)
    cluster = None
    try:
        if spec.local:
            # on loopback; its HTTP server on a free port, without the dashboard (bokeh is not a dependency)
            cluster = distributed.LocalCluster(
                n_workers=spec.local, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=":0", scheduler_kwargs={"dashboard": False}, silence_logs=logging.ERROR,
            )
            client = distributed.Client(cluster, timeout=timeout)
        else:
            client = distributed.Client(spec.address, timeout=timeout)
    except Exception as exc:
        if cluster is not None:
            cluster.close()
        chatty.setLevel(level)
        said = " ".join(str(exc).split()) or type(exc).__name__
        if spec.local:
            raise ClusterError(f"--cluster {spec.text}: the local cluster did not start ({type(exc).__name__}: {said})") from None
        if isinstance(exc, OSError | TimeoutError):
            raise SweepError(f"--cluster {spec.text}: no Dask scheduler answered within {timeout:g} s ({said})") from None
        raise
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        chatty.setLevel(level)


def worker_count(client: Any) -> int:
    """The cells the cluster runs at once: its workers' threads, summed."""
    return int(sum(client.nthreads().values()))


def check_code(client: Any, code: str) -> dict[str, str]:
    """Each worker's code fingerprint; warn about those that differ from `code` (this process's)."""
    from fleet.tools.fingerprint import code_version

    theirs = {str(w): str(c) for w, c in client.run(code_version).items()}
    other = {w: c for w, c in theirs.items() if c != code}
    if other:
        first = next(iter(other))
        log.warning("sweep: %d of %d cluster workers run other code than this process (%s), e.g. %s: %s", len(other), len(theirs), code, first, other[first])
    return theirs


def run_cells(todo: list[Cell], cell_dir: Path, client: Any, timeout: float | None, done: Callable[[int], Any], settle: Settle) -> dict[str, str]:
    """Run the cells as tasks of the cluster; return {cell name: error} for failures.

    Each finished task's files are written into ``<cell>.partial`` and `settle` moves it
    to its final name or to ``<cell>.failed``, as the local pool's cells are.
    """
    import distributed

    stop = f"fleet-sweep-stop-{secrets.token_hex(8)}"
    by_key = {}
    for cell in todo:
        future = client.submit(cell_task, cell.name, cell.text, timeout, stop, pure=False, key=f"fleet-cell-{cell.name}-{secrets.token_hex(4)}")
        by_key[future.key] = (future, cell)
    errors: dict[str, str] = {}
    finished = 0
    try:
        for future in distributed.as_completed([f for f, _ in by_key.values()]):
            cell = by_key[future.key][1]
            error = _store(cell_dir, cell, future, settle)
            if error is not None:
                errors[cell.name] = error
                log.warning("sweep: %s failed: %s", cell.name, error)
            finished += 1
            done(finished)
    except BaseException:  # interrupted: stop the cells this sweep started, wherever they run
        distributed.Event(stop, client=client).set()
        client.cancel([f for f, _ in by_key.values()])
        raise
    return errors


def _store(cell_dir: Path, cell: Cell, future: Any, settle: Settle) -> str | None:
    """Write one task's files into <cell>.partial and settle the cell; return its error."""
    work = cell_dir / f"{cell.name}.partial"
    _clear(work)
    work.mkdir(parents=True)
    try:
        result = future.result()
    except Exception as exc:  # the cluster lost the task (KilledWorker, CancelledError, ...)
        reason = " ".join(f"the cluster lost the cell: {type(exc).__name__}: {exc}".split())
        return settle(cell_dir, cell, None, reason)
    for rel, data in result["files"].items():
        target = work / rel
        if work.resolve() not in target.resolve().parents:
            continue  # a name that would leave the cell's directory
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    return settle(cell_dir, cell, result["exitcode"], result["reason"])


def _clear(path: Path) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)  # left by an interrupted sweep


def cell_task(name: str, text: str, timeout: float | None, stop: str) -> dict[str, Any]:
    """On a worker: run one cell in a fresh interpreter in a temporary directory; return its files.

    Returns exitcode (None when killed for its timeout or a stop), reason (None, or why the
    task killed it), files {relative path: bytes} and the worker's host name.
    """
    with tempfile.TemporaryDirectory(prefix="fleet-cell-") as tmp:
        work = Path(tmp) / name
        work.mkdir()
        argv = [sys.executable, "-m", "fleet.tools.sweep_cluster", str(work)]
        proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        assert proc.stdin is not None
        proc.stdin.write(text.encode("utf-8"))
        proc.stdin.close()
        reason = _watch(proc, timeout, stop)
        files = {p.relative_to(work).as_posix(): p.read_bytes() for p in sorted(work.rglob("*")) if p.is_file()}
    return {"exitcode": None if reason else proc.returncode, "reason": reason, "files": files, "host": socket.gethostname()}


def _watch(proc: subprocess.Popen, timeout: float | None, stop: str) -> str | None:
    """Wait for the cell's process; kill it at its timeout or when the sweep stops; say why."""
    started = time.monotonic()
    event = _stop_event(stop)
    while True:
        try:
            proc.wait(timeout=POLL if timeout is None else max(0.0, min(POLL, started + timeout - time.monotonic())))
            return None
        except subprocess.TimeoutExpired:
            pass
        why = f"timed out after {timeout:g} s" if timeout is not None and time.monotonic() - started >= timeout else None
        if why is None and event is not None and event.is_set():
            why = "the sweep was interrupted"
        if why is not None:
            proc.kill()
            proc.wait()
            return why


def _stop_event(name: str) -> Any:
    try:
        import distributed

        return distributed.Event(name)
    except (ImportError, ValueError) as exc:  # not on a worker: only the timeout stops the cell
        log.debug("no stop event %s: %s", name, exc)
        return None


def main(argv: list[str] | None = None) -> int:
    """``python -m fleet.tools.sweep_cluster WORK``: one cell, its scenario on standard input."""
    from fleet.tools.sweep import run_cell

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m fleet.tools.sweep_cluster WORK_DIR < scenario.toml", file=sys.stderr)
        return 2
    run_cell(sys.stdin.read(), args[0])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

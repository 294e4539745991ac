"""`fleet sweep`: one scenario over a grid of report loss x latency x seed, in parallel.

Every cell of the grid is a whole run over the in-memory bus (`fleet.tools.launcher.run_memory`,
bit-identical to the Zenoh bus) in a fresh interpreter started with multiprocessing's
"spawn" (never a fork), at most one per core this process may use. A cell is finished when
``DIR/cells/loss=L_latency=T_seed=S/metrics.json`` exists; a finished cell is never run again,
so an interrupted sweep, or a grid widened afterwards, picks up where it stopped. A cell is
run in ``<cell>.partial`` and renamed when its run completed, so a half-written directory
never counts as done; a cell that failed is kept as ``<cell>.failed`` (its ``error.txt``
holds the traceback), written to sweep.csv with its ``error``, and tried again next time.

Seeds: the i-th seed (i = 0 .. N-1) is ``run.seed = base + i``, base being the scenario's
own ``run.seed`` after ``--set``, so seed index 0 is the scenario as shipped. ``run.seed``
seeds the random obstacle field as well as the comms fault draws: each seed is a different
field, and the same seed across losses and latencies is the same field (paired comparison).

Outputs, from every finished cell of the grid asked for: ``DIR/sweep.csv`` (one row per
run, `COLUMNS`), ``DIR/sweep.json`` (what was asked, how many cells ran,
the code's fingerprint; a warning when finished cells ran with other code), and the figures
``success_rate.png``, ``min_separation.png``, ``formation_error.png`` (against loss, a line
per latency, or per set of latencies whose runs came out identical; mean over seeds with
min-max bars, or a 95 % Wilson interval for the success rate) and ``success_heatmap.png``.
Success = no collision and every vessel reached its goal.

``--cluster ADDRESS`` runs the same cells, under the same rules, as tasks of a Dask
distributed cluster instead of this machine's pool (`fleet.tools.sweep_cluster`; ``local:N``
starts one of N workers here).

This module runs the cells and is the command; the grid is `fleet.tools.sweep_grid`, the
table `fleet.tools.sweep_table`, the figures `fleet.tools.sweep_figures` and the code's
fingerprint (``code.txt`` of every cell) `fleet.tools.fingerprint`. Their names are all
importable from here.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import multiprocessing
import multiprocessing.connection
import os
import shutil
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from fleet.tools.fingerprint import code_version
from fleet.tools.sweep_figures import FIGURES, identical_latencies, plot
from fleet.tools.sweep_grid import AXES, Cell, SweepError, plan
from fleet.tools.sweep_table import COLUMNS, Point, aggregate, read_csv, row_of, summary, write_csv

__all__ = [  # the sweep's whole interface, wherever each part lives
    "AXES", "COLUMNS", "FIGURES", "Cell", "Point", "SweepError", "add_arguments", "aggregate", "available_cores",
    "code_version", "command", "identical_latencies", "main", "plan", "plot", "read_csv", "row_of", "run_cell",
    "summary", "sweep", "write_csv",
]

log = logging.getLogger(__name__)

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")

SweepProgress = Callable[[int, int], None]  # (cells done, cells in the grid)


def available_cores() -> int:
    """The cores this process may run on (its affinity mask), else os.cpu_count()."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def sweep(
    scenario_path: str | Path,
    losses: Iterable[float],
    latencies: Iterable[float],
    seeds: int,
    out: Path,
    workers: int | None = None,
    overrides: Sequence[str] = (),
    progress: SweepProgress | None = None,
    *,
    timeout: float | None = None,
    cluster: str | None = None,
    cluster_timeout: float = 10.0,
) -> Path:
    """Run every unfinished cell of the grid, then write sweep.csv, sweep.json and the figures.

    workers: parallel cells, default and at most `available_cores()`. timeout: wall seconds
    after which a cell's process is killed and the cell recorded as failed (None: no limit).
    cluster: run the cells on a Dask cluster instead, ``local:N`` or a scheduler's address
    (`fleet.tools.sweep_cluster`; not with `workers`), waiting `cluster_timeout` s for it.
    Returns the path of sweep.csv. Raises SweepError or ScenarioError before running anything.
    """
    started = time.monotonic()
    out = Path(out)
    spec = _cluster_spec(cluster, workers)
    cells = plan(scenario_path, losses, latencies, seeds, overrides)
    cores = available_cores()
    if workers is not None and workers < 1:
        raise SweepError(f"workers: expected at least 1, got {workers}")
    if workers is not None and workers > cores:
        log.warning("sweep: %d workers asked, %d cores available: using %d", workers, cores, cores)
    code = code_version()
    with _cluster_client(spec, cluster_timeout) as client:  # None: the local pool
        cell_dir = out / "cells"
        cell_dir.mkdir(parents=True, exist_ok=True)
        todo = [c for c in cells if not _finished(cell_dir, c)]
        if progress is not None:
            progress(len(cells) - len(todo), len(cells))

        def done(n: int) -> None:
            if progress is not None:
                progress(len(cells) - len(todo) + n, len(cells))

        if client is None:
            n_workers = max(1, min(workers or cores, cores, len(todo) or 1))
            errors = _run_cells(todo, cell_dir, n_workers, timeout, done)
        else:
            from fleet.tools import sweep_cluster

            n_workers = sweep_cluster.worker_count(client)
            sweep_cluster.check_code(client, code)
            errors = sweep_cluster.run_cells(todo, cell_dir, client, timeout, done, _settle)
    other_code = [c.name for c in cells if c.name not in errors and _cell_code(cell_dir / c.name) != code]
    if other_code:
        log.warning("sweep: %d of %d cells ran with other code than the current (%s), e.g. %s: the table mixes versions", len(other_code), len(cells), code, other_code[0])
    rows = [row_of(c, cell_dir / c.name / "metrics.json", errors.get(c.name)) for c in cells]
    csv_path = write_csv(out / "sweep.csv", rows)
    call = {
        "at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "cells": len(cells), "ran": len(todo), "reused": len(cells) - len(todo),
        "failed": len(errors), "workers": n_workers, "cores": cores, "wall_time": round(time.monotonic() - started, 3),
        "code": code, "cells_with_other_code": len(other_code), "cluster": spec.text if spec else None,
    }
    meta_file = out / "sweep.json"
    history = json.loads(meta_file.read_text()).get("history", []) if meta_file.exists() else []
    meta = {
        "scenario": str(scenario_path), "overrides": list(overrides),
        "losses": sorted({c.loss for c in cells}), "latencies": sorted({c.latency for c in cells}),
        "seeds": sorted({c.seed for c in cells}), "seed_rule": "run.seed = the scenario's run.seed + i, i = 0 .. N-1",
        **call, "history": [*history, call],  # this call's counts at the top, every call's below
    }
    meta_file.write_text(json.dumps(meta, indent=2) + "\n")
    plot(rows, out, title=_title(cells, scenario_path))
    return csv_path


def _cluster_spec(cluster: str | None, workers: int | None) -> Any:
    """The parsed ``--cluster`` (None: the local pool); SweepError for a bad one or one given with workers."""
    if cluster is None:
        return None
    if workers is not None:
        raise SweepError("--workers: not with --cluster (the cluster's workers run the cells; local:N sets how many)")
    from fleet.tools import sweep_cluster

    return sweep_cluster.parse(cluster)


def _cluster_client(spec: Any, timeout: float) -> contextlib.AbstractContextManager[Any]:
    """A client of the cluster (`fleet.tools.sweep_cluster.connect`), or None for the local pool."""
    if spec is None:
        return contextlib.nullcontext()
    from fleet.tools import sweep_cluster

    return sweep_cluster.connect(spec, timeout)


def _title(cells: list[Cell], scenario_path: str | Path) -> str:
    seeds = sorted({c.seed for c in cells})
    span = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]}"
    return f"{Path(scenario_path).stem}, {len(seeds)} {span.split()[0]} per point ({span})"


def _cell_code(cell: Path) -> str:
    try:
        return (cell / "code.txt").read_text().strip()
    except OSError:
        return "unknown"


def _finished(cell_dir: Path, cell: Cell) -> bool:
    """Whether the cell ran before; raise if that run was of another scenario."""
    done = cell_dir / cell.name
    if not (done / "metrics.json").exists():
        return False
    ran = done / "scenario.toml"
    if ran.exists() and ran.read_text() != cell.text:
        raise SweepError(f"{done}: holds a run of another scenario (its scenario.toml differs from this sweep's); use a new --out, or delete it")
    return True


def _run_cells(todo: list[Cell], cell_dir: Path, workers: int, timeout: float | None, done: Callable[[int], Any]) -> dict[str, str]:
    """Run the cells, `workers` fresh processes at a time; return {cell name: error} for failures."""
    ctx = multiprocessing.get_context("spawn")
    pending = list(reversed(todo))
    running: dict[int, tuple[Any, Cell, float]] = {}  # sentinel -> (process, cell, started)
    errors: dict[str, str] = {}
    finished = 0
    try:
        while pending or running:
            while pending and len(running) < workers:
                cell = pending.pop()
                work = cell_dir / f"{cell.name}.partial"
                shutil.rmtree(work, ignore_errors=True)  # left by an interrupted sweep
                work.mkdir(parents=True)
                proc = ctx.Process(target=run_cell, args=(cell.text, str(work)), name=f"sweep:{cell.name}", daemon=True)
                proc.start()
                running[proc.sentinel] = (proc, cell, time.monotonic())
            wait = 1.0 if timeout is None else max(0.0, min(t0 + timeout for _, _, t0 in running.values()) - time.monotonic())
            ready = multiprocessing.connection.wait(list(running), timeout=min(1.0, wait))
            now = time.monotonic()
            for sentinel in list(running):
                proc, cell, t0 = running[sentinel]
                timed_out = timeout is not None and now - t0 > timeout and sentinel not in ready
                if sentinel not in ready and not timed_out:
                    continue
                if timed_out:
                    proc.kill()
                proc.join()
                del running[sentinel]
                error = _settle(cell_dir, cell, proc.exitcode, f"timed out after {timeout:g} s" if timed_out else None)
                if error is not None:
                    errors[cell.name] = error
                    log.warning("sweep: %s failed: %s", cell.name, error)
                finished += 1
                done(finished)
    finally:
        for proc, _, _ in running.values():  # interrupted: stop the cells this sweep started
            proc.kill()
            proc.join()
    return errors


def _settle(cell_dir: Path, cell: Cell, exitcode: int | None, reason: str | None) -> str | None:
    """Move a cell's work directory to its final name (done) or to <cell>.failed; return the error."""
    work, final, failed = cell_dir / f"{cell.name}.partial", cell_dir / cell.name, cell_dir / f"{cell.name}.failed"
    if reason is None and exitcode == 0 and (work / "metrics.json").exists():
        shutil.rmtree(final, ignore_errors=True)
        shutil.rmtree(failed, ignore_errors=True)
        work.rename(final)
        return None
    note = work / "error.txt"
    if reason is None:
        reason = note.read_text().splitlines()[0] if note.exists() else f"the cell's process exited with status {exitcode}"
    else:
        note.write_text(reason + "\n")
    shutil.rmtree(failed, ignore_errors=True)
    work.rename(failed)
    return reason


def run_cell(text: str, work: str) -> None:
    """In a fresh process: run one cell's scenario into `work` (its log in work/cell.log).

    On failure the first line of work/error.txt names the exception; the exit status is 1.
    """
    for var in THREAD_VARS:  # one core per cell: the sweep runs cells side by side
        os.environ.setdefault(var, "1")
    try:  # a cell outlives no sweep: SIGTERM when the sweep's process dies, however it dies
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    work_dir = Path(work)
    (work_dir / "code.txt").write_text(code_version() + "\n")  # what this cell runs (see fleet.tools.fingerprint)
    log_file = open(work_dir / "cell.log", "a")  # noqa: SIM115 - stays open for the process's life
    os.dup2(log_file.fileno(), 2)
    sys.stderr = log_file
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s", stream=log_file, force=True)
    try:
        from fleet.config import scenario as scenario_io
        from fleet.tools.launcher import run_memory

        sc = scenario_io.loads(text, source=str(work_dir / "scenario.toml"))
        run_memory(sc, work_dir)
    except BaseException as exc:
        summary = " ".join(f"{type(exc).__name__}: {exc}".split())
        (work_dir / "error.txt").write_text(summary + "\n\n" + traceback.format_exc())
        log_file.flush()
        raise SystemExit(1) from None

# --- the command -------------------------------------------------------------------------


class CellBar:
    """A one-line progress bar of cells on stderr (a line per 10 % when not a terminal)."""

    def __init__(self, label: str, stream: Any = None) -> None:
        self.label, self.stream = label, stream or sys.stderr
        self.started = time.monotonic()
        self.last_step = -1

    def __call__(self, done: int, total: int) -> None:
        tty = self.stream.isatty()
        step = int(10 * done / total) if total else 10
        if not tty and step <= self.last_step and done < total:
            return
        self.last_step = step
        frac = done / total if total else 1.0
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        self.stream.write(f"\r{self.label} [{bar}] {done}/{total} cells, {time.monotonic() - self.started:5.1f} s wall{'' if tty else chr(10)}")
        self.stream.flush()

    def close(self) -> None:
        if self.stream.isatty():
            self.stream.write("\n")
            self.stream.flush()


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def number_list(text: str) -> list[float]:
    """argparse type: '0,0.1,0.3' -> [0.0, 0.1, 0.3]."""
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers such as 0,0.1,0.3, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("expected at least one number")
    return values


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `fleet sweep`."""
    p.add_argument("scenario")
    p.add_argument("--loss", type=number_list, default=[0.0], metavar="P,P,...", help="report loss probabilities (default 0)")
    p.add_argument("--latency", type=number_list, default=[0.0], metavar="S,S,...", help="one-way report latencies, s (default 0)")
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="runs per cell: run.seed = the scenario's seed + 0 .. N-1 (default 1)")
    p.add_argument("--out", help="sweep directory (default runs/<scenario>-sweep-<timestamp>); an existing one is resumed")
    p.add_argument("--workers", type=int, metavar="W", help="cells run at once (default and at most: the cores available)")
    p.add_argument("--timeout", type=float, metavar="S", help="wall seconds before a cell is killed and recorded as failed")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one scenario value in every cell")
    p.add_argument(
        "--cluster", metavar="ADDRESS",
        help="run the cells on a Dask cluster: a scheduler's tcp://HOST:8786, or local:N to start N workers here (needs the cluster extra)",
    )
    p.add_argument("--cluster-timeout", type=float, default=10.0, metavar="S", help="seconds to wait for the cluster's scheduler (default 10)")


def command(args: argparse.Namespace) -> int:
    """`fleet sweep`: exit 0 when every cell has a result, 1 when some failed, 2 for bad input."""
    from fleet.config import scenario as scenario_io
    from fleet.tools import sweep_cluster

    out = Path(args.out) if args.out else Path("runs") / f"{Path(args.scenario).stem}-sweep-{time.strftime('%Y%m%d-%H%M%S')}"
    bar = CellBar(Path(args.scenario).stem)
    signal.signal(signal.SIGTERM, _interrupt)  # stop the cells as Ctrl-C does
    try:
        csv_path = sweep(
            args.scenario, args.loss, args.latency, args.seeds, out, args.workers, args.set, bar,
            timeout=args.timeout, cluster=args.cluster, cluster_timeout=args.cluster_timeout,
        )
    except (scenario_io.ScenarioError, SweepError) as exc:
        print(f"fleet: {exc}", file=sys.stderr)
        return 2
    except sweep_cluster.ClusterError as exc:
        print(f"fleet: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        bar.close()
        print(f"fleet: interrupted; finished cells are kept, run the same command to resume ({out})", file=sys.stderr)
        return 130
    bar.close()
    rows = read_csv(csv_path)
    print(summary(rows))
    meta = json.loads((out / "sweep.json").read_text())
    print(f"\n{meta['cells']} cells: {meta['ran']} run now, {meta['reused']} from before, {meta['failed']} failed; {meta['workers']} workers{' on cluster ' + meta['cluster'] if meta.get('cluster') else ''}")
    if meta["cells_with_other_code"]:
        print(f"fleet: {meta['cells_with_other_code']} cells ran with other code than the current ({meta['code']}): the table mixes versions", file=sys.stderr)
    print(f"sweep directory: {out} (sweep.csv, {', '.join(FIGURES)})")
    if meta["failed"]:
        print(f"fleet: {meta['failed']} cells failed: see the error column of {csv_path} and cells/*.failed/error.txt", file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m fleet.tools.sweep`: the same as `fleet sweep`."""
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    ap = argparse.ArgumentParser(prog="fleet sweep", description="Run a scenario over a grid of report loss x latency x seed.")
    add_arguments(ap)
    return command(ap.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())

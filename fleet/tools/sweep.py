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
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import multiprocessing
import multiprocessing.connection
import os
import shutil
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

COLUMNS = (
    "loss", "latency", "seed", "collisions", "goals_reached", "vessels", "all_reached", "success",
    "min_separation", "min_clearance", "mean_formation_error", "e_open_mean",
    "messages_dropped", "messages_sent", "sim_time", "wall_time", "error",
)
AXES = ("comms.loss", "comms.latency", "run.seed")  # the keys the grid sets in every cell
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
NOT_IN_A_RUN = ("sweep.py", "report.py", "cli.py")  # fleet modules a run never executes
FIGURES = ("success_rate.png", "min_separation.png", "formation_error.png", "success_heatmap.png")

SweepProgress = Callable[[int, int], None]  # (cells done, cells in the grid)


class SweepError(ValueError):
    """A sweep that cannot start: a bad grid, or a directory holding other runs."""


@dataclass(frozen=True)
class Cell:
    """One run of the grid: its axes, its directory name and the scenario it runs (TOML)."""

    loss: float
    latency: float
    seed: int
    text: str

    @property
    def name(self) -> str:
        return f"loss={_num(self.loss)}_latency={_num(self.latency)}_seed={self.seed}"


def _num(x: float) -> str:
    """A float for a directory name: short, and read back as the same float."""
    short = format(x, "g")
    return short if float(short) == x else repr(x)


def available_cores() -> int:
    """The cores this process may run on (its affinity mask), else os.cpu_count()."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def plan(scenario_path: str | Path, losses: Iterable[float], latencies: Iterable[float], seeds: int, overrides: Sequence[str] = ()) -> list[Cell]:
    """The grid's cells, loss-major, each validated as a scenario (raises ScenarioError)."""
    from fleet.config import scenario as scenario_io

    losses, latencies = _unique(losses, "loss"), _unique(latencies, "latency")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise SweepError(f"seeds: expected a count of at least 1, got {seeds!r}")
    clash = [o for o in overrides if o.partition("=")[0].strip() in AXES]
    if clash:
        raise SweepError(f"--set {clash[0]}: the sweep sets {', '.join(AXES)} itself; use --loss, --latency, --seeds")
    base = scenario_io.load(scenario_path, overrides).run.seed
    cells = []
    for loss in losses:
        for latency in latencies:
            for i in range(seeds):
                axes = [f"comms.loss={loss!r}", f"comms.latency={latency!r}", f"run.seed={base + i}"]
                sc = scenario_io.load(scenario_path, [*overrides, *axes])
                cells.append(Cell(loss, latency, base + i, sc.text))
    return cells


def _unique(values: Iterable[float], what: str) -> list[float]:
    out: list[float] = []
    for v in values:
        v = float(v)
        if not math.isfinite(v):
            raise SweepError(f"{what}: expected finite numbers, got {v}")
        if v not in out:
            out.append(v)
    if not out:
        raise SweepError(f"{what}: expected at least one value")
    return out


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
) -> Path:
    """Run every unfinished cell of the grid, then write sweep.csv, sweep.json and the figures.

    workers: parallel cells, default and at most `available_cores()`. timeout: wall seconds
    after which a cell's process is killed and the cell recorded as failed (None: no limit).
    Returns the path of sweep.csv. Raises SweepError or ScenarioError before running anything.
    """
    started = time.monotonic()
    out = Path(out)
    cells = plan(scenario_path, losses, latencies, seeds, overrides)
    cores = available_cores()
    if workers is not None and workers < 1:
        raise SweepError(f"workers: expected at least 1, got {workers}")
    if workers is not None and workers > cores:
        log.warning("sweep: %d workers asked, %d cores available: using %d", workers, cores, cores)
    cell_dir = out / "cells"
    cell_dir.mkdir(parents=True, exist_ok=True)
    todo = [c for c in cells if not _finished(cell_dir, c)]
    n_workers = max(1, min(workers or cores, cores, len(todo) or 1))
    if progress is not None:
        progress(len(cells) - len(todo), len(cells))
    errors = _run_cells(todo, cell_dir, n_workers, timeout, lambda done: progress(len(cells) - len(todo) + done, len(cells)) if progress else None)
    code = code_version()
    other_code = [c.name for c in cells if c.name not in errors and _cell_code(cell_dir / c.name) != code]
    if other_code:
        log.warning("sweep: %d of %d cells ran with other code than the current (%s), e.g. %s: the table mixes versions", len(other_code), len(cells), code, other_code[0])
    rows = [row_of(c, cell_dir / c.name / "metrics.json", errors.get(c.name)) for c in cells]
    csv_path = write_csv(out / "sweep.csv", rows)
    call = {
        "at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "cells": len(cells), "ran": len(todo), "reused": len(cells) - len(todo),
        "failed": len(errors), "workers": n_workers, "cores": cores, "wall_time": round(time.monotonic() - started, 3),
        "code": code, "cells_with_other_code": len(other_code),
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


def _title(cells: list[Cell], scenario_path: str | Path) -> str:
    seeds = sorted({c.seed for c in cells})
    span = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]}"
    return f"{Path(scenario_path).stem}, {len(seeds)} {span.split()[0]} per point ({span})"


def code_version() -> str:
    """A fingerprint of the code a run executes: sha256 of the .py files of fleet (but `NOT_IN_A_RUN`), vessel_agent, world_sim."""
    import hashlib
    import importlib.util

    digest = hashlib.sha256()
    for package in ("fleet", "vessel_agent", "world_sim"):
        spec = importlib.util.find_spec(package)
        for root in (spec.submodule_search_locations or []) if spec else []:
            for file in sorted(Path(root).rglob("*.py")):
                if package == "fleet" and file.name in NOT_IN_A_RUN:
                    continue
                digest.update(f"{package}/{file.relative_to(root).as_posix()}\0".encode())
                digest.update(file.read_bytes())
    return digest.hexdigest()[:16]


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
    (work_dir / "code.txt").write_text(code_version() + "\n")  # what this cell runs (see code_version)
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


# --- the table ---------------------------------------------------------------------------


def row_of(cell: Cell, metrics_file: Path, error: str | None = None) -> dict[str, Any]:
    """One sweep.csv row from a cell's metrics.json; only the axes and `error` when it failed."""
    row: dict[str, Any] = dict.fromkeys(COLUMNS, "")
    row.update(loss=cell.loss, latency=cell.latency, seed=cell.seed)
    if error is not None or not metrics_file.exists():
        row["error"] = error or "no metrics.json"
        return row
    m = json.loads(metrics_file.read_text())
    vessels = m["vessels"]
    followers = [v for v in vessels.values() if v.get("role") == "follower"]
    reached = sum(bool(v["reached_goal"]) for v in vessels.values())
    clearances = [v["min_clearance"] for v in vessels.values() if v.get("min_clearance") is not None]
    e_means = [v["E"]["mean"] for v in followers if v.get("E")]
    e_open = [v["E_open"]["mean"] for v in followers if v.get("E_open")]
    all_reached = reached == len(vessels)
    row.update(
        collisions=len(m["collisions"]),
        goals_reached=reached,
        vessels=len(vessels),
        all_reached=int(all_reached),
        success=int(all_reached and not m["collisions"]),
        min_separation=_opt(m.get("min_separation")),
        min_clearance=_opt(min(clearances) if clearances else None),
        mean_formation_error=_opt(sum(e_means) / len(e_means) if e_means else None),
        e_open_mean=_opt(sum(e_open) / len(e_open) if e_open else None),
        messages_dropped=int(m["comms"]["dropped"]),
        messages_sent=int(m["comms"]["sent"]),
        sim_time=m["sim_time"],
        wall_time=m["wall_time"],
    )
    return row


def _opt(x: float | None) -> float | str:
    return "" if x is None else round(float(x), 4)


def write_csv(path: Path, rows: list[dict[str, Any]]) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return path


def read_csv(path: Path) -> list[dict[str, Any]]:
    """sweep.csv back as rows of numbers ('' stays '' for empty cells)."""
    ints = {"seed", "collisions", "goals_reached", "vessels", "all_reached", "success", "messages_dropped", "messages_sent"}
    rows = []
    with open(path, newline="") as f:
        for raw in csv.DictReader(f):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                row[k] = v if k == "error" or v == "" else (int(v) if k in ints else float(v))
            rows.append(row)
    return rows


@dataclass(frozen=True)
class Point:
    """The runs of one (loss, latency): counts, and per-metric mean / min / max over seeds."""

    loss: float
    latency: float
    runs: int
    failed: int
    successes: int
    collisions: int
    stats: dict[str, tuple[float, float, float] | None]  # column -> (mean, min, max)

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs if self.runs else math.nan


def aggregate(rows: list[dict[str, Any]]) -> list[Point]:
    """Rows grouped by (loss, latency) in first-seen order; failed cells only counted."""
    groups: dict[tuple[float, float], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((float(r["loss"]), float(r["latency"])), []).append(r)
    points = []
    for (loss, latency), rs in groups.items():
        ok = [r for r in rs if not r["error"]]
        stats: dict[str, tuple[float, float, float] | None] = {}
        for col in ("min_separation", "min_clearance", "mean_formation_error", "e_open_mean", "messages_dropped", "messages_sent", "sim_time"):
            vals = [float(r[col]) for r in ok if r[col] != ""]
            stats[col] = (sum(vals) / len(vals), min(vals), max(vals)) if vals else None
        points.append(Point(loss, latency, len(ok), len(rs) - len(ok), sum(int(r["success"]) for r in ok), sum(int(r["collisions"]) for r in ok), stats))
    return points


def summary(rows: list[dict[str, Any]]) -> str:
    """A plain-text table: one line per (loss, latency), over its seeds."""

    def cell(p: Point, col: str, digits: int = 1) -> str:
        s = p.stats[col]
        return "-" if s is None else f"{s[0]:.{digits}f} [{s[1]:.{digits}f}, {s[2]:.{digits}f}]"

    head = f"{'loss':>5} {'latency':>8} {'success':>8} {'coll.':>5} {'min separation m':>22} {'formation error E m':>24} {'open-water E m':>24} {'dropped':>8}"
    lines = [head, "-" * len(head)]
    for p in aggregate(rows):
        dropped = p.stats["messages_dropped"]
        sent = p.stats["messages_sent"]
        share = f"{100 * dropped[0] / sent[0]:.0f} %" if dropped and sent and sent[0] else "-"
        ok = f"{p.successes}/{p.runs}" + (f" +{p.failed} failed" if p.failed else "")
        lines.append(
            f"{p.loss:>5g} {p.latency:>7g}s {ok:>8} {p.collisions:>5} {cell(p, 'min_separation'):>22} "
            f"{cell(p, 'mean_formation_error'):>24} {cell(p, 'e_open_mean'):>24} {share:>8}"
        )
    lines.append("values: mean [min, max] over the seeds of a row")
    return "\n".join(lines)


# --- the figures -------------------------------------------------------------------------


def plot(rows: list[dict[str, Any]], out: Path, title: str = "") -> list[Path]:
    """success_rate, min_separation, formation_error against loss, and success_heatmap (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = aggregate(rows)
    losses = sorted({p.loss for p in points})
    latencies = sorted({p.latency for p in points})
    at = {(p.loss, p.latency): p for p in points}
    styles = [("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."), ("v", (0, (5, 1, 1, 1)))]
    groups = identical_latencies(rows, latencies)  # one line for latencies with the same runs
    colors = [f"C{j % 10}" for j in range(len(groups))]
    pct = [100 * x for x in losses]
    dx = (max(pct) - min(pct) or 10.0) * 0.02  # latency lines side by side, so no bar hides another
    loss_label = "report loss (% of vessel-to-vessel reports dropped)"
    paths = []

    def series(latency: float, col: str | None) -> tuple[list[float], list[float], list[float], list[float]]:
        xs, mean, lo, hi = [], [], [], []
        for x, loss in zip(pct, losses):
            p = at.get((loss, latency))
            if p is None or not p.runs:
                continue
            if col is None:
                k, n = p.successes, p.runs
                c, h = _wilson(k, n)
                xs.append(x), mean.append(100 * k / n), lo.append(100 * c), hi.append(100 * h)
                continue
            s = p.stats[col]
            if s is not None:
                xs.append(x), mean.append(s[0]), lo.append(s[1]), hi.append(s[2])
        return xs, mean, lo, hi

    def lines(ax: Any, col: str | None) -> None:
        drawn = False
        for j, group in enumerate(groups):
            xs, mean, lo, hi = series(group[0], col)
            if not xs:
                continue
            drawn = True
            shift = (j - (len(groups) - 1) / 2) * dx
            xs = [x + shift for x in xs]
            marker, ls = styles[j % len(styles)]
            label = f"latency {', '.join(f'{x:g}' for x in group)} s" + (" (identical runs)" if len(group) > 1 else "")
            yerr = [[m - a for m, a in zip(mean, lo)], [b - m for m, b in zip(mean, hi)]]
            ax.errorbar(xs, mean, yerr=yerr, marker=marker, linestyle=ls, color=colors[j], capsize=3, label=label)
        if not drawn:
            ax.text(0.5, 0.5, "no run has a value here", transform=ax.transAxes, ha="center", va="center", color="0.4")
        ax.set_xlabel(loss_label)
        ax.set_xticks(pct)
        ax.grid(alpha=0.3)

    fig, ax = plt.subplots(figsize=(7, 4.5))
    lines(ax, None)
    ax.set_ylim(-5, 105)
    ax.set_ylabel("success rate (%): no collision, every goal reached")
    ax.set_title(f"Success rate against report loss\n{title}; bars: 95 % Wilson interval", fontsize=10)
    _legend(ax)
    paths.append(_save(fig, out / "success_rate.png"))

    fig, ax = plt.subplots(figsize=(7, 4.5))
    lines(ax, "min_separation")
    ax.set_ylim(bottom=0)
    ax.set_ylabel("minimum separation between vessels (m)")
    ax.set_title(f"Closest approach of two vessels (centre to centre)\n{title}; line: mean, bars: min-max over seeds", fontsize=10)
    _legend(ax)
    paths.append(_save(fig, out / "min_separation.png"))

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    lines(axes[0], "mean_formation_error")
    axes[0].set_title("whole run: followers' mean E", fontsize=10)
    lines(axes[1], "e_open_mean")
    axes[1].set_title("open water only (E_open): followers' mean\nruns with no open-water stretch left out", fontsize=10)
    axes[0].set_ylabel("formation error E (m), distance to the desired slot")
    axes[0].set_ylim(bottom=0)
    _legend(axes[0])
    fig.suptitle(f"Formation keeping error against report loss\n{title}; line: mean, bars: min-max over seeds", fontsize=10)
    paths.append(_save(fig, out / "formation_error.png"))

    fig, ax = plt.subplots(figsize=(max(4.5, 1.6 + 1.1 * len(losses)), max(3.2, 1.6 + 0.8 * len(latencies))))
    grid = [[at[(loss, lat)].success_rate * 100 if (loss, lat) in at and at[(loss, lat)].runs else math.nan for loss in losses] for lat in latencies]
    image = ax.imshow(grid, origin="lower", cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
    for i, lat in enumerate(latencies):
        for j, loss in enumerate(losses):
            p = at.get((loss, lat))
            text = "-" if p is None else (f"{p.successes}/{p.runs}" if p.runs else "failed") + (f"\n+{p.failed} failed" if p and p.failed and p.runs else "")
            dark = p is not None and p.runs and not 0.2 < p.success_rate < 0.9
            ax.text(j, i, text, ha="center", va="center", fontsize=9, color="white" if dark else "black")
    ax.set_xticks(range(len(losses)), [f"{x:g}" for x in pct])
    ax.set_yticks(range(len(latencies)), [f"{x:g}" for x in latencies])
    ax.set_xlabel("report loss (%)")
    ax.set_ylabel("one-way latency (s)")
    ax.set_title(f"Success rate: successful runs / runs\n{title}", fontsize=9)
    fig.colorbar(image, ax=ax, label="success rate (%)")
    paths.append(_save(fig, out / "success_heatmap.png"))
    return paths


def identical_latencies(rows: list[dict[str, Any]], latencies: list[float]) -> list[list[float]]:
    """Latencies grouped when their runs gave the same outcome and indices at every (loss, seed)."""
    keys = [c for c in COLUMNS if c not in ("latency", "wall_time")]
    runs: dict[float, list[tuple]] = {}
    for r in rows:
        runs.setdefault(float(r["latency"]), []).append(tuple(str(r[k]) for k in keys))
    groups: list[list[float]] = []
    for latency in latencies:
        same = next((g for g in groups if sorted(runs.get(g[0], [])) == sorted(runs.get(latency, []))), None)
        if same is None:
            groups.append([latency])
        else:
            same.append(latency)
    return groups


def _wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a proportion k/n (95 % for z = 1.96)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _legend(ax: Any) -> None:
    if ax.get_legend_handles_labels()[0]:  # nothing drawn (every cell failed): no legend
        ax.legend(title="one-way latency", fontsize=8)


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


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


def command(args: argparse.Namespace) -> int:
    """`fleet sweep`: exit 0 when every cell has a result, 1 when some failed, 2 for bad input."""
    from fleet.config import scenario as scenario_io

    out = Path(args.out) if args.out else Path("runs") / f"{Path(args.scenario).stem}-sweep-{time.strftime('%Y%m%d-%H%M%S')}"
    bar = CellBar(Path(args.scenario).stem)
    signal.signal(signal.SIGTERM, _interrupt)  # stop the cells as Ctrl-C does
    try:
        csv_path = sweep(args.scenario, args.loss, args.latency, args.seeds, out, args.workers, args.set, bar, timeout=args.timeout)
    except (scenario_io.ScenarioError, SweepError) as exc:
        print(f"fleet: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        bar.close()
        print(f"fleet: interrupted; finished cells are kept, run the same command to resume ({out})", file=sys.stderr)
        return 130
    bar.close()
    rows = read_csv(csv_path)
    print(summary(rows))
    meta = json.loads((out / "sweep.json").read_text())
    print(f"\n{meta['cells']} cells: {meta['ran']} run now, {meta['reused']} from before, {meta['failed']} failed; {meta['workers']} workers")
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

"""The grid of `fleet sweep`: its cells (report loss x latency x seed), each a scenario.

Seeds: the i-th seed (i = 0 .. N-1) is ``run.seed = base + i``, base being the scenario's
own ``run.seed`` after ``--set``, so seed index 0 is the scenario as shipped.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

AXES = ("comms.loss", "comms.latency", "run.seed")  # the keys the grid sets in every cell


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

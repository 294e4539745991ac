"""The figures of `fleet sweep`, from the rows of sweep.csv (matplotlib, imported when drawing).

Against loss, a line per latency, or per set of latencies whose runs came out identical;
mean over seeds with min-max bars, or a 95 % Wilson interval for the success rate; and a
heatmap of the success rate over loss x latency.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from fleet.tools.sweep_table import COLUMNS, aggregate

FIGURES = ("success_rate.png", "min_separation.png", "formation_error.png", "success_heatmap.png")


STYLES = [("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."), ("v", (0, (5, 1, 1, 1)))]
LOSS_LABEL = "report loss (% of vessel-to-vessel reports dropped)"


def plot(rows: list[dict[str, Any]], out: Path, title: str = "") -> list[Path]:
    """success_rate, min_separation, formation_error against loss, and success_heatmap (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = Grid(rows)
    return [*_line_figures(plt, grid, out, title), _heatmap(plt, grid, out, title)]


class Grid:
    """The points of a sweep by (loss, latency), and how their lines are drawn against loss."""

    def __init__(self, rows: list[dict[str, Any]]) -> None:
        points = aggregate(rows)
        self.losses = sorted({p.loss for p in points})
        self.latencies = sorted({p.latency for p in points})
        self.at = {(p.loss, p.latency): p for p in points}
        self.groups = identical_latencies(rows, self.latencies)  # one line for latencies with the same runs
        self.colors = [f"C{j % 10}" for j in range(len(self.groups))]
        self.pct = [100 * x for x in self.losses]
        self.dx = (max(self.pct) - min(self.pct) or 10.0) * 0.02  # latency lines side by side, so no bar hides another

    def series(self, latency: float, col: str | None) -> tuple[list[float], list[float], list[float], list[float]]:
        """x (loss, %), mean, low, high of column `col` at one latency; col None: the success rate (%)."""
        xs, mean, lo, hi = [], [], [], []
        for x, loss in zip(self.pct, self.losses):
            p = self.at.get((loss, latency))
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

    def lines(self, ax: Any, col: str | None) -> None:
        """A line with error bars per group of latencies, against loss."""
        drawn = False
        for j, group in enumerate(self.groups):
            xs, mean, lo, hi = self.series(group[0], col)
            if not xs:
                continue
            drawn = True
            shift = (j - (len(self.groups) - 1) / 2) * self.dx
            xs = [x + shift for x in xs]
            marker, ls = STYLES[j % len(STYLES)]
            label = f"latency {', '.join(f'{x:g}' for x in group)} s" + (" (identical runs)" if len(group) > 1 else "")
            yerr = [[m - a for m, a in zip(mean, lo)], [b - m for m, b in zip(mean, hi)]]
            ax.errorbar(xs, mean, yerr=yerr, marker=marker, linestyle=ls, color=self.colors[j], capsize=3, label=label)
        if not drawn:
            ax.text(0.5, 0.5, "no run has a value here", transform=ax.transAxes, ha="center", va="center", color="0.4")
        ax.set_xlabel(LOSS_LABEL)
        ax.set_xticks(self.pct)
        ax.grid(alpha=0.3)


def _line_figures(plt: Any, grid: Grid, out: Path, title: str) -> list[Path]:
    """success_rate.png, min_separation.png and formation_error.png: metrics against loss."""
    paths = []
    fig, ax = plt.subplots(figsize=(7, 4.5))
    grid.lines(ax, None)
    ax.set_ylim(-5, 105)
    ax.set_ylabel("success rate (%): no collision, every goal reached")
    ax.set_title(f"Success rate against report loss\n{title}; bars: 95 % Wilson interval", fontsize=10)
    _legend(ax)
    paths.append(_save(fig, out / "success_rate.png"))

    fig, ax = plt.subplots(figsize=(7, 4.5))
    grid.lines(ax, "min_separation")
    ax.set_ylim(bottom=0)
    ax.set_ylabel("minimum separation between vessels (m)")
    ax.set_title(f"Closest approach of two vessels (centre to centre)\n{title}; line: mean, bars: min-max over seeds", fontsize=10)
    _legend(ax)
    paths.append(_save(fig, out / "min_separation.png"))

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    grid.lines(axes[0], "mean_formation_error")
    axes[0].set_title("whole run: followers' mean E", fontsize=10)
    grid.lines(axes[1], "e_open_mean")
    axes[1].set_title("open water only (E_open): followers' mean\nruns with no open-water stretch left out", fontsize=10)
    axes[0].set_ylabel("formation error E (m), distance to the desired slot")
    axes[0].set_ylim(bottom=0)
    _legend(axes[0])
    fig.suptitle(f"Formation keeping error against report loss\n{title}; line: mean, bars: min-max over seeds", fontsize=10)
    paths.append(_save(fig, out / "formation_error.png"))
    return paths


def _heatmap(plt: Any, grid: Grid, out: Path, title: str) -> Path:
    """success_heatmap.png: successful runs / runs over loss x latency."""
    losses, latencies, at = grid.losses, grid.latencies, grid.at
    fig, ax = plt.subplots(figsize=(max(4.5, 1.6 + 1.1 * len(losses)), max(3.2, 1.6 + 0.8 * len(latencies))))
    rates = [[at[(loss, lat)].success_rate * 100 if (loss, lat) in at and at[(loss, lat)].runs else math.nan for loss in losses] for lat in latencies]
    image = ax.imshow(rates, origin="lower", cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
    for i, lat in enumerate(latencies):
        for j, loss in enumerate(losses):
            p = at.get((loss, lat))
            text = "-" if p is None else (f"{p.successes}/{p.runs}" if p.runs else "failed") + (f"\n+{p.failed} failed" if p and p.failed and p.runs else "")
            dark = p is not None and p.runs and not 0.2 < p.success_rate < 0.9
            ax.text(j, i, text, ha="center", va="center", fontsize=9, color="white" if dark else "black")
    ax.set_xticks(range(len(losses)), [f"{x:g}" for x in grid.pct])
    ax.set_yticks(range(len(latencies)), [f"{x:g}" for x in latencies])
    ax.set_xlabel("report loss (%)")
    ax.set_ylabel("one-way latency (s)")
    ax.set_title(f"Success rate: successful runs / runs\n{title}", fontsize=9)
    fig.colorbar(image, ax=ax, label="success rate (%)")
    return _save(fig, out / "success_heatmap.png")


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

"""`fleet sweep`: a small grid in fresh processes, its table and figures, resuming, failures."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from fleet.tools import sweep

ROOT = Path(__file__).resolve().parents[2]
TEST_ONE = ROOT / "scenarios" / "paper-test-1.toml"
SHORT = ("run.duration=60",)  # 60 s of Test one: nobody reaches the goal, but reports flow
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """loss 0 and 0.5, latency 0, 2 seeds: 4 cells, each in its own process."""
    out = tmp_path_factory.mktemp("sweep")
    seen: list[tuple[int, int]] = []
    path = sweep.sweep(TEST_ONE, [0.0, 0.5], [0.0], 2, out, workers=2, overrides=SHORT, progress=lambda d, n: seen.append((d, n)))
    assert path == out / "sweep.csv"
    assert seen[0] == (0, 4) and seen[-1] == (4, 4)
    return out


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_one_row_per_run_with_the_columns(small):
    table = rows(small)
    assert list(table[0]) == list(sweep.COLUMNS)
    # seeds are the scenario's run.seed (7) + 0, 1; rows loss-major
    assert [(r["loss"], r["latency"], r["seed"]) for r in table] == [
        ("0.0", "0.0", "7"), ("0.0", "0.0", "8"), ("0.5", "0.0", "7"), ("0.5", "0.0", "8")]
    for r in table:
        assert r["error"] == ""
        assert int(r["collisions"]) >= 0 and r["collisions"] == str(int(r["collisions"]))
        assert int(r["vessels"]) == 3
        assert float(r["sim_time"]) == 60.0  # 60 s: over before any goal
        assert int(r["goals_reached"]) == 0 and r["all_reached"] == "0" and r["success"] == "0"
        assert float(r["min_separation"]) > 0 and float(r["min_clearance"]) > 0
        assert float(r["mean_formation_error"]) > 0
        assert int(r["messages_sent"]) > 0


def test_loss_drops_reports_only_when_asked(small):
    table = rows(small)
    for r in table:
        sent, dropped = int(r["messages_sent"]), int(r["messages_dropped"])
        if r["loss"] == "0.0":
            assert dropped == 0
        else:
            assert 0.4 * sent < dropped < 0.6 * sent  # loss 0.5, independent per report


def test_rows_match_the_cells_metrics(small):
    r = rows(small)[2]
    m = json.loads((small / "cells" / "loss=0.5_latency=0_seed=7" / "metrics.json").read_text())
    assert m["seed"] == 7
    assert int(r["messages_dropped"]) == m["comms"]["dropped"]
    assert float(r["min_separation"]) == pytest.approx(m["min_separation"])
    followers = [v["E"]["mean"] for v in m["vessels"].values() if v["role"] == "follower"]
    assert float(r["mean_formation_error"]) == pytest.approx(sum(followers) / len(followers), abs=1e-4)
    assert float(r["min_clearance"]) == pytest.approx(min(v["min_clearance"] for v in m["vessels"].values()))


def test_figures_are_png(small):
    for name in sweep.FIGURES:
        data = (small / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 5000, name


def test_workers_never_exceed_the_cores(small):
    meta = json.loads((small / "sweep.json").read_text())
    assert meta["cells"] == 4 and meta["ran"] == 4 and meta["failed"] == 0
    assert 1 <= meta["workers"] <= sweep.available_cores()


def test_a_second_call_runs_no_cell(small, capsys):
    cells = sorted((small / "cells").iterdir())
    assert [c.name for c in cells] == [
        "loss=0.5_latency=0_seed=7", "loss=0.5_latency=0_seed=8", "loss=0_latency=0_seed=7", "loss=0_latency=0_seed=8"]
    before = {c.name: (c / "metrics.json").stat().st_mtime_ns for c in cells}
    table = (small / "sweep.csv").read_text()
    code = sweep.main([str(TEST_ONE), "--loss", "0,0.5", "--latency", "0", "--seeds", "2", "--out", str(small), "--set", SHORT[0]])
    assert code == 0
    assert json.loads((small / "sweep.json").read_text())["ran"] == 0
    assert {c.name: (c / "metrics.json").stat().st_mtime_ns for c in cells} == before
    assert (small / "sweep.csv").read_text() == table
    assert "4 cells: 0 run now, 4 from before" in capsys.readouterr().out


def test_cells_run_with_other_code_are_flagged(small):
    note = small / "cells" / "loss=0_latency=0_seed=8" / "code.txt"
    assert note.read_text().strip() == sweep.code_version()
    saved = note.read_text()
    try:
        note.write_text("0123456789abcdef\n")  # as if the controller changed since that cell ran
        sweep.sweep(TEST_ONE, [0.0, 0.5], [0.0], 2, small, overrides=SHORT)
        meta = json.loads((small / "sweep.json").read_text())
        assert meta["ran"] == 0 and meta["cells_with_other_code"] == 1
        assert meta["code"] == sweep.code_version()
    finally:
        note.write_text(saved)


def test_a_directory_of_another_scenario_is_refused(small):
    with pytest.raises(sweep.SweepError, match="another scenario"):
        sweep.sweep(TEST_ONE, [0.0], [0.0], 1, small, overrides=("run.duration=50",))


def test_the_axes_cannot_be_set_twice(tmp_path):
    with pytest.raises(sweep.SweepError, match="comms.loss"):
        sweep.sweep(TEST_ONE, [0.0], [0.0], 1, tmp_path, overrides=("comms.loss=0.2",))


def test_a_failed_cell_is_recorded_and_retried(tmp_path):
    # a cell killed by its timeout fails; the sweep still writes its table and figures
    path = sweep.sweep(TEST_ONE, [0.0], [0.0], 1, tmp_path, overrides=("run.duration=5",), timeout=0.01)
    (row,) = rows(tmp_path)
    assert row["error"].startswith("timed out") and row["collisions"] == ""
    assert (tmp_path / "cells" / "loss=0_latency=0_seed=7.failed").is_dir()
    assert all((tmp_path / name).exists() for name in sweep.FIGURES)
    # the next call runs it again, and it completes
    assert sweep.sweep(TEST_ONE, [0.0], [0.0], 1, tmp_path, overrides=("run.duration=5",)) == path
    (row,) = rows(tmp_path)
    assert row["error"] == "" and float(row["sim_time"]) == 5.0
    assert json.loads((tmp_path / "sweep.json").read_text())["ran"] == 1
    assert not (tmp_path / "cells" / "loss=0_latency=0_seed=7.failed").exists()

"""`fleet report`: report.md's tables and outcome, and every figure, from a finished run."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from fleet.config import scenario as scenario_io
from fleet.tools import report as report_mod
from fleet.tools.launcher import run_memory
from fleet.tools.report import ReportError, report

pytest.importorskip("matplotlib")

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ("motion", "evaluation", "V", "psi", "n", "delta", "T", "D", "E", "encounters", "formation")


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Paper Test two (it has moving obstacles and formation changes), cut to 130 s."""
    out = tmp_path_factory.mktemp("run")
    sc = scenario_io.load(SCENARIOS / "paper-test-2.toml", ["run.duration=130"])
    run_memory(sc, out)
    return out


@pytest.fixture(scope="module")
def reported(finished: Path) -> tuple[Path, str]:
    path = report(finished)
    return path, path.read_text()


def test_report_md_has_the_outcome_and_table_2(finished: Path, reported: tuple[Path, str]) -> None:
    path, text = reported
    assert path == finished / "report.md"
    metrics = json.loads((finished / "metrics.json").read_text())
    assert "## Outcome" in text and "## Evaluation indices" in text
    assert "| USV | Index | V (m/s) | n (r/min) | δ (°) | T (s) | D (m) | E (m) |" in text
    for vid, v in metrics["vessels"].items():
        row = next(line for line in text.splitlines() if line.startswith(f"| {vid} | maximum |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert float(cells[2]) == pytest.approx(v["V"]["max"], abs=0.051)
        assert float(cells[3]) == pytest.approx(v["n_rpm"]["max"], abs=0.51)
        assert float(cells[6]) == pytest.approx(v["D"]["max"], abs=0.051)
        assert (cells[7] == "-") == (v["role"] == "leader")
        assert text.count(f"| {vid} |") == 1
    assert text.count("| minimum |") == text.count("| average |") == len(metrics["vessels"])
    assert "**Collisions**" in text and "**Goals**" in text and "**Minimum separation**" in text
    assert f"{metrics['min_separation']:.1f} m" in text
    assert "E_open" in text


def test_every_figure_is_a_non_empty_png(finished: Path, reported: tuple[Path, str]) -> None:
    _, text = reported
    for stem in FIGURES:
        png = finished / "figures" / f"{stem}.png"
        assert png.is_file(), f"no {png.name}"
        data = png.read_bytes()
        assert data[:8] == PNG and len(data) > 5_000, f"{png.name} is not a real PNG"
        assert f"figures/{png.name}" in text
    assert (finished / "figures" / "motion.png").stat().st_size > 50_000  # six map panels


def test_report_lists_every_encounter_of_the_metrics(finished: Path, reported: tuple[Path, str]) -> None:
    _, text = reported
    metrics = json.loads((finished / "metrics.json").read_text())
    assert "## Encounters" in text and f"Counts: {json.dumps(metrics['colregs'])}" in text
    assert metrics["encounters"], "Test two's movers meet the formation within 130 s"
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    assert len(rows) == len(metrics["encounters"])
    for row, r in zip(rows, metrics["encounters"], strict=True):
        assert row.startswith(f"| `{r['own']}` | `{r['other']}` | ") and f"| {r['rank']} |" in row


def test_report_tabulates_the_formation_measures_of_the_metrics(finished: Path, reported: tuple[Path, str]) -> None:
    _, text = reported
    metrics = json.loads((finished / "metrics.json").read_text())
    assert "## Formation" in text
    for vid, v in metrics["vessels"].items():
        row = next(line for line in text.splitlines() if line.startswith(f"| **{vid}** | "))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[3] == str(v["loops"])
        spans = ", ".join(f"{s['from']:.0f}-{s['to']:.0f}" for s in v["stuck"]) or "-"
        assert cells[4] == spans
        if v["in_formation"] is not None:
            assert float(cells[2]) == pytest.approx(v["in_formation"], abs=0.006)


def test_a_stretch_below_a_metre_a_second_is_reported_stuck(tmp_path: Path) -> None:
    # follower1's agent killed at 60 s: its hull winds down and lies still to the end
    kill = 'faults=[{vessel="follower1", kind="kill", at=60.0}]'
    sc = scenario_io.load(SCENARIOS / "paper-test-1.toml", [kill, "run.duration=150"])
    run_memory(sc, tmp_path)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    stuck = {vid: v["stuck"] for vid, v in metrics["vessels"].items() if v["stuck"]}
    assert set(stuck) == {"follower1"}, stuck
    (span,) = stuck["follower1"]
    assert 60.0 < span["from"] < 90.0 and span["to"] == 150.0
    text = report(tmp_path).read_text()
    for vid, spans in stuck.items():
        row = next(line for line in text.splitlines() if line.startswith(f"| **{vid}** | "))
        assert row.endswith(" | " + ", ".join(f"{s['from']:.0f}-{s['to']:.0f}" for s in spans) + " |")


def test_without_a_recording_the_caption_says_there_are_no_plans(reported: tuple[Path, str]) -> None:
    _, text = reported
    assert "No predicted trajectories: the run has no recording.rrd" in text


def test_snapshot_times_span_the_run(finished: Path) -> None:
    run = report_mod.load_run(finished)
    times = report_mod.snapshot_times(run)
    assert len(times) == report_mod.PANELS
    assert times[0] == 1.0 and times[-1] == run.series[run.scenario.leader.id]["t"][-1]
    assert times == sorted(set(times))


def test_report_without_metrics_still_writes_tables(finished: Path, tmp_path: Path) -> None:
    partial = tmp_path / "partial"
    partial.mkdir()
    for name in ("scenario.toml", "timeseries.csv", "timing.csv"):
        shutil.copy(finished / name, partial / name)
    text = report(partial).read_text()
    assert "metrics.json is missing" in text
    assert "| leader | maximum |" in text
    # the encounters evaluated afresh from timeseries.csv: the counts the simulator wrote
    assert f"Counts: {json.dumps(json.loads((finished / 'metrics.json').read_text())['colregs'])}" in text


def test_a_directory_that_is_not_a_run_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match="not a run directory"):
        report(tmp_path / "nowhere")
    with pytest.raises(ReportError, match="no scenario.toml"):
        report(tmp_path)

"""The Imazu set: scenarios/imazu/ is what scripts/make-imazu writes, and every target ship
meets the leader's undisturbed position at the meeting time."""

from __future__ import annotations

import importlib.machinery
import importlib.util
import math
from pathlib import Path

import pytest

from fleet.config.scenario import load

ROOT = Path(__file__).resolve().parents[2]
CASES = sorted((ROOT / "scenarios" / "imazu").glob("imazu-*.toml"))


def script():
    loader = importlib.machinery.SourceFileLoader("make_imazu", str(ROOT / "scripts" / "make-imazu"))
    spec = importlib.util.spec_from_loader("make_imazu", loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def test_the_files_are_what_the_script_writes(tmp_path: Path) -> None:
    make = script()
    assert make.main([str(tmp_path)]) == 0
    written = sorted(tmp_path.glob("*.toml"))
    assert [p.name for p in written] == [p.name for p in CASES] == [f"imazu-{n:02d}.toml" for n in range(1, 23)]
    for new, shipped in zip(written, CASES, strict=True):
        assert new.read_text() == shipped.read_text(), f"{shipped.name}: run scripts/make-imazu"


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_every_target_meets_the_leader_at_the_meeting_point(path: Path) -> None:
    make = script()
    sc = load(path)
    n = int(path.stem.split("-")[1])
    assert len(sc.dynamic) == (1 if n <= 4 else 2 if n <= 12 else 3)
    assert not sc.static and sc.random_field is None
    for m in sc.dynamic:
        x = m.start[0] + m.speed * math.cos(m.heading) * make.MEET_T
        y = m.start[1] + m.speed * math.sin(m.heading) * make.MEET_T
        assert math.dist((x, y), make.MEET) < 0.2, m.id
        # no target starts within the detection range of a formation still at rest
        for v in sc.vessels:
            assert math.dist(m.start, v.start) > sc.controller.detection_range, (m.id, v.id)

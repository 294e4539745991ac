"""Limits (docs/spec.md, "Limits"): counts, spacing of starts and slots, memory; one line, exit 2."""

import subprocess
import sys
from pathlib import Path

import pytest

from fleet.config import limits
from fleet.config.scenario import ScenarioError, loads
from fleet.tools import cli

from .cases import BASE, SCENARIOS, edit

ROOT = Path(__file__).resolve().parents[3]


def fleet_of(n: int, spacing: float = 30.0) -> str:
    """A leader and n - 1 followers on a line `spacing` m apart, each on its own slot."""
    rows = ['[[vessels]]\nid = "leader"\nrole = "leader"\nstart = [0.0, 0.0]\ngoal = [0.0, 1500.0]\n']
    for i in range(1, n):
        slot = f"{{ distance = {20.0 * i}, angle_deg = 0.0, priority = {i} }}"
        rows.append(f'[[vessels]]\nid = "f{i}"\nrole = "follower"\nstart = [{spacing * i}, -100.0]\nslot = {slot}\n')
    return "\n".join(rows)


def error(text: str, **kw) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        loads(text, **kw)
    return info.value


def test_starts_closer_than_three_hull_lengths_are_refused() -> None:
    # 3 hull lengths x 7.02 m = 21.06 m; follower1 20 m from the leader
    exc = error(edit("start = [-98.0, -69.0]", "start = [-20.0, 0.0]"))
    assert exc.key == "vessels[1].start"
    assert "3 hull lengths (21.06 m) from vessels[0].start" in str(exc)
    loads(edit("start = [-98.0, -69.0]", "start = [-21.1, 0.0]"))  # just clear


def test_the_gap_follows_the_longer_hull() -> None:
    # follower1's own length of 10 m: 3 x 10 = 30 m, so 25 m is too close
    text = edit("start = [-98.0, -69.0]", "start = [-25.0, 0.0]\nlength = 10.0")
    assert "(30 m)" in str(error(text))


def test_two_vessels_on_one_start() -> None:
    assert error(edit("start = [98.0, -69.0]", "start = [-98.0, -69.0]")).key == "vessels[2].start"


def test_two_followers_on_one_slot_are_refused() -> None:
    exc = error(edit("angle_deg = -55.0", "angle_deg = 55.0"))
    assert exc.key == "vessels[2].slot"
    assert "from follower1's slot" in str(exc) and "distance 120.0, angle_deg 55" in str(exc)


def test_a_task_that_puts_two_followers_on_one_slot_is_refused() -> None:
    task = "\n[[tasks]]\nat = 10.0\nduration = 5.0\nslots = { follower2 = { distance = 120.0, angle_deg = 55.0, priority = 2 } }\n"
    assert error(BASE + task).key == "tasks[0].slots.follower2"
    swap = "\n[[tasks]]\nat = 10.0\nduration = 5.0\nslots = { follower1 = { distance = 120.0, angle_deg = -55.0, priority = 1 }, follower2 = { distance = 120.0, angle_deg = 55.0, priority = 2 } }\n"
    assert loads(BASE + swap).tasks[0].slots["follower2"].distance == 120.0  # an exchange is fine


def test_counts_are_capped_only_when_limits_are_given() -> None:
    assert len(loads(fleet_of(6)).vessels) == 6
    exc = error(fleet_of(6), limits=limits.Limits(max_vessels=5))
    assert (exc.key, exc.got) == ("vessels", "6") and "--max-vessels" in str(exc)


def test_obstacles_are_counted_in_all() -> None:
    field = "\n[obstacles.random]\ncount = 8\n[[obstacles.static]]\ncenter = [500.0, 500.0]\nradius = 10.0\n"
    loads(BASE + field, limits=limits.Limits(max_obstacles=9))
    exc = error(BASE + field, limits=limits.Limits(max_obstacles=8))
    assert (exc.key, exc.got) == ("obstacles", "9")
    exc = error(BASE + field.replace("8", "100000000"), limits=limits.Limits())
    assert exc.key == "obstacles.random.count" and "at most 10000 obstacles" in str(exc)


def test_memory_estimate_against_what_is_available() -> None:
    sc = loads(fleet_of(10))
    # 10 x 250 MiB + 274 MiB = 2774 MiB
    assert limits.estimate_mib(10) == 2774.0
    limits.check_memory("f.toml", sc, 2774.0)
    limits.check_memory("f.toml", sc, None)  # unknown: allowed
    with pytest.raises(ScenarioError) as info:
        limits.check_memory("f.toml", sc, 2000.0)
    assert "2774 MiB, but 2000 MiB is available" in str(info.value) and info.value.key == "vessels"


def test_available_memory_reads_meminfo_and_the_cgroup_limit(tmp_path) -> None:
    (tmp_path / "proc").mkdir()
    (tmp_path / "proc/meminfo").write_text("MemTotal: 24683588 kB\nMemAvailable:   8388608 kB\n")
    assert limits.available_mib(tmp_path) == 8192.0
    cg = tmp_path / "sys/fs/cgroup"
    cg.mkdir(parents=True)
    (cg / "memory.max").write_text("max\n")
    assert limits.available_mib(tmp_path) == 8192.0
    # a 6 GiB cgroup with 1 GiB in use leaves 5120 MiB
    (cg / "memory.max").write_text(f"{6 * 2**30}\n")
    (cg / "memory.current").write_text(f"{2**30}\n")
    assert limits.available_mib(tmp_path) == 5120.0
    assert limits.available_mib(tmp_path / "nowhere") is None


def test_fleet_check_refuses_a_run_that_would_not_fit(tmp_path, monkeypatch, capsys) -> None:
    path = tmp_path / "ten.toml"
    path.write_text(fleet_of(10))
    monkeypatch.setattr(limits, "available_mib", lambda: 1000.0)
    with pytest.raises(SystemExit) as info:
        cli.main(["check", str(path)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"fleet: {path}: vessels: expected a run that fits in memory")


def test_the_flags_raise_the_caps(tmp_path, monkeypatch, capsys) -> None:
    path = tmp_path / "six.toml"
    path.write_text(fleet_of(6))
    monkeypatch.setattr(limits, "available_mib", lambda: None)
    with pytest.raises(SystemExit):
        cli.main(["check", str(path), "--max-vessels", "5"])
    assert cli.main(["check", str(path), "--max-vessels", "6"]) == 0
    with pytest.raises(SystemExit):
        cli.main(["run", str(SCENARIOS / "paper-test-1.toml"), "--max-obstacles", "29", "--out", str(tmp_path / "r")])
    assert "paper-test-1.toml: obstacles.random.count: expected at most 29 obstacles" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()  # refused before anything ran


def test_a_thousand_vessels_exit_2_with_one_line(tmp_path) -> None:
    path = tmp_path / "thousand.toml"
    path.write_text(fleet_of(1000))
    proc = subprocess.run([sys.executable, "-m", "fleet.tools.cli", "check", str(path)], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"fleet: {path}: vessels: expected at most 50 vessels (raise it with --max-vessels), got 1000"

"""The command line on bad input: exit 2, one line naming file and key, never a traceback."""

import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[2]

CASES = {
    "unknown-key.toml": ('[run]\nname = "x"\nspeed = 3\n[[vessels]]\nid = "l"\nrole = "leader"\ngoal = [100.0, 100.0]\n', "run.speed"),
    "negative-radius.toml": (
        '[[vessels]]\nid = "l"\nrole = "leader"\nstart = [0.0, 0.0]\ngoal = [900.0, 900.0]\n[[obstacles.static]]\ncenter = [500.0, 500.0]\nradius = -4.0\n',
        "obstacles.static[0].radius",
    ),
    "two-leaders.toml": ('[[vessels]]\nid = "a"\nrole = "leader"\ngoal = [9.0, 9.0]\n[[vessels]]\nid = "b"\nrole = "leader"\ngoal = [9.0, 9.0]\n', "vessels"),
    "syntax.toml": ("[run\nname = 1\n", ""),
    "empty.toml": ("", ""),
}


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_scenarios_exit_2_with_one_clear_line(tmp_path, command, name):
    text, key = CASES[name]
    path = tmp_path / name
    path.write_text(text)
    args = [str(BIN / "fleet"), command, str(path)] + (["--bus", "memory", "--out", str(tmp_path / "out")] if command == "run" else [])
    proc = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert name in lines[0] and key in lines[0]
    assert not (tmp_path / "out").exists()  # nothing was started or written


def test_binary_file(tmp_path):
    path = tmp_path / "blob.toml"
    path.write_bytes(bytes(range(256)))
    proc = subprocess.run([str(BIN / "fleet"), "check", str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "blob.toml" in proc.stderr


def test_missing_file():
    proc = subprocess.run([str(BIN / "fleet"), "check", "nowhere.toml"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "nowhere.toml" in proc.stderr and "Traceback" not in proc.stderr


def test_unknown_option_exits_2():
    proc = subprocess.run([str(BIN / "fleet"), "run", str(ROOT / "scenarios" / "paper-test-1.toml"), "--warp"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_shipped_scenarios_check_ok():
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        # fleet-100 is above the default vessel cap, and 100 agent processes over Zenoh need
        # more memory than this machine has: it is checked as for the memory bus it runs on
        big = ["--max-vessels", "100", "--bus", "memory"] if path.stem == "fleet-100" else []
        proc = subprocess.run([str(BIN / "fleet"), "check", str(path), *big], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
        assert "ok" in proc.stdout


def test_fleet_100_is_refused_without_a_raised_vessel_cap():
    proc = subprocess.run([str(BIN / "fleet"), "check", str(ROOT / "scenarios" / "fleet-100.toml")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "vessels: expected at most 50 vessels" in proc.stderr


@pytest.mark.parametrize("program", ["world-sim", "obstacle-gen", "vessel-agent"])
def test_every_node_says_how_to_start_it_alone(program):
    proc = subprocess.run([str(BIN / program), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
    assert "--connect" in proc.stdout and "another machine" in " ".join(proc.stdout.split())


def test_progress_without_a_terminal_prints_each_10_percent_once():
    import io

    from fleet.tools.cli import Progress

    stream = io.StringIO()
    bar = Progress("run", stream)
    for t in [0.5 * i for i in range(801)] + [400.0] * 70:  # the end repeats while nodes shut down
        bar(t, 400.0)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11, lines  # 0 %, 10 %, ..., 100 %
    assert len(set(lines)) == len(lines)
    assert "\r" not in stream.getvalue()


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize(
    "item, key",
    [
        ("environment.current_speed=-1", "environment.current_speed"),
        ("environment.current_tau=0", "environment.current_tau"),
        ("environment.gusts=3", "environment.gusts"),
        ("controller.weights.colregs=-2", "controller.weights.colregs"),
    ],
)
def test_a_bad_environment_or_colregs_override_exits_2_with_one_line(tmp_path, command, item, key):
    extra = ["--bus", "memory", "--out", str(tmp_path / "out")] if command == "run" else []
    args = [str(BIN / "fleet"), command, str(ROOT / "scenarios" / "paper-test-1.toml"), "--set", item, *extra]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=60)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and key in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()

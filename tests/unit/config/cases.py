"""Scenario texts the config tests share: a three-vessel base to edit, and the shipped files."""

from pathlib import Path

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
SHIPPED = sorted(SCENARIOS.glob("*.toml"))

SLOT = "{ distance = 1.0, angle_deg = 0.0, priority = 1 }"
MOVER = "start = [900.0, 300.0]\nheading_deg = 0\nspeed = 1\n"

BASE = """\
[[vessels]]
id = "leader"
role = "leader"
start = [0.0, 0.0]
goal = [0.0, 1500.0]

[[vessels]]
id = "follower1"
role = "follower"
start = [-98.0, -69.0]
slot = { distance = 120.0, angle_deg = 55.0, priority = 1 }

[[vessels]]
id = "follower2"
role = "follower"
start = [98.0, -69.0]
slot = { distance = 120.0, angle_deg = -55.0, priority = 2 }
"""


def edit(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)

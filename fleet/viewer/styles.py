"""The run's colours, shared by the viewer and `fleet report`'s figures (RGB, 0-255).

The paper's colours: leader blue, follower 1 red, follower 2 magenta; then others. No
rerun here: the report imports this module where rerun is not installed.
"""

from __future__ import annotations

from fleet.core.params import Scenario

Color = tuple[int, int, int]

LEADER_COLOR: Color = (31, 64, 230)
FOLLOWER_COLORS: tuple[Color, ...] = (
    (220, 30, 30),
    (210, 0, 210),
    (255, 140, 0),
    (120, 70, 200),
    (140, 90, 30),
    (110, 110, 0),
    (60, 60, 60),
)
PLAN_COLOR: Color = (0, 170, 0)
STATIC_OBSTACLE_COLOR: Color = (90, 90, 90)
DYNAMIC_OBSTACLE_COLOR: Color = (0, 185, 200)
GOAL_COLOR: Color = (0, 120, 0)
AREA_COLOR: Color = (128, 128, 128)  # visible on the viewer's light and dark themes


def vessel_colors(scenario: Scenario) -> dict[str, Color]:
    """RGB per vessel id: the leader blue, followers in scenario order red, magenta, ..."""
    out: dict[str, Color] = {}
    followers = 0
    for v in scenario.vessels:
        if v.role == "leader":
            out[v.id] = LEADER_COLOR
        else:
            out[v.id] = FOLLOWER_COLORS[followers % len(FOLLOWER_COLORS)]
            followers += 1
    return out

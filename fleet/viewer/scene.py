"""The scene's fixed part: the layout, and what is logged once (static) before the run.

Styles (colours, radii, labels, range sizes) are logged once as static components; each
tick then logs only the geometry, which costs a fraction of a full archetype.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from fleet.core.params import Scenario, Vessel
from fleet.viewer.recording import TIMELINE, entity_name
from fleet.viewer.styles import AREA_COLOR, DYNAMIC_OBSTACLE_COLOR, GOAL_COLOR, PLAN_COLOR, Color, vessel_colors

if TYPE_CHECKING:
    import rerun as rr

SERIES = (  # entity name, view title
    ("V", "V, speed (m/s)"),
    ("psi", "ψ, heading (deg, unwrapped)"),
    ("n", "n, thruster (r/min)"),
    ("delta", "δ, propulsion angle (deg)"),
    ("T", "T, decision time (s)"),
    ("D", "D, distance to obstacles (m)"),
    ("E", "E, formation error (m)"),
)


def hull_outline(x: float, y: float, psi: float, length: float) -> np.ndarray:
    """The hull's outline at true size, bow forward: (6, 2) closed polygon, m."""
    half, beam = length / 2.0, length * 0.2
    local = np.array([[half, 0.0], [half * 0.4, beam], [-half, beam], [-half, -beam], [half * 0.4, -beam], [half, 0.0]])
    c, s = math.cos(psi), math.sin(psi)
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def blueprint(scenario: Scenario) -> Any:
    """The layout: the map beside the time series, comms and the event log."""
    import rerun.blueprint as rrb

    (x0, x1), (y0, y1) = scenario.area
    pad = 0.04 * max(x1 - x0, y1 - y0)
    bounds = rrb.VisualBounds2D(x_range=[x0 - pad, x1 + pad], y_range=[-y1 - pad, -y0 + pad])  # map/world flips y
    # The vessels' colours are the same in every plot: one legend (on V) is enough.
    series = [
        rrb.TimeSeriesView(
            origin=f"/series/{name}", name=title, plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom, visible=name == "V")
        )
        for name, title in SERIES
    ]
    comms = rrb.Vertical(
        rrb.TimeSeriesView(origin="/comms/staleness", name="Newest report's age (s)"),
        rrb.TimeSeriesView(origin="/comms/mode", name="Peer mode: 0 fresh, 1 stale, 2 contact, 3 none"),
        rrb.TimeSeriesView(
            origin="/comms", contents=["/comms/delivered/**", "/comms/dropped/**"], name="Peer reports delivered / dropped"
        ),
        rrb.TextLogView(origin="/events", name="Events"),
        rrb.TextDocumentView(origin="/comms/stats", name="Node counters"),
        row_shares=[2, 2, 2, 3, 2],
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="/map", name="Map", visual_bounds=bounds),
            rrb.Grid(*series, grid_columns=2),
            comms,
            column_shares=[5, 4, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE, play_state="following", state="collapsed"),
        collapse_panels=True,
    )


def log_static(rec: rr.RecordingStream, scenario: Scenario) -> set[str]:
    """What does not change: the flip, the area, goals, starts, and every entity's style.

    Returns the ids of the moving obstacles whose style is now logged.
    """
    import rerun as rr

    colors = vessel_colors(scenario)
    rec.log("map/world", rr.Transform3D(mat3x3=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), static=True)
    (x0, x1), (y0, y1) = scenario.area
    rec.log(
        "map/world/area",
        rr.LineStrips2D(
            [[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]], colors=[AREA_COLOR], radii=rr.Radius.ui_points(1.0)
        ),
        static=True,
    )
    for v in scenario.vessels:
        _log_vessel_styles(rec, scenario, v, colors[v.id])
    movers = _log_mover_styles(rec, scenario)
    _log_series_styles(rec, scenario, colors)
    rec.log(
        "comms/stats",
        rr.TextDocument("The nodes report their counters at the end of the run.", media_type="text/markdown"),
        static=True,
    )
    return movers


def _log_vessel_styles(rec: rr.RecordingStream, scenario: Scenario, v: Vessel, color: Color) -> None:
    """One vessel's start and goal, and the style of its hull, marker, trail, ranges, plan, targets."""
    import rerun as rr

    ui = rr.Radius.ui_points
    c = scenario.controller
    d_a, d_r, goal_radius = c.detection_range, c.safety_range, c.goal_radius
    base = f"map/world/vessels/{entity_name(v.id)}"
    rec.log(
        f"{base}/start",
        rr.Points2D([v.start], colors=[color], radii=ui(4.0), labels=[f"{v.id} start"], show_labels=False),
        static=True,
    )
    if v.goal is not None:
        rec.log(
            f"map/world/goal/{entity_name(v.id)}",
            rr.Ellipses2D(
                centers=[v.goal],
                half_sizes=[[goal_radius, goal_radius]],
                colors=[GOAL_COLOR],
                line_radii=ui(1.5),
                labels=[f"{v.id} goal"],
            ),
            static=True,
        )
    rec.log(f"{base}/hull", rr.LineStrips2D.from_fields(colors=[color], radii=ui(1.5)), static=True)
    rec.log(
        f"{base}/marker",
        rr.Points2D.from_fields(colors=[color], radii=ui(4.0), labels=[v.id], show_labels=True),
        static=True,
    )
    rec.log(f"{base}/heading", rr.Arrows2D.from_fields(colors=[color], radii=ui(1.0)), static=True)
    rec.log(f"{base}/trail", rr.LineStrips2D.from_fields(colors=[color], radii=ui(1.0)), static=True)
    rec.log(
        f"{base}/ranges",
        rr.Ellipses2D.from_fields(
            half_sizes=[[d_a, d_a], [d_r, d_r]],
            colors=[(*color, 70), (*color, 140)],
            line_radii=ui(0.75),
            labels=[f"{v.id} detection range {d_a:.0f} m", f"{v.id} safety range {d_r:.0f} m"],
            show_labels=False,
        ),
        static=True,
    )
    rec.log(
        f"{base}/plan",
        rr.LineStrips2D.from_fields(colors=[PLAN_COLOR], radii=ui(1.25), labels=[f"{v.id} predicted"], show_labels=False),
        static=True,
    )
    rec.log(
        f"{base}/target",
        rr.Points2D.from_fields(colors=[color], radii=ui(3.0), labels=[f"{v.id} sub-target"], show_labels=False),
        static=True,
    )
    if v.role == "follower":
        rec.log(
            f"{base}/slot",
            rr.Points2D.from_fields(colors=[color], radii=ui(2.0), labels=[f"{v.id} slot"], show_labels=False),
            static=True,
        )


def _log_mover_styles(rec: rr.RecordingStream, scenario: Scenario) -> set[str]:
    """The style of every moving obstacle the scenario lists; returns their ids."""
    import rerun as rr

    movers: set[str] = set()
    for m in scenario.dynamic:
        rec.log(
            f"map/world/obstacles/{entity_name(m.id)}",
            rr.Ellipses2D.from_fields(
                half_sizes=[[m.radius, m.radius]],
                colors=[DYNAMIC_OBSTACLE_COLOR],
                labels=[m.id],
                show_labels=True,
                line_radii=rr.Radius.ui_points(1.5),
            ),
            static=True,
        )
        movers.add(m.id)
    return movers


def _log_series_styles(rec: rr.RecordingStream, scenario: Scenario, colors: dict[str, Color]) -> None:
    """Line colours and names of every time series: V ... E per vessel, and the comms plots."""
    import rerun as rr

    for name, _ in SERIES:
        for v in scenario.vessels:
            if name == "E" and v.role != "follower":
                continue
            rec.log(
                f"series/{name}/{entity_name(v.id)}",
                rr.SeriesLines(colors=[colors[v.id]], names=[v.id], widths=[1.5]),
                static=True,
            )
    ids = [v.id for v in scenario.vessels]
    for v in ids:
        rec.log(f"comms/staleness/{entity_name(v)}", rr.SeriesLines(colors=[colors[v]], names=[v]), static=True)
        rec.log(
            f"comms/delivered/{entity_name(v)}",
            rr.SeriesLines(colors=[colors[v]], names=[f"{v} delivered"]),
            static=True,
        )
        rec.log(
            f"comms/dropped/{entity_name(v)}",
            rr.SeriesLines(colors=[colors[v]], names=[f"{v} dropped"], widths=[3.0]),
            static=True,
        )
        for peer in ids:
            if peer != v:
                rec.log(
                    f"comms/mode/{entity_name(v)}/{entity_name(peer)}",
                    rr.SeriesLines(colors=[colors[v]], names=[f"{v} ← {peer}"]),
                    static=True,
                )

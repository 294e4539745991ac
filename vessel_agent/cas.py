"""One CAS decision: state, target, obstacles and peers -> command, plan, diagnostics (sec. III)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fleet.core import geometry
from fleet.core.model import X, Y, rollout, steady_surge
from fleet.core.params import Controller, VesselModel
from vessel_agent import colregs, control_set, cost, route, terms
from vessel_agent import drift as drift_estimate


@dataclass(frozen=True)
class Peer:
    """Another vessel as an internal obstacle: its predicted track and its hull radius.

    times: (J,) s relative to the decision instant; track: (J, 2) m.
    """

    id: str
    times: np.ndarray
    track: np.ndarray
    radius: float


@dataclass(frozen=True)
class Decision:
    """What one decision chose and why.

    command: (delta rad, n r/min); plan: (S+1, 2) the chosen predicted positions, with
    `plan_step` s between them; terms: the chosen candidate's score of each term by name
    (`vessel_agent.terms.NAMES`); do: its f2, the least obstacle distance; candidates: K;
    pruned: how many eq. 9 removed.
    """

    command: tuple[float, float]
    plan: np.ndarray
    plan_step: float
    terms: dict[str, float]
    do: float
    candidates: int
    pruned: int
    fallback: bool


def obstacle_tracks(obstacles: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle centres at the rollout's times and their radii.

    obstacles: (M, 5) of x, y, radius, vx, vy; times: (S+1,) -> (S+1, M, 2), (M,).
    """
    if len(obstacles) == 0:
        return np.zeros((len(times), 0, 2)), np.zeros(0)
    return geometry.move(obstacles, times)[:, :, :2], obstacles[:, 2]


def peer_tracks(peers: list[Peer], times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Peer centres at the rollout's times and their radii: (S+1,) -> (S+1, P, 2), (P,).

    A peer's radius is its hull radius plus the controller's peer margin.
    """
    if not peers:
        return np.zeros((len(times), 0, 2)), np.zeros(0)
    track = np.stack([geometry.resample_track(pr.times, pr.track, times) for pr in peers], axis=1)
    return track, np.array([pr.radius for pr in peers])


def relevant(obstacles: np.ndarray, position: np.ndarray, reach: float, d_r: float) -> np.ndarray:
    """The obstacles that any rollout could bring within d_r: (M, 5) -> (M', 5).

    reach: how far the vessel can travel over the horizon, m. A moving obstacle may close
    the gap too: its margin grows with its speed, as reach * (1 + speed / 5 m/s), which
    exceeds reach + speed * horizon whenever the vessel can do 5 m/s (reach / 5 > horizon), so
    nothing that could matter is dropped (a loose bound, kept because the shipped results
    were measured with it).
    """
    if len(obstacles) == 0:
        return obstacles
    gap = np.hypot(obstacles[:, 0] - position[0], obstacles[:, 1] - position[1]) - obstacles[:, 2]
    return obstacles[gap <= d_r + reach * (1.0 + np.hypot(obstacles[:, 3], obstacles[:, 4]) / 5.0)]


def near_traffic(traffic: list[Peer], position: np.ndarray, reach: float) -> list[Peer]:
    """The traffic whose predicted track (as a polyline) passes within `reach` m of
    `position`: what any rollout could bring within d_r (the caller's reach adds d_r to how
    far the vessel can go in a horizon). Far traffic costs a decision nothing."""
    return [ship for ship in traffic if route.off_route(ship.track, position) <= reach]


def travel(reach: float, drift: np.ndarray | None, horizon: float) -> float:
    """How far a rollout can end from where it starts, m, for `near_peers`: the vessel's own
    reach over the horizon with a fifth and 10 m to spare, plus the drift's."""
    return 1.2 * reach + 10.0 + (float(np.hypot(*drift)) * horizon if drift is not None else 0.0)


def near_peers(peers: list[Peer], position: np.ndarray, reach: float, horizon: float) -> list[Peer]:
    """The peers that could come within `reach` m of `position` (plus their radius) over the
    horizon; at least one when there are any.

    Exact for the decision: rollouts stay within the vessel's travel of `position`, so with
    `reach` that travel + d_r + the own radius, a peer dropped here reads more than d_r on
    every rollout, which the safety term and the pruning cap at d_r anyway. One peer is
    always kept, since no peer at all reads +inf (`terms.PeerClearance`), not d_r. A peer's
    positions lie in its track's bounding box, but for the extrapolation past its plan's end
    (`geometry.resample_track`), which moves it at most its last speed times the time left.
    At 30 vessels a follower had 29 peers and usually a few within reach: each one costs a
    resample and its share of the safety kernel.
    """
    if len(peers) <= 1:
        return peers
    gaps = np.empty(len(peers))
    by_length: dict[int, list[int]] = {}
    for i, pr in enumerate(peers):
        by_length.setdefault(len(pr.times), []).append(i)
    for length, idx in by_length.items():  # one batch in a steady run: every plan has J points
        tracks = np.stack([peers[i].track for i in idx])  # (B, J, 2)
        box = np.maximum(np.maximum(tracks.min(axis=1) - position, position - tracks.max(axis=1)), 0.0)
        gap = np.hypot(box[:, 0], box[:, 1]) - np.array([peers[i].radius for i in idx])
        if length > 1:
            times = np.stack([peers[i].times for i in idx])  # (B, J)
            speed = np.hypot(*(tracks[:, -1] - tracks[:, -2]).T) / (times[:, -1] - times[:, -2])
            gap -= speed * np.maximum(horizon - times[:, -1], 0.0)
        gaps[idx] = gap
    near = [pr for pr, gap in zip(peers, gaps, strict=True) if gap <= reach]
    return near or [peers[int(np.argmin(gaps))]]


def predict(
    state: np.ndarray,
    cmds: np.ndarray,
    p: VesselModel,
    c: Controller,
    interval: float,
    ramp_from: float | None,
    rudder_bias: float,
    until: np.ndarray | None = None,
) -> np.ndarray:
    """The rollouts of candidates held (ramp_from None) or ramped from the last rudder command
    (`fleet.core.model.steering_ramp`), up to `until` when given: (K, S+1, 9)."""
    if rudder_bias == 0.0:
        return rollout(state, cmds, p, c.horizon, c.prediction_step, ramp_from, interval, ramp_until=until)
    return drift_estimate.biased_rollout(state, cmds, p, c, ramp_from, interval, rudder_bias, until)


def rollouts(
    state: np.ndarray,
    last: tuple[float, float],
    p: VesselModel,
    c: Controller,
    interval: float,
    n_max: float | None,
    slower: bool,
    rudder_bias: float,
    unwind: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The control set (K, 2) and its rollouts (K, S+1, 9): eq. 5-7's grid, with the slower
    thrust levels and the eased helm (`slower`: a follower tracking its slot,
    `control_set.easing`) and, with `unwind`, every rudder step again as a ramp that keeps its
    rate (see `decide`)."""
    grid = control_set.candidates(last[0], last[1], p, c, interval, n_max)
    cmds = np.concatenate([grid, control_set.slower(last[0], last[1], p, c, interval, c.speed_levels)]) if slower else grid
    ramp_from = last[0] if c.steering == "ramp" else None
    sets = [(cmds, predict(state, cmds, p, c, interval, ramp_from, rudder_bias))]
    if ramp_from is None:  # with steering = "ramp" every candidate ramps already
        if unwind:
            ramps = grid[grid[:, 0] != last[0]]  # the grid's rudder steps again; a zero step ramps nowhere: it is held already
            sets.append((ramps, predict(state, ramps, p, c, interval, last[0], rudder_bias)))
        eases, until = control_set.easing(last[0], grid, p, c, interval) if slower else (np.zeros((0, 2)), None)
        if len(eases):
            sets.append((eases, predict(state, eases, p, c, interval, last[0], rudder_bias, until)))
    if len(sets) == 1:
        return sets[0]
    return np.concatenate([s[0] for s in sets]), np.concatenate([s[1] for s in sets])


def windows(
    traj: np.ndarray, times: np.ndarray, keep: np.ndarray, safety: np.ndarray, c: Controller, reference: np.ndarray | None, slots: tuple[np.ndarray, np.ndarray] | None
) -> np.ndarray:
    """`keep` narrowed by a follower's heading window (with a `reference`) and by the formation
    window of whoever leads (with `slots`), each of which gives way to safety (`cost`)."""
    if reference is not None and c.heading_window < np.pi:
        keep = cost.heading_window(traj, reference, keep, safety, c.heading_window, c.window_slack, c.window_clear)
    if slots is not None:
        keep = cost.formation_window(traj, *slots, keep, safety, float(times[1] - times[0]), c.slot_slack, c.window_clear)
    return keep


# A follower's end slot counts as reached in a rollout this share of `goal_radius` from it
# (`cost.approach`). At the whole radius every rollout that touched the end area's edge
# scored as there, and a follower could ease off tick by tick onto the edge and stop
# there, 30.00 m off (fleet-30 seed 1's f07 with the leader aimed at its end area, tried
# in the sixteenth round); half the radius sent dense-field's follower 1 round its slot.
END_REACH = 0.75


def decide(
    state: np.ndarray,
    last_command: tuple[float, float],
    target: np.ndarray,
    obstacles: np.ndarray,
    peers: list[Peer],
    p: VesselModel,
    c: Controller,
    interval: float,
    n_max: float | None = None,
    detour: bool = False,
    reference: np.ndarray | None = None,
    drift: np.ndarray | None = None,
    rudder_bias: float = 0.0,
    targets: tuple[np.ndarray, tuple[colregs.Encounter, ...]] | None = None,
    traffic: list[Peer] | None = None,
    unwind: bool = False,
    end_slot: bool = False,
    slots: tuple[np.ndarray, np.ndarray] | None = None,
) -> Decision:
    """Choose the best (delta, n) for the next interval (eq. 5-11).

    state: (9,); target: (2,) m; obstacles: (M, 5) detected circles with velocities;
    peers: internal obstacles (followers only); n_max: the leader's thrust limit (eq. 20);
    reference: (S+1, 2) a follower's slot at the rollout's times (f5), which also adds the
    slower thrust levels to the control set; drift: (2,) m/s the vessel's own estimate of
    its drift over ground (`vessel_agent.drift`), added to every rollout, or None;
    rudder_bias: rad the rollouts add to every steering command and to the gear, for the
    yaw moment the model misses (`vessel_agent.drift.rudder_bias`); targets: the target
    ships (T, 5) and the vessel's memory of each, for the COLREGs term (None: the moving
    obstacles within reach, each judged as it is now); traffic: the vessels of other
    formations at their predicted tracks (`vessel_agent.groups`), avoided at the full d_r
    like moving obstacles (None or empty: one formation, the paper's J bit for bit); unwind:
    a follower deep in a one-way turn (`vessel_agent.turning`): every rudder step is also
    weighed as a ramp that keeps its rate (`fleet.core.model.steering_ramp`), so that the
    rudder unwinding towards the other side is a candidate (none with `steering = "ramp"`,
    whose candidates all ramp); end_slot: the reference is a follower's end slot, held
    still, which f5 scores by the path to go (`cost.approach`); slots: whoever leads, its
    followers' slots and speeds (`windows`), or None. Every term of `terms.Objective` scores one rollout of the K candidates.
    """
    cmds, traj = rollouts(state, last_command, p, c, interval, n_max, reference is not None, rudder_bias, unwind)
    times = np.linspace(0.0, c.horizon, traj.shape[1])
    if drift is not None:
        traj = drift_estimate.shift(traj, times, drift)
    own_radius = p.length / 2.0
    reach = max(steady_surge(p.max_rpm, p), float(np.hypot(state[3], state[4]))) * c.horizon
    near = relevant(obstacles, state[:2], reach, c.safety_range)
    aim = np.asarray(target, dtype=float)
    if detour and len(near):
        still = near[(near[:, 3] == 0.0) & (near[:, 4] == 0.0)]
        heading = float(state[2] + np.arctan2(state[4], max(state[3], 1e-9)))
        aim = cost.waypoint(state[:2], aim, still[:, :3], own_radius + c.detour_margin, heading, c.safety_range)

    ships = near_traffic(traffic, state[:2], c.safety_range + reach) if traffic else []
    peers = near_peers(peers, state[:2], travel(reach, drift, c.horizon) + c.safety_range + own_radius, c.horizon)
    objective = terms.Objective.of(c, p, traffic=bool(ships))
    ctx = terms.Context(traj, cmds, times, *obstacle_tracks(near, times), *peer_tracks(peers, times), aim, own_radius, reference, drift=drift, end_reach=c.goal_radius * END_REACH if end_slot else 0.0)
    if ships:
        ctx = replace(ctx, **dict(zip(("traffic", "traffic_radii"), peer_tracks(ships, times), strict=True)))
    if objective.colregs:  # the target ships: moving obstacles (peers are never among them)
        if targets is None:
            ctx = replace(ctx, targets=near[np.hypot(near[:, 3], near[:, 4]) > 0.0])
        else:
            ctx = replace(ctx, targets=targets[0], encounters=targets[1])
    ctx = terms.measure(ctx, objective.sources)
    scores = terms.scores(objective.terms, ctx)
    keep = objective.pruning.keep(ctx)
    keep = windows(traj, times, keep, scores["safety"], c, reference, slots)
    j = terms.combine(scores, objective.weights, keep)
    best, fallback = cost.choose(j, keep, scores["safety"], scores["rapidity"])
    return Decision(
        command=(float(cmds[best, 0]), float(cmds[best, 1])),
        plan=traj[best, :, [X, Y]].T.copy(),
        plan_step=float(times[1] - times[0]),
        terms={name: float(score[best]) for name, score in scores.items()},
        do=float(scores["safety"][best]),
        candidates=len(cmds),
        pruned=int((~keep).sum()),
        fallback=fallback,
    )

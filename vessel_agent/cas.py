"""One CAS decision: state, target, obstacles and peers -> command, plan, diagnostics (sec. III)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleet.core import geometry
from fleet.core.model import X, Y, rollout, steady_surge
from fleet.core.params import Controller, VesselModel
from vessel_agent import control_set, cost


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
    `plan_step` s between them; terms: the chosen candidate's (f1, f2, f3, f4); do: its
    least obstacle distance; candidates: K; pruned: how many eq. 9 removed.
    """

    command: tuple[float, float]
    plan: np.ndarray
    plan_step: float
    terms: tuple[float, float, float, float]
    do: float
    candidates: int
    pruned: int
    fallback: bool


def obstacle_tracks(
    obstacles: np.ndarray, peers: list[Peer], times: np.ndarray, own_radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle centres at the rollout's times and their radii.

    obstacles: (M, 5) of x, y, radius, vx, vy; times: (S+1,) -> (S+1, M+P, 2), (M+P,).
    A peer's radius is its hull radius plus the controller's peer margin.
    """
    moved = geometry.move(obstacles, times)[:, :, :2] if len(obstacles) else np.zeros((len(times), 0, 2))
    radii = obstacles[:, 2] if len(obstacles) else np.zeros(0)
    if not peers:
        return moved, radii
    peer_tracks = np.stack([geometry.resample_track(pr.times, pr.track, times) for pr in peers], axis=1)
    peer_radii = np.array([pr.radius for pr in peers])
    return np.concatenate([moved, peer_tracks], axis=1), np.concatenate([radii, peer_radii])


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
) -> Decision:
    """Choose the best (delta, n) for the next interval (eq. 5-11).

    state: (9,); target: (2,) m; obstacles: (M, 5) detected circles with velocities;
    peers: internal obstacles (followers only); n_max: the leader's thrust limit (eq. 20).
    """
    cmds = control_set.candidates(last_command[0], last_command[1], p, c, interval, n_max)
    ramp_from = last_command[0] if c.steering == "ramp" else None
    traj = rollout(state, cmds, p, c.horizon, c.prediction_step, ramp_from, interval)  # (K, S+1, 9)
    times = np.linspace(0.0, c.horizon, traj.shape[1])
    own_radius = p.length / 2.0
    reach = max(steady_surge(p.max_rpm, p), float(np.hypot(state[3], state[4]))) * c.horizon
    near = relevant(obstacles, state[:2], reach, c.safety_range)
    tracks, radii = obstacle_tracks(near, [], times, own_radius)
    do = cost.safety(traj, tracks, radii, c.safety_range, own_radius)
    clearance = do
    if peers:
        # Peers are internal obstacles (sec. IV-C), but a formation keeps them within d_r all
        # the time: counted at full range they would push every follower away from its own
        # formation. A peer counts only inside `peer_range`, scaled so that at that range it
        # reads d_r and the term stays continuous; pruning (eq. 9) uses the true distance.
        peer_tracks, peer_radii = obstacle_tracks(np.zeros((0, 5)), peers, times, own_radius)
        gap = cost.safety(traj, peer_tracks, peer_radii, c.safety_range, own_radius)
        do = np.minimum(do, gap * (c.safety_range / c.peer_range))
        clearance = np.minimum(clearance, gap)

    aim = np.asarray(target, dtype=float)
    if detour and len(near):
        still = near[(near[:, 3] == 0.0) & (near[:, 4] == 0.0)]
        heading = float(state[2] + np.arctan2(state[4], max(state[3], 1e-9)))
        aim = cost.waypoint(state[:2], aim, still[:, :3], own_radius + c.detour_margin, heading, c.safety_range)
    terms = np.stack(
        [
            cost.attainability(traj, aim),
            np.minimum(do, c.safety_range),
            cost.stability(cmds, p.max_delta),
            cost.rapidity(traj),
        ]
    )
    keep = cost.admissible(traj, clearance, p)
    best, fallback = cost.choose(terms, np.array([c.weights.attainability, c.weights.safety, c.weights.stability, c.weights.rapidity]), keep, terms[3])
    return Decision(
        command=(float(cmds[best, 0]), float(cmds[best, 1])),
        plan=traj[best, :, [X, Y]].T.copy(),
        plan_step=float(times[1] - times[0]),
        terms=tuple(float(t) for t in terms[:, best]),  # type: ignore[arg-type]
        do=float(terms[1, best]),
        candidates=len(cmds),
        pruned=int((~keep).sum()),
        fallback=fallback,
    )

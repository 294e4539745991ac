"""The paper's cost terms, pruning, normalisation and the choice, as plain functions (eq. 8-11).

Every term scores the same batch of K candidate rollouts; all four are "greater is better".
`vessel_agent.terms` binds them to their parameters and names.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fleet.core import kernels
from fleet.core.model import PSI, U, V, X, Y, stop_distance
from fleet.core.params import VesselModel


def angle_between(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """|a - b| wrapped to [0, pi], rad (element-wise)."""
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - b))))


def signed(a: np.ndarray | float) -> np.ndarray:
    """a wrapped to [-pi, pi), rad (element-wise)."""
    return np.remainder(np.asarray(a) + np.pi, 2.0 * np.pi) - np.pi


def end_course(end: np.ndarray) -> np.ndarray:
    """Course through the water of states, rad: heading plus drift angle, (..., 9) -> (...)
    (each rollout's end state, (K, 9), or every state of the rollouts, (K, S+1, 9))."""
    return end[..., PSI] + np.arctan2(end[..., V], np.maximum(end[..., U], 1e-9))


def attainability(traj: np.ndarray, target: np.ndarray, drift: np.ndarray | None = None) -> np.ndarray:
    """f1 = pi - theta at the end of each rollout (eq. 8): (K, S+1, 9), (2,) -> (K,).

    theta is the angle between the predicted course over ground and the bearing from the
    predicted position to the target, wrapped to [0, pi]. drift: (2,) m/s added to the
    velocity through the water for the course over ground, or None (the paper's: none).
    """
    end = traj[:, -1]
    if drift is None:
        course = end_course(end)
    else:
        cos_p, sin_p = np.cos(end[:, PSI]), np.sin(end[:, PSI])
        vx = end[:, U] * cos_p - end[:, V] * sin_p + drift[0]
        vy = end[:, U] * sin_p + end[:, V] * cos_p + drift[1]
        course = np.arctan2(vy, vx)
    bearing = np.arctan2(target[1] - end[:, Y], target[0] - end[:, X])
    theta = angle_between(bearing, course)
    return np.pi - theta


def safety(traj: np.ndarray, tracks: np.ndarray, radii: np.ndarray, d_r: float, own_radius: float) -> np.ndarray:
    """f2 = do, the least distance to any obstacle's edge along each rollout, capped at d_r.

    traj: (K, S+1, 9); tracks: (S+1, M, 2) obstacle centres at the rollout's times (moving
    obstacles and peers at their predicted positions); radii: (M,) m -> (K,) m (eq. 8).
    """
    if tracks.shape[1] == 0:
        return np.full(traj.shape[0], d_r)
    if kernels.AVAILABLE:
        edge_min = kernels.min_edge(
            np.ascontiguousarray(traj, dtype=float),
            np.ascontiguousarray(tracks, dtype=float),
            np.ascontiguousarray(radii, dtype=float),
        )
    else:
        edge_min = _min_edge_numpy(traj, tracks, radii)
    return np.minimum(edge_min - own_radius, d_r)


def _min_edge_numpy(traj: np.ndarray, tracks: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Least centre distance minus radius along each rollout: the reference for
    `fleet.core.kernels.min_edge`. (K, S+1, 9), (S+1, M, 2), (M,) -> (K,) m."""
    dx = traj[:, :, None, X] - tracks[None, :, :, 0]
    dy = traj[:, :, None, Y] - tracks[None, :, :, 1]
    edge = np.sqrt(dx * dx + dy * dy) - radii[None, None, :]
    return edge.min(axis=(1, 2))


def tracking(traj: np.ndarray, reference: np.ndarray, scale: float) -> np.ndarray:
    """f5 = scale / (scale + mean distance from each rollout to the reference track), in (0, 1].

    traj: (K, S+1, 9); reference: (S+1, 2) where the vessel should be at the rollout's
    times (a follower's slot, moving with the leader's predicted track) -> (K,). Judged
    along the whole rollout, not at its end, so that a loop that ends near the target
    scores as badly as it tracks (docs/paper-notes.md, "Slot tracking").
    """
    gap = np.hypot(traj[:, 1:, X] - reference[None, 1:, 0], traj[:, 1:, Y] - reference[None, 1:, 1])
    return scale / (scale + gap.mean(axis=1))


def _ccw(angle: np.ndarray) -> np.ndarray:
    """angle wrapped to [0, 2 pi), with a hair's tolerance: a turn of -1e-12 is 0, not 2 pi."""
    return np.maximum(np.remainder(angle + 1e-9, 2.0 * np.pi) - 1e-9, 0.0)


def point_path(pose: np.ndarray, point: np.ndarray, radius: np.ndarray | float, reach: float = 0.0) -> np.ndarray:
    """The length of the shortest turn-then-straight path from each pose into the disc of
    `reach` m round a point, m (a Dubins path to a point, the arrival heading free).

    pose: (K, 3) x, y, heading rad; point: (2,) m; radius: m, (K,) or one, the turn each
    pose can make -> (K,) m. For either side: turn on that side's circle until the point is
    ahead, then straight; or, when that circle passes within `reach` of the point, along it
    until inside. A point deep inside one side's circle is reached by turning the other way
    first, then back (a turn-turn path, taken whenever it is shorter).
    """
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(pose),))
    dx, dy = point[0] - pose[:, 0], point[1] - pose[:, 1]
    cos_p, sin_p = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    ahead, left = dx * cos_p + dy * sin_p, -dx * sin_p + dy * cos_p
    rad = np.maximum(radius, 1e-6)
    best = np.full(len(pose), np.inf)
    for side in (1.0, -1.0):  # to port, then mirrored, to starboard
        lat = side * left
        # on this side's circle, centre (0, R), from the start at -pi/2, anticlockwise
        wy = lat - rad
        dc = np.hypot(ahead, wy)
        gamma = np.arctan2(wy, ahead)
        out = dc >= rad
        straight = np.sqrt(np.maximum(dc * dc - rad * rad, 0.0))
        tangent = rad * _ccw(gamma - np.arctan2(straight, rad) + np.pi / 2.0) + np.maximum(straight - reach, 0.0)
        k = np.clip((rad * rad + dc * dc - reach * reach) / np.maximum(2.0 * rad * dc, 1e-9), -1.0, 1.0)
        graze = rad * _ccw(gamma - np.arccos(k) + np.pi / 2.0)  # along the circle into the disc
        near = ~out & (dc >= rad - reach)
        best = np.minimum(best, np.where(out, tangent, np.where(near, graze, np.inf)))
        # the other way first (circle (0, -R), clockwise from pi/2), then this side's turn on
        # a circle 2R from it that passes within `reach` of the point
        vx, vy = ahead, lat + rad
        dw = np.hypot(vx, vy)
        beta = np.arctan2(vy, vx)
        inner = rad - reach
        kk = (4.0 * rad * rad + dw * dw - inner * inner) / np.maximum(4.0 * rad * dw, 1e-9)
        ok = ~out & ~near & (np.abs(kk) <= 1.0)
        spread = np.arccos(np.clip(kk, -1.0, 1.0))
        for phi in (beta + spread, beta - spread):
            first = _ccw(np.pi / 2.0 - phi)
            cx, cy = 2.0 * rad * np.cos(phi), -rad + 2.0 * rad * np.sin(phi)
            then = _ccw(np.arctan2(lat - cy, ahead - cx) - (phi + np.pi))
            best = np.where(ok, np.minimum(best, rad * (first + then)), best)
    return np.where(np.hypot(dx, dy) <= reach, 0.0, best)


def approach(traj: np.ndarray, point: np.ndarray, reach: float, circles: tuple[Sequence[float], Sequence[float]], scale: float) -> np.ndarray:
    """f5 for an end slot: scale / (scale + the path still to go), in (0, 1].

    traj: (K, S+1, 9); point: (2,) m, the end slot; reach: m, a rollout that comes this near
    has arrived (0 to go); circles: the hull's turning circle at full rudder by speed
    (`model.turning_circles`), read at each rollout's end speed -> (K,). Otherwise the path
    to go is `point_path` into the disc of `reach` m from the rollout's end. The mean
    distance of `tracking` misleads at a point: one inside the turning circle is circled
    nearer than it is reached, and a follower orbited its end slot 50-115 m off
    (docs/paper-notes.md, "Reaching the end slot").
    """
    gap = np.hypot(traj[:, :, X] - point[0], traj[:, :, Y] - point[1])
    end = traj[:, -1]
    course = end_course(end)
    radius = np.interp(np.hypot(end[:, U], end[:, V]), circles[0], circles[1])
    togo = point_path(np.stack([end[:, X], end[:, Y], course], axis=1), point, radius, reach)
    togo = np.where((gap <= reach).any(axis=1), 0.0, togo)
    return scale / (scale + togo)


def heading_window(
    traj: np.ndarray,
    reference: np.ndarray,
    keep: np.ndarray,
    safety: np.ndarray,
    width: float,
    slack: float = 0.0,
    clear: float = np.inf,
) -> np.ndarray:
    """The kept candidates whose rollout ends heading within `width` rad of the slot's course,
    the heading followed round the whole rollout, when that costs no safety; else `keep`
    unchanged (not in the paper).

    traj: (K, S+1, 9); reference: (S+1, 2) the slot's predicted track (f5); keep: (K,) bool
    after eq. 9; safety: (K,) f2. A follower whose slot is astern or across its bow (the
    leader slowed or turned towards it, the formation is changing sides) otherwise finds its
    best candidate in turning round for the slot: f1 and f5 reward pointing at it and being
    near it at the horizon's end, and a held turn through a full circle can end nearer than
    slowing does. The heading at the end is the present one against the slot's course plus
    every turn of the rollout (unwrapped), so a candidate that goes round through the back
    ends far outside, however it ends pointing. When no kept candidate can end inside (the
    follower is turned away already), the window widens to the least such offset plus
    `slack` rad: the follower turns back the short way. Inside it slows (the slower levels)
    or crosses over in an S. The window gives way, whole, when its best f2 is below the best
    kept candidate's and below `clear` m: a loop that a hazard forces is still there, but an
    obstacle 150 m off, which leaves every candidate a slightly different f2, does not open
    the window to a circle. A slot that moves less than 0.5 m in the last step (an end slot,
    a stopped leader) has no course, and no window.
    """
    steps = np.diff(reference, axis=0)
    moving = np.hypot(steps[:, 0], steps[:, 1]) >= 0.5
    if not moving[-1] or not keep.any():
        return keep
    courses = np.arctan2(steps[moving, 1], steps[moving, 0])  # the slot's course, step by step
    slot_turn = float(signed(np.diff(courses)).sum())  # its turn over the rollout, unwrapped
    turned = signed(np.diff(traj[:, :, PSI], axis=1))  # (K, S) each step's turn
    off = np.abs(float(signed(traj[0, 0, PSI] - courses[0])) + turned.sum(axis=1) - slot_turn)
    inside = keep & (off <= max(width, float(off[keep].min()) + slack))
    return give_way(inside, keep, safety, clear)


def give_way(inside: np.ndarray, keep: np.ndarray, safety: np.ndarray, clear: float) -> np.ndarray:
    """A window's candidates `inside` (K,) bool, or all of `keep` when the best f2 (K,) inside
    is below the best kept and below `clear` m: a window never costs safety near a hazard."""
    if safety[inside].max() < min(safety[keep].max(), clear) - 1e-9:
        return keep
    return inside


def slot_speeds(traj: np.ndarray, offsets: np.ndarray, step: float) -> np.ndarray:
    """How fast each follower's slot moves along each leader rollout, m/s: (K, S, F).

    traj: (K, S+1, 9) the leader's rollouts; offsets: (F, 2) each slot's place against the
    leader now (world axes, m), carried round with the leader's course through the water
    (the slots of `fleet.core.formation`, eq. 12-13, are rigid in the leader's frame);
    step: s between rollout points.
    """
    course = end_course(traj)  # (K, S+1)
    turn = course - course[:, :1]
    cos_t, sin_t = np.cos(turn), np.sin(turn)
    # a step of the slot: the leader's step plus the offset's turn, (K, S) terms times (F,) offsets
    dx, dy = np.diff(traj[:, :, X], axis=1), np.diff(traj[:, :, Y], axis=1)
    dc, ds = np.diff(cos_t, axis=1), np.diff(sin_t, axis=1)
    sx = dx[:, :, None] + dc[:, :, None] * offsets[:, 0] - ds[:, :, None] * offsets[:, 1]
    sy = dy[:, :, None] + ds[:, :, None] * offsets[:, 0] + dc[:, :, None] * offsets[:, 1]
    return np.sqrt(sx * sx + sy * sy) / step


def hull(points: np.ndarray) -> np.ndarray:
    """Indices of the corners of the convex hull of points (N, 2) (all of them for N <= 2;
    points on an edge are not corners): Andrew's monotone chain."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    if len(points) <= 2:
        return order
    chains = []
    for seq in (order, order[::-1]):
        chain: list[int] = []
        for i in seq:
            while len(chain) >= 2:
                (ax, ay), (bx, by) = points[chain[-2]] - points[i], points[chain[-1]] - points[i]
                if ax * by - ay * bx > 1e-9:  # a left turn: the corner stays
                    break
                chain.pop()
            chain.append(int(i))
        chains.append(chain[:-1])
    return np.unique(np.array(chains[0] + chains[1], dtype=int))


def formation_window(
    traj: np.ndarray,
    offsets: np.ndarray,
    top: np.ndarray,
    keep: np.ndarray,
    safety: np.ndarray,
    step: float,
    slack: float = 0.0,
    clear: float = np.inf,
) -> np.ndarray:
    """The kept leader candidates along which no follower's slot moves faster than that
    follower can sail, when that costs no safety; else `keep` unchanged (not in the paper).

    traj: (K, S+1, 9); offsets: (F, 2) (`slot_speeds`); top: (F,) m/s each follower may be
    asked for; keep: (K,) bool after eq. 9; safety: (K,) f2. The slots turn rigidly with
    the leader, so a slot r m off moves at the leader's speed plus r times its turn rate:
    fleet-10's rear slot, 350 m back, needed 16 m/s of a follower that makes 11 when the
    leader turned 1.6 deg/s at 8 m/s for its route. A leader that turns more gently, or slows
    to turn, keeps the rear in its slots. The window takes the candidates within `slack` m/s
    of the least excess over `top` (of none, when some fit); it gives way, whole, when its best f2 is below the
    best kept candidate's and below `clear` m, so that a hazard still turns the leader hard.
    """
    if len(offsets) == 0 or not keep.any():
        return keep
    # a slot's speed is convex in its offset (the norm of an affine map): among slots asked
    # the same speed, only the corners of their convex hull can ask the most
    corners = np.concatenate([np.flatnonzero(top == v)[hull(offsets[top == v])] for v in np.unique(top)])
    excess = np.maximum(slot_speeds(traj, offsets[corners], step) - top[None, None, corners], 0.0).max(axis=(1, 2))  # (K,)
    inside = keep & (excess <= float(excess[keep].min()) + slack)
    return give_way(inside, keep, safety, clear)


def stability(cmds: np.ndarray, max_delta: float) -> np.ndarray:
    """f3 = delta_m - |delta| (eq. 8): (K, 2) -> (K,) rad."""
    return max_delta - np.abs(cmds[:, 0])


def rapidity(traj: np.ndarray) -> np.ndarray:
    """f4 = V at the end of each rollout (eq. 8): (K, S+1, 9) -> (K,) m/s."""
    return np.hypot(traj[:, -1, U], traj[:, -1, V])


def admissible(traj: np.ndarray, do: np.ndarray, p: VesselModel) -> np.ndarray:
    """Candidates whose stop distance from the predicted speed fits in do (eq. 9): (K,) bool."""
    return stop_distance(rapidity(traj), p) <= do


def normalise(term: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """A term divided by its sum over the kept candidates (eq. 10); zero where the sum is zero.

    Negative values (do inside an obstacle) are shifted to start at zero first, so that the
    sum stays a positive scale and the ordering is kept.
    """
    shifted = term - min(0.0, float(term[keep].min())) if keep.any() else term
    total = float(shifted[keep].sum()) if keep.any() else 0.0
    if total <= 0.0:
        return np.zeros_like(term)
    return shifted / total


def score(terms: Sequence[np.ndarray], weights: Sequence[float], keep: np.ndarray) -> np.ndarray:
    """J = sum_i w_i f_i / sum f_i over the kept candidates (eq. 10-11): T terms of (K,) -> (K,).

    The terms are added in the order given (`vessel_agent.terms.combine` pairs them with
    their weights by name). Pruned candidates score -inf.
    """
    j = np.zeros(len(keep))
    for w, term in zip(weights, terms, strict=True):
        j += w * normalise(term, keep)
    return np.where(keep, j, -np.inf)


def choose(j: np.ndarray, keep: np.ndarray, do: np.ndarray, speed: np.ndarray) -> tuple[int, bool]:
    """Index of the best candidate by J (K,) and whether the fallback chose it.

    When eq. 9 prunes every candidate the CAS still acts: the safest candidate (largest
    do, then lowest predicted speed) wins. do, speed: (K,) m, m/s.
    """
    if keep.any():
        return int(np.argmax(j)), False
    best = np.flatnonzero(do >= do.max() - 1e-9)
    return int(best[np.argmin(speed[best])]), True


def waypoint(position: np.ndarray, target: np.ndarray, circles: np.ndarray, inflate: float, course: float, reach: float) -> np.ndarray:
    """The point to steer for: the target, or a tangent past the first circle that blocks it.

    f1 measures the angle to the target as the crow flies, and f2 only the clearance along
    each 15 s rollout: with a circle squarely on the line to the target, f1 keeps the
    vessel pointed at it and f2 rewards braking, so the vessel slows into a dead end
    instead of turning early (seen on dense fields). Here the navigation angle of f1 points
    past such a circle instead: when the straight line to the target meets a circle
    (grown by `inflate`) within `reach`, aim for the tangent point on the side nearer the
    present course; repeat from there for the next blocking circle, a few times.
    position, target: (2,); circles: (M, 3) static circles -> (2,).
    """
    goal = np.asarray(target, dtype=float)
    if len(circles) == 0:
        return goal
    aim = goal
    for _ in range(4):
        seg = aim - position
        length = float(np.hypot(*seg))
        if length < 1e-6:
            return aim
        u = seg / length
        rel = circles[:, :2] - position
        along = rel @ u
        across = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
        radius = circles[:, 2] + inflate
        dist = np.hypot(rel[:, 0], rel[:, 1])
        blocking = (across < radius) & (along > 0.0) & (along - radius < min(length, reach)) & (dist > radius)
        if not blocking.any():
            return aim
        m = int(np.flatnonzero(blocking)[np.argmin(along[blocking])])
        grown = radius[m] * 1.05
        d = float(dist[m])
        bearing = float(np.arctan2(rel[m, 1], rel[m, 0]))
        half = float(np.arcsin(min(1.0, grown / d)))
        reach_t = float(np.sqrt(max(d * d - grown * grown, 0.0)))
        sides = [bearing + half, bearing - half]
        pick = min(sides, key=lambda a: float(angle_between(a, course)))
        aim = position + reach_t * np.array([np.cos(pick), np.sin(pick)])
    return aim

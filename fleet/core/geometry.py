"""Distances between vessels, circles and predicted tracks; collisions.

A vessel's hull is taken as a circle of radius length/2 around its centre. An obstacle is a
circle; a moving one is a circle whose centre moves. Distances to an obstacle are to its
edge (centre distance minus radius).
"""

from __future__ import annotations

import numpy as np


def clearance(points: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest circle's edge, m.

    points: (P, 2); circles: (M, 3) of x, y, radius -> (P,); +inf when M = 0.
    """
    points = np.atleast_2d(points)
    if len(circles) == 0:
        return np.full(points.shape[0], np.inf)
    d = np.hypot(points[:, None, 0] - circles[None, :, 0], points[:, None, 1] - circles[None, :, 1])
    return (d - circles[None, :, 2]).min(axis=1)


def move(obstacles: np.ndarray, dt: float | np.ndarray) -> np.ndarray:
    """Obstacle circles after dt seconds of constant velocity.

    obstacles: (M, 5) of x, y, radius, vx, vy; dt: scalar -> (M, 3), or (S,) -> (S, M, 3).
    """
    dt_arr = np.asarray(dt, dtype=float)
    if dt_arr.ndim == 0:
        out = obstacles[:, :3].copy()
        out[:, 0] += obstacles[:, 3] * dt_arr
        out[:, 1] += obstacles[:, 4] * dt_arr
        return out
    out = np.broadcast_to(obstacles[None, :, :3], (len(dt_arr), len(obstacles), 3)).copy()
    out[:, :, 0] += obstacles[None, :, 3] * dt_arr[:, None]
    out[:, :, 1] += obstacles[None, :, 4] * dt_arr[:, None]
    return out


def resample_track(times: np.ndarray, track: np.ndarray, at: np.ndarray) -> np.ndarray:
    """A predicted track (positions at `times`) at other times, linear inside, constant
    velocity from its last segment beyond its end, held before its start.

    times: (J,); track: (J, 2); at: (S,) -> (S, 2).
    """
    if len(times) == 1:
        return np.repeat(track[:1], len(at), axis=0)
    x = np.interp(at, times, track[:, 0])
    y = np.interp(at, times, track[:, 1])
    beyond = at > times[-1]
    if beyond.any():
        vel = (track[-1] - track[-2]) / (times[-1] - times[-2])
        dt = at[beyond] - times[-1]
        x[beyond] = track[-1, 0] + vel[0] * dt
        y[beyond] = track[-1, 1] + vel[1] * dt
    return np.stack([x, y], axis=1)

"""Compiled versions of the hot loops of a CAS decision: the rollout, the safety distances
and (with the COLREGs term on) each candidate's closest approach to each target ship. This
is the only module that imports numba.

The numpy code (`fleet.core.model._rollout_numpy`, `vessel_agent.cost._min_edge_numpy`,
`vessel_agent.colregs._closest_numpy`) stays the reference: these kernels repeat its arithmetic operation for operation (no fastmath, so
no fused multiply-adds or reordering) and agree with it bit for bit on this machine; the
property tests hold them to 1e-9. Measured on one core, 99 candidates, 15 s at 0.5 s steps:
the rollout takes 0.16 ms against 1.4 ms in numpy, the distances 0.04 ms against 0.35 ms.

`AVAILABLE` is False when numba is missing or the environment sets ``FLEET_NO_NUMBA=1``
(`REASON` says which); the callers then run numpy, and the kernels here are plain Python
functions, correct but slow. The callers read `AVAILABLE` on every call, so a test may flip it.

The kernels compile on their first call and cache the machine code in ``__pycache__``
(cache=True; ``NUMBA_CACHE_DIR`` moves it). A process with a warm cache pays about 0.15 s
for numba's import and 0.15 s for the first call; with a cold cache (a fresh checkout, or
after this file changes) the first call compiles for 2-3.5 s.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

AVAILABLE = False
REASON = ""

if os.environ.get("FLEET_NO_NUMBA", "") == "1":
    REASON = "FLEET_NO_NUMBA=1"
else:
    try:
        import numba
    except ImportError as exc:  # numba is declared, but the numpy path must still run
        REASON = f"numba not importable: {exc}"
    else:
        AVAILABLE = True


def _jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    if AVAILABLE:
        return numba.njit(cache=True)(fn)
    return fn


def cache_is_warm(kernels: tuple[str, ...] = ("rollout", "min_edge")) -> bool:
    """Whether numba's cache holds every named kernel, written since this file last changed
    (True without numba: nothing compiles). Unknown, and so False, when ``NUMBA_CACHE_DIR``
    moves the cache.

    Dozens of agents that start together on a cold cache each compile the same kernels
    (2-3.5 s of CPU each): 30 agents on 2 cores took more than the launcher's 60 s start-up
    wait on a fresh checkout, twice. The launcher asks this first and compiles once itself.
    """
    if not AVAILABLE:
        return True
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    here = Path(__file__)
    changed, tag = here.stat().st_mtime, f"py{sys.version_info.major}{sys.version_info.minor}"
    cached = here.parent / "__pycache__"
    for name in kernels:
        index = list(cached.glob(f"{here.stem}.{name}-*.{tag}.nbi"))
        if not any(i.stat().st_mtime >= changed for i in index):
            return False
    return True


@_jit
def rollout(
    x0: np.ndarray,
    n_t: np.ndarray,
    dr_t: np.ndarray,
    drd_t: np.ndarray,
    h: float,
    thrust_coef: float,
    diameter4: float,
    k_t: float,
    mass: np.ndarray,
    yaw_sign: float,
    half_length: float,
    coriolis: np.ndarray,
    damping: np.ndarray,
    e_half: np.ndarray,
) -> np.ndarray:
    """`fleet.core.model.rollout` in one compiled pass over time (eq. 1-3).

    x0: (9,); n_t, dr_t, drd_t: (K, 2S+1) thruster speed, gear angle and gear rate at
    every half step (`fleet.core.model.actuators`); h: step, s;
    thrust_coef = (1 - t) rho; diameter4 = D^4; mass: (3,) m11, m22, m33;
    half_length = L / 2; coriolis, damping, e_half: (3,) as in `fleet.core.model`
    -> (K, S+1, 9).

    The arithmetic is numpy's (`fleet.core.model._rollout_numpy`), operation for operation,
    so the two agree bit for bit. Unlike numpy, nothing of size (K, S) is kept besides
    the result: the forces of one step, the Lawson RK4 and the pose quadrature of that
    step are done before the next, with the candidates in the inner loops.
    """
    k_count = n_t.shape[0]
    s_count = (n_t.shape[1] - 1) // 2
    out = np.empty((k_count, s_count + 1, 9))
    c0, c1, c2 = coriolis[0], coriolis[1], coriolis[2]
    d0, d1, d2 = damping[0], damping[1], damping[2]
    eh0, eh1, eh2 = e_half[0], e_half[1], e_half[2]
    ef0, ef1, ef2 = eh0 * eh0, eh1 * eh1, eh2 * eh2
    he0, he1, he2 = h * eh0, h * eh1, h * eh2
    te0, te1, te2 = 2.0 * eh0, 2.0 * eh1, 2.0 * eh2
    h2, h6, h8, h24 = h / 2.0, h / 6.0, h / 8.0, h / 24.0
    args = (n_t, dr_t, drd_t, thrust_coef, diameter4, k_t, mass)
    f_start = np.empty((3, k_count))  # thrust terms per unit mass at t, t + h/2, t + h
    f_mid = np.empty((3, k_count))
    f_end = np.empty((3, k_count))
    z = np.empty((3, k_count))  # u, v, r at the step's start and end
    z_next = np.empty((3, k_count))
    k1 = np.empty((3, k_count))  # the RK4 first stage at the step's start and end
    k1_next = np.empty((3, k_count))
    dz = np.empty((3, k_count))  # d(u, v, r)/dt at the step's start and end
    dz_next = np.empty((3, k_count))
    sums = np.zeros((3, k_count))  # running Simpson sums of psi, x, y
    course = np.empty((2, k_count))  # x', y' at the step's start

    _force_row(0, *args, yaw_sign, half_length, f_start, out)
    cos_start, sin_start = math.cos(x0[2]), math.sin(x0[2])
    for k in range(k_count):
        u, v, r = x0[3], x0[4], x0[5]
        z[0, k], z[1, k], z[2, k] = u, v, r
        k1[0, k] = c0 * v * r + f_start[0, k]
        k1[1, k] = c1 * u * r + f_start[1, k]
        k1[2, k] = c2 * u * v + f_start[2, k]
        dz[0, k] = k1[0, k] - d0 * u
        dz[1, k] = k1[1, k] - d1 * v
        dz[2, k] = k1[2, k] - d2 * r
        course[0, k] = u * cos_start - v * sin_start
        course[1, k] = u * sin_start + v * cos_start
        out[k, 0, 0], out[k, 0, 1], out[k, 0, 2] = x0[0], x0[1], x0[2]
        out[k, 0, 3], out[k, 0, 4], out[k, 0, 5] = u, v, r

    for s in range(s_count):
        j = 2 * s
        _force_row(j + 1, *args, yaw_sign, half_length, f_mid, out)
        _force_row(j + 2, *args, yaw_sign, half_length, f_end, out)
        for k in range(k_count):
            u, v, r = z[0, k], z[1, k], z[2, k]
            k1u, k1v, k1r = k1[0, k], k1[1, k], k1[2, k]
            # numpy's order: coriolis * z[(v, u, u)] * z[(r, r, v)] + force.
            au = eh0 * (u + h2 * k1u)
            av = eh1 * (v + h2 * k1v)
            ar = eh2 * (r + h2 * k1r)
            k2u = c0 * av * ar + f_mid[0, k]
            k2v = c1 * au * ar + f_mid[1, k]
            k2r = c2 * au * av + f_mid[2, k]
            ezu = eh0 * u
            ezv = eh1 * v
            ezr = eh2 * r
            bu = ezu + h2 * k2u
            bv = ezv + h2 * k2v
            br = ezr + h2 * k2r
            k3u = c0 * bv * br + f_mid[0, k]
            k3v = c1 * bu * br + f_mid[1, k]
            k3r = c2 * bu * bv + f_mid[2, k]
            cu = eh0 * ezu + he0 * k3u
            cv = eh1 * ezv + he1 * k3v
            cr = eh2 * ezr + he2 * k3r
            k4u = c0 * cv * cr + f_end[0, k]
            k4v = c1 * cu * cr + f_end[1, k]
            k4r = c2 * cu * cv + f_end[2, k]
            un = ef0 * u + h6 * (ef0 * k1u + te0 * (k2u + k3u) + k4u)
            vn = ef1 * v + h6 * (ef1 * k1v + te1 * (k2v + k3v) + k4v)
            rn = ef2 * r + h6 * (ef2 * k1r + te2 * (k2r + k3r) + k4r)
            z_next[0, k], z_next[1, k], z_next[2, k] = un, vn, rn
            k1_next[0, k] = c0 * vn * rn + f_end[0, k]
            k1_next[1, k] = c1 * un * rn + f_end[1, k]
            k1_next[2, k] = c2 * un * vn + f_end[2, k]
            dz_next[0, k] = k1_next[0, k] - d0 * un
            dz_next[1, k] = k1_next[1, k] - d1 * vn
            dz_next[2, k] = k1_next[2, k] - d2 * rn
        # Cubic Hermite midpoints of u, v, r, then Simpson's rule for psi, x, y. The sums
        # start from zero and add the initial pose after, as numpy's cumsum does.
        for k in range(k_count):
            u0, v0, r0 = z[0, k], z[1, k], z[2, k]
            u1, v1, r1 = z_next[0, k], z_next[1, k], z_next[2, k]
            um = 0.5 * (u0 + u1) + h8 * (dz[0, k] - dz_next[0, k])
            vm = 0.5 * (v0 + v1) + h8 * (dz[1, k] - dz_next[1, k])
            rm = 0.5 * (r0 + r1) + h8 * (dz[2, k] - dz_next[2, k])
            psi0 = out[k, s, 2]
            sums[0, k] += h6 * (r0 + 4.0 * rm + r1)
            psi1 = sums[0, k] + x0[2]
            psi_m = psi0 + h24 * (5.0 * r0 + 8.0 * rm - r1)
            cos1, sin1 = math.cos(psi1), math.sin(psi1)
            cos_m, sin_m = math.cos(psi_m), math.sin(psi_m)
            xd1 = u1 * cos1 - v1 * sin1
            yd1 = u1 * sin1 + v1 * cos1
            xd_m = um * cos_m - vm * sin_m
            yd_m = um * sin_m + vm * cos_m
            sums[1, k] += h6 * (course[0, k] + 4.0 * xd_m + xd1)
            sums[2, k] += h6 * (course[1, k] + 4.0 * yd_m + yd1)
            course[0, k], course[1, k] = xd1, yd1
            out[k, s + 1, 0] = sums[1, k] + x0[0]
            out[k, s + 1, 1] = sums[2, k] + x0[1]
            out[k, s + 1, 2] = psi1
            out[k, s + 1, 3], out[k, s + 1, 4], out[k, s + 1, 5] = u1, v1, r1
        z, z_next = z_next, z
        k1, k1_next = k1_next, k1
        dz, dz_next = dz_next, dz
        f_start, f_end = f_end, f_start
    return out


@_jit
def _force_row(
    j: int,
    n_t: np.ndarray,
    dr_t: np.ndarray,
    drd_t: np.ndarray,
    thrust_coef: float,
    diameter4: float,
    k_t: float,
    mass: np.ndarray,
    yaw_sign: float,
    half_length: float,
    force: np.ndarray,
    out: np.ndarray,
) -> None:
    """The thrust terms per unit mass at half step j, into force (3, K); at a step
    boundary (j even) the actuator columns of `out` as well."""
    boundary = j % 2 == 0
    s = j // 2
    last_angle = np.nan
    cos_dr = 0.0
    sin_dr = 0.0
    for k in range(n_t.shape[0]):
        n = n_t[k, j]
        angle = dr_t[k, j]
        # Candidates are grouped by steering command, and share its angle: reuse the trig.
        if angle != last_angle:
            cos_dr = math.cos(angle)
            sin_dr = math.sin(angle)
            last_angle = angle
        n_rps = n / 60.0
        thrust = thrust_coef * n_rps * abs(n_rps) * diameter4 * k_t  # astern: n < 0
        force[0, k] = thrust * cos_dr / mass[0]
        side = thrust * sin_dr
        force[1, k] = side / mass[1]
        force[2, k] = yaw_sign * side * half_length / mass[2]
        if boundary:
            out[k, s, 6] = angle
            out[k, s, 7] = drd_t[k, j]
            out[k, s, 8] = n


@_jit
def min_edge(traj: np.ndarray, tracks: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Least centre distance minus obstacle radius along each rollout, m.

    traj: (K, S+1, 9) with x, y in columns 0, 1; tracks: (S+1, M, 2); radii: (M,) m
    -> (K,); +inf when M = 0. A NaN among a candidate's distances gives NaN, as numpy's
    min does; otherwise the result equals `vessel_agent.cost._min_edge_numpy` bit for bit:
    sqrt and the subtraction of a radius are monotone in floating point, so
    min_s (sqrt(d2) - r) == sqrt(min_s d2) - r exactly, and the square root is taken once
    per (candidate, obstacle) instead of once per time step.
    """
    k_count, s_total = traj.shape[0], traj.shape[1]
    m_count = tracks.shape[1]
    # Positions as (S+1, K), so that the candidate loop is innermost and contiguous.
    xs = np.empty((s_total, k_count))
    ys = np.empty((s_total, k_count))
    for k in range(k_count):
        for s in range(s_total):
            xs[s, k] = traj[k, s, 0]
            ys[s, k] = traj[k, s, 1]
    closest = np.full((m_count, k_count), np.inf)  # least squared centre distance
    nan = np.zeros(k_count, dtype=np.bool_)
    for s in range(s_total):
        for m in range(m_count):
            ox = tracks[s, m, 0]
            oy = tracks[s, m, 1]
            row = closest[m]
            for k in range(k_count):
                dx = xs[s, k] - ox
                dy = ys[s, k] - oy
                d2 = dx * dx + dy * dy
                row[k] = d2 if d2 < row[k] else row[k]
                nan[k] |= d2 != d2
    out = np.full(k_count, np.inf)
    for m in range(m_count):
        for k in range(k_count):
            edge = math.sqrt(closest[m, k]) - radii[m]
            out[k] = edge if edge < out[k] else out[k]
            nan[k] |= edge != edge
    for k in range(k_count):
        if nan[k]:
            out[k] = np.nan
    return out


@_jit
def closest_passage(
    xs: np.ndarray, ys: np.ndarray, psi: np.ndarray, times: np.ndarray, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each candidate's closest approach to each target along its rollout: the COLREGs term's
    scan (`vessel_agent.colregs._closest_numpy` is the reference, bit for bit).

    xs, ys, psi: (K, S+1) the rollouts' x, y (m) and heading (rad); times: (S+1,) s;
    targets: (M, 5) x, y, radius, vx, vy at constant velocity -> target minus own position
    at the closest approach (M, K, 2) m, own's heading there (M, K) rad, and the centre
    distance (M, K) m. The first of equal distances wins, as numpy's argmin.
    """
    k_count, s_total = xs.shape
    m_count = targets.shape[0]
    at = np.empty((m_count, k_count, 2))
    heading = np.empty((m_count, k_count))
    closest = np.empty((m_count, k_count))
    for m in range(m_count):
        x0, y0, vx, vy = targets[m, 0], targets[m, 1], targets[m, 3], targets[m, 4]
        for k in range(k_count):
            best = np.inf
            index = 0
            bx = 0.0
            by = 0.0
            for s in range(s_total):
                dx = (x0 + times[s] * vx) - xs[k, s]
                dy = (y0 + times[s] * vy) - ys[k, s]
                d2 = dx * dx + dy * dy
                if d2 < best:
                    best, index, bx, by = d2, s, dx, dy
            at[m, k, 0] = bx
            at[m, k, 1] = by
            heading[m, k] = psi[k, index]
            closest[m, k] = math.sqrt(best)
    return at, heading, closest

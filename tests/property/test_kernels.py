"""The compiled kernels against the numpy reference, and the batch properties of a decision.

numba is a declared dependency: when it is missing (or FLEET_NO_NUMBA=1 is set) the tests
that compare the two paths fail with the reason instead of skipping.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fleet.core import kernels, model
from fleet.core.params import VesselModel
from vessel_agent import cost

P = VesselModel()


def require_numba() -> None:
    assert kernels.AVAILABLE, f"the numba path is off ({kernels.REASON}); numba is a declared dependency"


@contextmanager
def backend(compiled: bool) -> Iterator[None]:
    """Make the callers take the kernels or the numpy reference (hypothesis forbids the
    function-scoped monkeypatch fixture)."""
    saved = kernels.AVAILABLE
    kernels.AVAILABLE = compiled
    try:
        yield
    finally:
        kernels.AVAILABLE = saved


finite = {"allow_nan": False, "allow_infinity": False}


@st.composite
def states(draw: st.DrawFn) -> np.ndarray:
    """A vessel state (9,) anywhere in the envelope the plant can reach, and a bit beyond."""
    x0 = np.empty(9)
    x0[model.X] = draw(st.floats(-5000.0, 5000.0, **finite))
    x0[model.Y] = draw(st.floats(-5000.0, 5000.0, **finite))
    x0[model.PSI] = draw(st.floats(-10.0, 10.0, **finite))
    x0[model.U] = draw(st.floats(-2.0, 13.0, **finite))
    x0[model.V] = draw(st.floats(-3.0, 3.0, **finite))
    x0[model.R] = draw(st.floats(-0.6, 0.6, **finite))
    x0[model.DR] = draw(st.floats(-P.max_delta, P.max_delta, **finite))
    x0[model.DRD] = draw(st.floats(-1.0, 1.0, **finite))
    x0[model.N] = draw(st.floats(0.0, P.max_rpm, **finite))
    return x0


def commands(max_k: int = 12) -> st.SearchStrategy[np.ndarray]:
    """(K, 2) of (delta rad, n r/min), with repeated steering commands as in the real grid."""
    deltas = st.sampled_from([-P.max_delta, -0.1, 0.0, 0.05, P.max_delta]) | st.floats(-P.max_delta, P.max_delta, **finite)
    pair = st.tuples(deltas, st.floats(0.0, P.max_rpm, **finite))
    return st.lists(pair, min_size=1, max_size=max_k).map(lambda rows: np.array(rows, dtype=float))


models = st.builds(
    lambda yaw_sign, zeta: dataclasses.replace(P, yaw_sign=yaw_sign, steering_zeta=zeta),
    st.sampled_from([1.0, -1.0]),
    st.sampled_from([0.8, 1.0, 1.5]),
)
timing = st.tuples(st.sampled_from([1.0, 2.5, 15.0, 20.0]), st.sampled_from([0.05, 0.1, 0.2, 0.25, 0.5, 1.0]))


# deadline=None: the first example compiles the kernels (about 2 s with a cold cache).
@settings(deadline=None, max_examples=150)
@given(states(), commands(), models, timing)
def test_numba_rollout_equals_numpy(x0: np.ndarray, cmds: np.ndarray, p: VesselModel, when: tuple[float, float]) -> None:
    require_numba()
    duration, step = when
    fast = model.rollout(x0, cmds, p, duration, step)
    with backend(compiled=False):
        reference = model.rollout(x0, cmds, p, duration, step)
    assert fast.shape == reference.shape == (len(cmds), max(1, round(duration / step)) + 1, 9)
    np.testing.assert_allclose(fast, reference, rtol=0.0, atol=1e-9)


@st.composite
def scenes(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random rollout positions (K, S+1, 9), obstacle tracks (S+1, M, 2) and radii (M,)."""
    k_count = draw(st.integers(1, 20))
    s_total = draw(st.integers(1, 40))
    m_count = draw(st.integers(0, 12))
    coord = st.floats(-1000.0, 1000.0, **finite)
    traj = draw(arrays(float, (k_count, s_total, 9), elements=coord))
    tracks = draw(arrays(float, (s_total, m_count, 2), elements=coord))
    radii = draw(arrays(float, (m_count,), elements=st.floats(0.0, 100.0, **finite)))
    return traj, tracks, radii


@settings(deadline=None, max_examples=150)
@given(scenes(), st.floats(1.0, 500.0), st.floats(0.0, 10.0))
def test_numba_safety_equals_numpy(scene: tuple[np.ndarray, np.ndarray, np.ndarray], d_r: float, own: float) -> None:
    require_numba()
    traj, tracks, radii = scene
    fast = cost.safety(traj, tracks, radii, d_r, own)
    with backend(compiled=False):
        reference = cost.safety(traj, tracks, radii, d_r, own)
    np.testing.assert_allclose(fast, reference, rtol=0.0, atol=1e-9)


def test_numba_safety_propagates_nan_like_numpy() -> None:
    require_numba()
    traj = np.zeros((3, 4, 9))
    traj[1, 2, model.X] = np.nan  # a rollout that blew up
    tracks = np.full((4, 2, 2), 50.0)
    tracks[:, 1] = np.inf  # an obstacle far away: inf distance, not NaN
    radii = np.array([5.0, 1.0])
    fast = kernels.min_edge(traj, tracks, radii)
    reference = cost._min_edge_numpy(traj, tracks, radii)
    # sqrt(50^2 + 50^2) - 5 = 65.71 m for the two candidates still at the origin.
    np.testing.assert_array_equal(fast, reference)
    assert np.isnan(fast[1]) and np.allclose(fast[[0, 2]], np.hypot(50.0, 50.0) - 5.0)


@pytest.mark.parametrize("compiled", [True, False], ids=["numba", "numpy"])
@settings(deadline=None, max_examples=60)
@given(x0=states(), cmds=commands(8), step=st.sampled_from([0.2, 0.5]))
def test_batched_rollout_equals_single_candidates(compiled: bool, x0: np.ndarray, cmds: np.ndarray, step: float) -> None:
    if compiled:
        require_numba()
    with backend(compiled):
        batch = model.rollout(x0, cmds, P, 15.0, step)
        singles = np.stack([model.rollout(x0, cmd, P, 15.0, step)[0] for cmd in cmds])
    np.testing.assert_allclose(batch, singles, rtol=0.0, atol=1e-12)


@settings(deadline=None, max_examples=60)
@given(states(), commands(16), st.randoms(use_true_random=False), st.integers(0, 6))
def test_permuting_candidates_permutes_scores(x0: np.ndarray, cmds: np.ndarray, rand: random.Random, m_count: int) -> None:
    perm = np.array(rand.sample(range(len(cmds)), len(cmds)))
    rng = np.random.default_rng(rand.getrandbits(32))
    traj = model.rollout(x0, cmds, P, 15.0, 0.5)
    times = np.linspace(0.0, 15.0, traj.shape[1])
    obstacles = np.c_[x0[:2] + rng.uniform(-150.0, 150.0, (m_count, 2)), rng.uniform(5.0, 30.0, (m_count, 3))]
    obstacles[:, 3:] -= 17.5  # velocities of -12.5 .. 12.5 m/s
    tracks = obstacles[None, :, :2] + times[:, None, None] * obstacles[None, :, 3:]
    radii = obstacles[:, 2]
    weights = np.array([1.0, 2.0, 0.3, 2.0])
    target = x0[:2] + np.array([800.0, 300.0])

    def scores(c: np.ndarray, t: np.ndarray) -> np.ndarray:
        terms = np.stack(
            [
                cost.attainability(t, target),
                cost.safety(t, tracks, radii, 200.0, P.length / 2.0),
                cost.stability(c, P.max_delta),
                cost.rapidity(t),
            ]
        )
        return cost.score(terms, weights, cost.admissible(t, terms[1], P))

    direct = scores(cmds, traj)
    permuted = scores(cmds[perm], model.rollout(x0, cmds[perm], P, 15.0, 0.5))
    # Eq. 10's sums add the kept candidates in another order: equal to rounding.
    np.testing.assert_allclose(permuted, direct[perm], rtol=1e-12, atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 12),
    st.integers(1, 4),
    st.integers(2, 31),
    st.integers(0, 2**32 - 1),
)
def test_numba_closest_passage_equals_numpy(k_count: int, m_count: int, s_total: int, seed: int) -> None:
    """The COLREGs term's scan: the kernel and `vessel_agent.colregs._closest_numpy` bit for bit."""
    from vessel_agent import colregs

    require_numba()
    rng = np.random.default_rng(seed)
    xs = rng.uniform(-500.0, 500.0, (k_count, s_total))
    ys = rng.uniform(-500.0, 500.0, (k_count, s_total))
    psi = rng.uniform(-4.0, 4.0, (k_count, s_total))
    times = np.linspace(0.0, 15.0, s_total)
    targets = np.column_stack([rng.uniform(-600.0, 600.0, (m_count, 2)), np.full(m_count, 20.0), rng.uniform(-10.0, 10.0, (m_count, 2))])
    for got, want in zip(kernels.closest_passage(xs, ys, psi, times, targets), colregs._closest_numpy(xs, ys, psi, times, targets), strict=True):
        assert got.shape == want.shape and got.tobytes() == want.tobytes()

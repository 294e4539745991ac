"""The cost terms of one decision as named units over the whole batch (eq. 8-11).

A term has a name (the key of its weight in `fleet.core.params.Weights`), its own frozen
parameters, and `score(ctx) -> (K,)`: one number per candidate, greater is better. Every
term reads the same `Context`, built once per decision from one rollout of the K
candidates.

The safety term f2 is the least of several clearance sources, each a named unit as well:
`ObstacleClearance` (the paper's do) and `PeerClearance` (internal obstacles, counted only
inside `peer_range`). A source measures its true distance once per decision, into
`Context.clearance`; f2 reads each source its own way and takes the least, and the pruning
of eq. 9 (`Pruning`) takes the least of the true distances. Taking the least, not a
weighted sum, keeps f2 a distance in metres that the stop distance can be held against.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from functools import reduce
from typing import ClassVar, Protocol

import numpy as np

from fleet.core.model import turning_circles
from fleet.core.params import Colregs, Controller, VesselModel, Weights
from vessel_agent import colregs, cost

NAMES = tuple(f.name for f in fields(Weights))  # every term, in the order J adds them up


@dataclass(frozen=True)
class Context:
    """One decision's batch, as every term and clearance source reads it.

    rollouts: (K, S+1, 9) predicted states; commands: (K, 2) delta rad, n r/min;
    times: (S+1,) s from the decision instant; obstacles: (S+1, M, 2) the detected
    obstacles' centres at those times, obstacle_radii: (M,) m; peers: (S+1, P, 2) the
    peers' predicted centres, peer_radii: (P,) m (hull plus `peer_margin`); aim: (2,) m the
    point f1 steers for; own_radius: m; reference: (S+1, 2) m where a follower's slot will
    be at those times, or None (the leader; the paper's formulation); clearance: each source's distance (K,) m by the
    source's name, filled in by `measure`; targets: (T, 5) x, y, radius, vx, vy of the
    detected moving obstacles now (the COLREGs term's target ships; filled in only when
    that term is on) and encounters: the vessel's memory of each (`vessel_agent.colregs`).
    """

    rollouts: np.ndarray
    commands: np.ndarray
    times: np.ndarray
    obstacles: np.ndarray
    obstacle_radii: np.ndarray
    peers: np.ndarray
    peer_radii: np.ndarray
    aim: np.ndarray
    own_radius: float
    reference: np.ndarray | None = None
    clearance: Mapping[str, np.ndarray] = field(default_factory=dict)
    targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    encounters: tuple[colregs.Encounter, ...] | None = None  # the vessel's memory of each target, or None
    drift: np.ndarray | None = None  # (2,) m/s the vessel's drift estimate, in the rollouts already
    traffic: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))  # (S+1, R, 2) other formations' vessels
    traffic_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (R,) m, hull plus `peer_margin`
    end_reach: float = 0.0  # m: > 0, the reference is a follower's end slot, reached this near (`cost.approach`; the goal radius)


class Source(Protocol):
    """A clearance source: its true distance per candidate, and how f2 reads that distance."""

    name: ClassVar[str]

    def measure(self, ctx: Context) -> np.ndarray: ...

    def read(self, gap: np.ndarray) -> np.ndarray: ...


class Term(Protocol):
    """A cost term: a name (its weight's key) and a score per candidate, greater is better."""

    name: ClassVar[str]

    def score(self, ctx: Context) -> np.ndarray: ...


@dataclass(frozen=True)
class ObstacleClearance:
    """do over the detected obstacles: the least edge distance along each rollout, capped
    at d_r (eq. 8). Context -> (K,) m; f2 reads it as it is."""

    name: ClassVar[str] = "obstacles"
    d_r: float

    def measure(self, ctx: Context) -> np.ndarray:
        return cost.safety(ctx.rollouts, ctx.obstacles, ctx.obstacle_radii, self.d_r, ctx.own_radius)

    def read(self, gap: np.ndarray) -> np.ndarray:
        return gap


@dataclass(frozen=True)
class PeerClearance:
    """The same distance to the peers (internal obstacles, sec. IV-C): Context -> (K,) m,
    +inf when there are no peers.

    A formation keeps its peers within d_r all the time: counted at full range they would
    push every follower away from its own formation. So f2 reads a peer only inside
    `peer_range`, scaled by d_r / peer_range so that at that range it reads d_r and f2 stays
    continuous; the pruning of eq. 9 holds the stop distance against the true distance.
    """

    name: ClassVar[str] = "peers"
    d_r: float
    peer_range: float

    def measure(self, ctx: Context) -> np.ndarray:
        if ctx.peers.shape[1] == 0:
            return np.full(ctx.rollouts.shape[0], np.inf)
        return cost.safety(ctx.rollouts, ctx.peers, ctx.peer_radii, self.d_r, ctx.own_radius)

    def read(self, gap: np.ndarray) -> np.ndarray:
        return gap * (self.d_r / self.peer_range)


@dataclass(frozen=True)
class TrafficClearance:
    """The same distance to the vessels of other formations (traffic, `vessel_agent.groups`)
    at their predicted tracks: Context -> (K,) m, +inf with none. They keep no slot with this
    vessel, so f2 reads them at full range, as it reads the moving obstacles, capped at d_r.
    Only in the objective when some traffic is within reach (a scenario of one formation
    never has it: the paper's J, bit for bit)."""

    name: ClassVar[str] = "traffic"
    d_r: float

    def measure(self, ctx: Context) -> np.ndarray:
        if ctx.traffic.ndim != 3 or ctx.traffic.shape[1] == 0:
            return np.full(ctx.rollouts.shape[0], np.inf)
        return cost.safety(ctx.rollouts, ctx.traffic, ctx.traffic_radii, self.d_r, ctx.own_radius)

    def read(self, gap: np.ndarray) -> np.ndarray:
        return gap


def measure(ctx: Context, sources: tuple[Source, ...]) -> Context:
    """The context with every source's distance measured, once: -> `Context.clearance`."""
    return replace(ctx, clearance={s.name: s.measure(ctx) for s in sources})


@dataclass(frozen=True)
class Attainability:
    """f1 = pi - theta at the end of each rollout, theta the angle from the course over
    ground (the drift estimate's included, when there is one) to the bearing of
    `Context.aim` (eq. 8): Context -> (K,) rad."""

    name: ClassVar[str] = "attainability"

    def score(self, ctx: Context) -> np.ndarray:
        return cost.attainability(ctx.rollouts, ctx.aim, ctx.drift)


@dataclass(frozen=True)
class Safety:
    """f2 = do: the least of every source's reading, capped at d_r (eq. 8): Context -> (K,) m."""

    name: ClassVar[str] = "safety"
    d_r: float
    sources: tuple[Source, ...]

    def score(self, ctx: Context) -> np.ndarray:
        do = reduce(np.minimum, [s.read(ctx.clearance[s.name]) for s in self.sources])
        return np.minimum(do, self.d_r)


@dataclass(frozen=True)
class Stability:
    """f3 = delta_m - |delta| (eq. 8): Context -> (K,) rad."""

    name: ClassVar[str] = "stability"
    max_delta: float

    def score(self, ctx: Context) -> np.ndarray:
        return cost.stability(ctx.commands, self.max_delta)


@dataclass(frozen=True)
class Rapidity:
    """f4 = V, the speed over ground at the end of each rollout (eq. 8): Context -> (K,) m/s."""

    name: ClassVar[str] = "rapidity"

    def score(self, ctx: Context) -> np.ndarray:
        return cost.rapidity(ctx.rollouts)


@dataclass(frozen=True)
class Tracking:
    """f5 (not in the paper): how close each rollout stays to the slot's predicted track,
    scale / (scale + mean distance), or at an end slot scale / (scale + the path still to
    go on the hull's `circles`): Context -> (K,), zero without a reference."""

    name: ClassVar[str] = "tracking"
    scale: float
    circles: tuple[tuple[float, ...], tuple[float, ...]]  # the hull's turning circles by speed (`model.turning_circles`)

    def score(self, ctx: Context) -> np.ndarray:
        if ctx.reference is None:
            return np.zeros(ctx.rollouts.shape[0])
        if ctx.end_reach > 0.0:
            return cost.approach(ctx.rollouts, ctx.reference[0], ctx.end_reach, self.circles, self.scale)
        return cost.tracking(ctx.rollouts, ctx.reference, self.scale)


@dataclass(frozen=True)
class ColregsTerm:
    """f6 (not in the paper): 1 - sum of risk * violation of the rules 13-17 over the target
    ships (`vessel_agent.colregs`): Context -> (K,), 1 everywhere with no target at risk."""

    name: ClassVar[str] = "colregs"
    settings: Colregs

    def score(self, ctx: Context) -> np.ndarray:
        return colregs.score(ctx.rollouts, ctx.times, ctx.targets, ctx.own_radius, self.settings, ctx.encounters)


@dataclass(frozen=True)
class Pruning:
    """Eq. 9: a candidate is kept if its stop distance fits in its true clearance, the least
    distance of every source (a peer at its full distance, unscaled): Context -> (K,) bool."""

    name: ClassVar[str] = "pruning"
    model: VesselModel
    sources: tuple[Source, ...]

    def keep(self, ctx: Context) -> np.ndarray:
        clearance = reduce(np.minimum, [ctx.clearance[s.name] for s in self.sources])
        return cost.admissible(ctx.rollouts, clearance, self.model)


@dataclass(frozen=True)
class Objective:
    """Everything one decision is scored with: the sources, the terms, the pruning."""

    sources: tuple[Source, ...]
    terms: tuple[Term, ...]
    pruning: Pruning
    weights: Weights

    @classmethod
    def of(cls, c: Controller, p: VesselModel, traffic: bool = False) -> Objective:
        """The paper's objective with this project's readings, from the controller and the hull;
        `traffic`: other formations' vessels are within reach (`TrafficClearance`)."""
        sources: tuple[Source, ...] = (ObstacleClearance(c.safety_range), PeerClearance(c.safety_range, c.peer_range))
        if traffic:
            sources += (TrafficClearance(c.safety_range),)
        terms: tuple[Term, ...] = (Attainability(), Safety(c.safety_range, sources), Stability(p.max_delta), Rapidity(), Tracking(c.tracking_scale, turning_circles(p)))
        if c.weights.colregs > 0.0:  # off, it is not even evaluated: the paper's J, bit for bit
            terms += (ColregsTerm(c.colregs),)
        return cls(sources, terms, Pruning(p, sources), c.weights)

    @property
    def colregs(self) -> bool:
        """Whether the COLREGs term is on (its context needs the target ships)."""
        return any(t.name == ColregsTerm.name for t in self.terms)


def scores(terms: tuple[Term, ...], ctx: Context) -> dict[str, np.ndarray]:
    """Every term's score by the term's name: -> {name: (K,)}."""
    return {t.name: t.score(ctx) for t in terms}


def combine(scores: Mapping[str, np.ndarray], weights: Weights, keep: np.ndarray) -> np.ndarray:
    """J = sum_i w_i f_i / sum f_i, each term with the weight of its name (eq. 10-11): -> (K,).

    The terms are added in the order of `NAMES` whatever the order of `scores`, so that J is
    the same to the last bit. A term with weight 0 may be left out (the COLREGs term when
    off); every other must be there. Pruned candidates score -inf.
    """
    needed = {n for n in NAMES if getattr(weights, n) != 0.0} | {n for n in NAMES if n != ColregsTerm.name}
    if not set(scores) <= set(NAMES) or not needed <= set(scores):
        raise ValueError(f"scores {sorted(scores)} do not match the weights {sorted(NAMES)}")
    names = [n for n in NAMES if n in scores]
    return cost.score([scores[n] for n in names], [getattr(weights, n) for n in names], keep)

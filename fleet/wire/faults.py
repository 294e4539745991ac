"""The communication fault layer: what happens to each vessel-to-vessel report on its link.

Applied on the receiving side of either bus, in simulation time, decided by random
streams seeded per link from the scenario's seed, so that a lockstep run with faults
repeats exactly and is the same over Zenoh and in memory.

Per link (sender -> receiver) and per report (its tick k):
- partitions: a report sent inside a partition window, from or to a partitioned vessel, is lost;
- Gilbert-Elliott burst loss: a two-state chain (good/bad) stepped once per tick, with
  P(good->bad) = enter, P(bad->good) = leave, and loss `loss_in_burst` while bad;
- independent loss with probability `loss`;
- latency plus Gaussian jitter (clipped at zero): the report becomes visible to the receiver
  once the simulation clock has passed its send time plus that delay.
Each draw for tick k comes from a generator seeded by (seed, link, k), so nothing depends
on the order in which reports arrive.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fleet.core.params import Comms

_COMMS_STREAM = 2  # the random field uses stream 1


@dataclass(frozen=True)
class Fate:
    """What the link did to one report: delivered or not, and when it becomes visible."""

    delivered: bool
    arrival: float
    delay: float


@dataclass
class LinkStats:
    sent: int = 0
    delivered: int = 0
    dropped: int = 0
    latency_sum: float = 0.0

    def as_dict(self) -> dict[str, float]:
        mean = self.latency_sum / self.delivered if self.delivered else 0.0
        return {"sent": self.sent, "delivered": self.delivered, "dropped": self.dropped, "latency_mean": round(mean, 6)}


@dataclass
class FaultLayer:
    """The receiving side of one vessel's links."""

    comms: Comms
    seed: int
    receiver: str
    vessel_ids: tuple[str, ...]
    stats: dict[str, LinkStats] = field(default_factory=dict)
    _burst: dict[str, tuple[int, bool]] = field(default_factory=dict)  # sender -> (last k, bad)

    def _params(self, sender: str) -> tuple[float, float, float]:
        loss, latency, jitter = self.comms.loss, self.comms.latency, self.comms.jitter
        for link in self.comms.links:
            if link.src == sender and link.dst == self.receiver:
                loss = link.loss if link.loss is not None else loss
                latency = link.latency if link.latency is not None else latency
                jitter = link.jitter if link.jitter is not None else jitter
        return loss, latency, jitter

    def _draws(self, sender: str, k: int) -> np.ndarray:
        src = self.vessel_ids.index(sender) if sender in self.vessel_ids else len(self.vessel_ids)
        dst = self.vessel_ids.index(self.receiver)
        return np.random.default_rng([self.seed, _COMMS_STREAM, src, dst, k]).random(5)

    def _bad(self, sender: str, k: int) -> bool:
        """The burst chain's state at tick k, stepped from its last known tick."""
        burst = self.comms.burst
        if burst is None or burst.enter <= 0.0:
            return False
        last, bad = self._burst.get(sender, (-1, False))
        if k < last:  # an old tick: replay the chain from the start
            last, bad = -1, False
        for j in range(last + 1, k + 1):
            u = self._draws(sender, j)[2]
            bad = (u >= burst.leave) if bad else (u < burst.enter)
        self._burst[sender] = (k, bad)
        return bad

    def partitioned(self, sender: str, t: float) -> bool:
        for part in self.comms.partitions:
            if part.start <= t < part.end and (sender in part.vessels or self.receiver in part.vessels):
                return True
        return False

    def fate(self, sender: str, k: int, t: float) -> Fate:
        """Decide one report's fate (sent at tick k, time t), and count it."""
        stats = self.stats.setdefault(sender, LinkStats())
        stats.sent += 1
        loss, latency, jitter = self._params(sender)
        burst = self.comms.burst
        if loss <= 0.0 and jitter <= 0.0 and (burst is None or burst.enter <= 0.0):
            # no random loss, jitter or bursts on this link: no draw can change the fate, so
            # none is made (a generator per report cost more than the rest of receiving it);
            # the same result as the general case below
            if self.partitioned(sender, t):
                stats.dropped += 1
                return Fate(False, float("inf"), float("inf"))
            delay = max(0.0, latency)
            stats.delivered += 1
            stats.latency_sum += delay
            return Fate(True, t + delay, delay)
        u_loss, u_jitter_a, _, u_burst_loss, u_jitter_b = self._draws(sender, k)
        lost = self.partitioned(sender, t) or u_loss < loss
        if not lost and self._bad(sender, k) and self.comms.burst is not None:
            lost = u_burst_loss < self.comms.burst.loss_in_burst
        if lost:
            stats.dropped += 1
            return Fate(False, float("inf"), float("inf"))
        delay = latency
        if jitter > 0.0:
            # Box-Muller from two of the link's uniforms keeps every draw on the (seed, link, k) stream
            normal = np.sqrt(-2.0 * np.log(max(u_jitter_a, 1e-12))) * np.cos(2.0 * np.pi * u_jitter_b)
            delay += jitter * float(normal)
        delay = max(0.0, delay)
        stats.delivered += 1
        stats.latency_sum += delay
        return Fate(True, t + delay, delay)

    def summary(self) -> dict[str, dict[str, float]]:
        """Per-link counters keyed ``sender->receiver``."""
        return {f"{src}->{self.receiver}": s.as_dict() for src, s in sorted(self.stats.items())}

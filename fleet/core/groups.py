"""Several formations in one sea (issue 15): which vessels sail together, and who leads each.

A vessel's `formation` names its formation (`fleet.core.params.DEFAULT_FORMATION` when the
scenario names none, so a scenario of one formation is what it always was). Each formation
has its own leader, its own slots and its own failover (`fleet.core.formation.elect_leader`
over its members only); a follower steers by its own formation's leader alone, and the
vessels of every other formation are traffic to it. Formations never merge: nothing here
ever hands a vessel of one formation to another.

Shared by the vessels (whom to follow, whom to avoid as traffic) and the simulator (which
leader a follower's formation error E is measured against).
"""

from __future__ import annotations

from collections.abc import Iterable

from fleet.core.formation import elect_leader
from fleet.core.params import Vessel

__all__ = ["crew", "elect", "leader_of", "members", "names"]


def names(vessels: Iterable[Vessel]) -> tuple[str, ...]:
    """The formations' names, in the order their first vessel appears in the scenario."""
    return tuple(dict.fromkeys(v.formation for v in vessels))


def members(vessels: Iterable[Vessel], name: str) -> tuple[Vessel, ...]:
    """The vessels of formation `name`, in scenario order."""
    return tuple(v for v in vessels if v.formation == name)


def crew(vessels: tuple[Vessel, ...], vessel_id: str) -> tuple[Vessel, ...]:
    """The vessels of the formation `vessel_id` sails in, itself included, in scenario order."""
    own = next(v for v in vessels if v.id == vessel_id)
    return members(vessels, own.formation)


def leader_of(vessels: Iterable[Vessel], name: str) -> Vessel:
    """The scenario's leader of formation `name` (validation makes it exactly one)."""
    return next(v for v in vessels if v.formation == name and v.role == "leader")


def elect(vessels: tuple[Vessel, ...], alive: Iterable[str]) -> dict[str, str | None]:
    """Who leads each formation given the agents alive: {name: id, or None when none of it is
    alive}. Each formation elects among its own members only (`elect_leader`), so a formation
    whose leader is gone is led by one of its own followers, never by another's leader."""
    live = set(alive)
    return {name: elect_leader(members(vessels, name), live) for name in names(vessels)}

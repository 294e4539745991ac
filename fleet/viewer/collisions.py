"""Collisions inferred at the control ticks from the vessels' states and the obstacle report.

The simulator checks every physics step and reports collisions on the bus; the viewer sees
only the ticks, and infers what the hulls touch there, so a run whose simulator does not
report (or whose report is lost) still shows them. numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def obstacle_contacts(pos: np.ndarray, circles: np.ndarray, length: float) -> np.ndarray:
    """Indices of the obstacles a hull of `length` m at `pos` (2,) touches; circles (M, >=3): x, y, r."""
    if len(circles) == 0:
        return np.zeros(0, dtype=int)
    edge = np.hypot(circles[:, 0] - pos[0], circles[:, 1] - pos[1]) - circles[:, 2]
    return np.nonzero(edge < length / 2.0)[0]


def vessel_contacts(ids: Sequence[str], positions: Sequence[np.ndarray], lengths: Sequence[float]) -> list[tuple[str, str]]:
    """Pairs (a, b), a before b in `ids`, of hulls touching: centres closer than half their lengths summed."""
    out = []
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            limit = (lengths[a] + lengths[b]) / 2.0
            if float(np.hypot(*(positions[a] - positions[b]))) < limit:
                out.append((ids[a], ids[b]))
    return out


class Contacts:
    """The contacts seen so far: each (vessel, other) pair is news once."""

    def __init__(self) -> None:
        self.touching: set[tuple[str, str]] = set()

    def new(self, vessel: str, other: str) -> bool:
        """Whether this contact is seen for the first time (and remember it)."""
        if (vessel, other) in self.touching:
            return False
        self.touching.add((vessel, other))
        return True

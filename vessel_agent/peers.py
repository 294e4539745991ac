"""What a vessel knows of another vessel: its radar contact, and its predicted track from its report.

Best first (docs/paper-notes.md, "Sec. IV-C"): ``fresh`` (a report from the last tick: the
peer's predicted track, shifted by its age), ``stale`` (an older report, no older than the
horizon), ``contact`` (no usable report, but a radar contact: its true position now, at
constant velocity), ``none``. The same for a peer of its own formation and for the traffic
of another (`vessel_agent.groups`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleet.core.params import Controller
from fleet.core.report import Report


@dataclass(frozen=True)
class Contact:
    """A vessel seen by radar: true position now, course over ground and speed."""

    id: str
    x: float
    y: float
    course: float
    speed: float


def peer_view(report: Report | None, contact: Contact | None, now: float, c: Controller, interval: float) -> tuple[str, np.ndarray | None, np.ndarray | None]:
    """How a peer is known, with its predicted track relative to now: mode, times (J,), track (J, 2)."""
    if report is not None:
        age = now - report.t
        if age <= c.horizon:
            times = np.arange(len(report.plan)) * report.plan_step - age
            mode = "fresh" if age <= 1.5 * interval else "stale"
            return mode, times, report.plan
    if contact is not None:
        times = np.array([0.0, c.horizon])
        vel = contact.speed * np.array([np.cos(contact.course), np.sin(contact.course)])
        start = np.array([contact.x, contact.y])
        return "contact", times, np.stack([start, start + vel * c.horizon])
    return "none", None, None


def held(contact: Contact, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """The track of a hull whose agent is gone: where its radar contact is now, for the horizon.

    It replaces the peer's last plan and its constant-velocity contact. Uncommanded, its
    thruster winds down after `command_timeout` and it stops a few tens of metres on, not
    the speed * horizon (135 m at 9 m/s) that constant velocity puts it. Seen at constant velocity, a follower
    astern of a peer just cut off ran up to the slowing hull, stopped 17 m off pointing at
    it, and its lag held the leader back (eq. 19) until the peer returned: goals 0/3 in
    paper Test one after a 120 s loss at t = 80 s (tests/scenario/test_faults.py).
    """
    here = np.array([contact.x, contact.y])
    return np.array([0.0, horizon]), np.stack([here, here])

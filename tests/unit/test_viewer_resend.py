"""The viewer logs a resent state or command once: one point per tick in every series."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.config import scenario as scenario_io
from fleet.viewer.handlers import Handlers
from fleet.viewer.stream import Stream
from fleet.wire import messages

from ..conftest import ROOT

rr = pytest.importorskip("rerun")


def test_a_resent_state_and_command_are_logged_once() -> None:
    sc = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml")
    stream = Stream()
    stream.rec = rr.RecordingStream("fleet-test")  # no sink: buffered, never sent
    handlers = Handlers(stream, sc)
    vid = sc.vessels[1].id
    x = np.zeros(9)
    x[3] = 5.0  # u, m/s
    for k in (0, 1, 1, 2):  # tick 1 heard twice, as a resend under load delivers it
        state = messages.State(sender="world-sim", k=k, t=float(k), vessel=vid, x=x, contact_ids=(), contacts=np.zeros((0, 4)))
        handlers.take(state)
        handlers.take(messages.Command(sender=vid, k=k, t=float(k), delta=0.1, n=1000.0, target=np.zeros(2), T=0.001))
    for series in ("V", "n", "psi", "delta", "T"):
        times, _ = stream.columns[f"series/{series}/{vid}"]
        assert times == [0.0, 1.0, 2.0], series


def test_the_viewer_drops_what_could_not_have_come_from_the_run(tmp_path) -> None:
    """Forged, malformed and replayed messages never reach the viewer's handlers: counted instead."""
    from fleet.viewer.node import Visualiser
    from fleet.wire.bus import Hub, MemoryBus

    sc = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml")
    hub = Hub()
    vis = Visualiser(MemoryBus(hub, "viz"), sc, sc.run.name, "rrd", tmp_path, announce=False)
    vis.subscribe()
    keys, other = messages.Keys(sc.run.name), MemoryBus(hub, "outsider")
    vid = sc.vessels[1].id
    x = np.zeros(9)

    def state(sender: str, vessel: str, xs: np.ndarray) -> messages.State:
        return messages.State(sender=sender, k=1, t=1.0, vessel=vessel, x=xs, contact_ids=(), contacts=np.zeros((0, 4)))

    other.publish(keys.clock, messages.Tick(sender="world-sim", k=1, t=1.0, alive=(vid,)))
    genuine = state("world-sim", vid, x)
    other.publish(keys.state(vid), genuine)
    other.publish(keys.state(vid), genuine)  # the same bytes again
    other.publish(keys.state(vid), state("follower9", vid, x))  # not the simulator
    bad = x.copy()
    bad[3] = float("nan")
    other.publish(keys.state(vid), state("world-sim", vid, bad))
    other.publish(keys.state(vid), state("world-sim", vid, x + np.r_[1e9, np.zeros(8)]))  # far outside the area
    heard = vis.inbox.get_all(0.1)
    assert [type(m).__name__ for m in heard] == ["Tick", "State"]
    assert heard[1].sender == "world-sim" and np.array_equal(heard[1].x, genuine.x)
    assert sum(vis.bus.rejected.values()) == 4
    assert vis.bus.rejection_counts()["state"] == {"duplicate": 1, "nonfinite": 1, "range": 1, "sender": 1}

"""A router whose Zenoh session cannot close in time (cut off from the network) still leaves cleanly."""

import logging
import threading

import pytest

from fleet.wire import zenoh_bus


class StuckSession:
    """A router session that was cut off: closing it times out, as Zenoh's does."""

    closed = 0

    def close(self) -> None:
        StuckSession.closed += 1
        raise RuntimeError("close operation timed out!")


def test_a_router_whose_close_times_out_returns_and_says_so(monkeypatch, caplog):
    monkeypatch.setattr(zenoh_bus, "router", lambda *args, **kwargs: StuckSession())
    stop = threading.Event()
    stop.set()
    with caplog.at_level(logging.WARNING, logger=zenoh_bus.__name__):
        zenoh_bus.run_router(["tcp/127.0.0.1:0"], stop)  # the CI failure: this raised, `fleet router` exited 1
    assert StuckSession.closed == 1
    assert "closing the Zenoh session failed: close operation timed out!" in caplog.text


def test_a_router_stopped_from_outside_still_raises_what_stopped_it(monkeypatch):
    class Stopped(Exception):
        pass

    class Event:
        def wait(self, timeout: float) -> bool:
            raise Stopped  # a signal handler raising in the main thread

    monkeypatch.setattr(zenoh_bus, "router", lambda *args, **kwargs: StuckSession())
    with pytest.raises(Stopped):
        zenoh_bus.run_router(["tcp/127.0.0.1:0"], Event())  # type: ignore[arg-type]

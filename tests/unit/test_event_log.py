"""The viewer's event log tells a fault once, however often the simulator announces it."""

from fleet.viewer.event_log import EventLog
from fleet.wire import messages


class Told:
    """A stand-in for the viewer's stream: the events it was given."""

    def __init__(self) -> None:
        self.lines: list[tuple[float, str, str]] = []

    def event(self, t: float, text: str, level: str) -> None:
        self.lines.append((t, text, level))


def test_a_fault_announced_again_is_logged_once():
    told = Told()
    log = EventLog(told, ())  # type: ignore[arg-type]
    fault = messages.Event(sender="world-sim", t=60.0, kind="fault", data={"vessel": "follower2", "fault": "restart", "duration": 15.0})
    for _ in range(3):  # the simulator repeats it every second until the agent's token goes
        log.heard(fault)
    log.heard(messages.Event(sender="world-sim", t=75.0, kind="fault", data={"vessel": "follower2", "fault": "rejoin"}))
    assert [line[1] for line in told.lines] == ["fault: vessel=follower2, fault=restart, duration=15.0", "fault: vessel=follower2, fault=rejoin"]

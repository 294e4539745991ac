"""`fleet.wire.validate` and the sealed envelope: one test per reason a message is dropped."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fleet.config import scenario as scenario_io
from fleet.wire import messages
from fleet.wire.bus import Hub, MemoryBus
from fleet.wire.messages import Command, Event, Keys, Obstacles, Report, State, Stats, Tick
from fleet.wire.validate import Validator
from vessel_agent import pilot

from ..conftest import ROOT

SCENARIO = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml")
KEYS = Keys("run")


def report(**kw) -> Report:
    base = dict(
        sender="follower1", k=4, t=4.0, role="follower", x=0.0, y=0.0, course=0.0, speed=3.0, n=900.0,
        arrived=False, plan=np.zeros((31, 2)), plan_step=0.5,
    )  # fmt: skip
    return Report(**(base | kw))


def state(**kw) -> State:
    x = np.zeros(9)
    x[3], x[8] = 3.0, 900.0
    base = dict(sender="world-sim", k=4, t=4.0, vessel="leader", x=x, contact_ids=("follower1",), contacts=np.zeros((1, 4)))
    return State(**(base | kw))


def command(**kw) -> Command:
    base = dict(sender="leader", k=4, t=4.0, delta=0.1, n=1200.0, target=np.array([10.0, 20.0]), T=0.01)
    return Command(**(base | kw))


def obstacles(**kw) -> Obstacles:
    base = dict(sender="obstacle-gen", k=4, t=4.0, ids=("o1",), circles=np.array([[100.0, 50.0, 10.0, 0.0, 0.0]]))
    return Obstacles(**(base | kw))


def judge(ref: int | None = 4) -> Validator:
    v = Validator(SCENARIO)
    if ref is not None:
        v.at(ref)
    return v


GOOD = [
    (KEYS.report("follower1"), report()),
    (KEYS.state("leader"), state()),
    (KEYS.command("leader"), command()),
    (KEYS.obstacles, obstacles()),
    (KEYS.clock, Tick(sender="world-sim", k=5, t=5.0, alive=("leader", "follower1"))),
    (KEYS.links_of("leader"), Event(sender="leader", t=0.0, kind="agent_ready", data={"vessel": "leader", "hears": ["follower1", "obstacle-gen"]})),
    (KEYS.stats_of("leader"), Stats(sender="leader", name="vessel-agent:leader", pid=1, host="h", counters={"decisions": 3, "rejections": {"report": {"shape": 1}}})),
]


@pytest.mark.parametrize("key,msg", GOOD, ids=[type(m).__name__ for _, m in GOOD])
def test_what_a_run_sends_is_accepted(key, msg):
    assert judge().check(key, msg) is None


BAD = {
    "unknown_sender": [
        (KEYS.report("intruder"), report(sender="intruder", plan=np.zeros((0, 2)))),
        (KEYS.command("intruder"), command(sender="intruder")),
        (KEYS.state("leader"), state(contact_ids=("ghost",))),
        (KEYS.clock, Tick(sender="world-sim", k=5, t=5.0, alive=("ghost",))),
        (KEYS.events, Event(sender="ghost", t=1.0, kind="goal")),
        (KEYS.stats_of("ghost"), Stats(sender="ghost", name="vessel-agent:ghost", pid=1, host="h")),
    ],
    "sender": [
        (KEYS.state("follower1"), state()),  # leader's state on follower1's key
        (KEYS.state("leader"), state(sender="leader")),  # a state not from the simulator
        (KEYS.obstacles, obstacles(sender="leader")),
        (KEYS.clock, Tick(sender="obstacle-gen", k=5, t=5.0)),
        (KEYS.links_of("leader"), Event(sender="leader", t=0.0, kind="agent_ready", data={"vessel": "follower1", "hears": []})),
        (KEYS.stats_of("leader"), Stats(sender="leader", name="vessel-agent:follower1", pid=1, host="h")),
    ],
    "shape": [
        (KEYS.report("follower1"), report(plan=np.zeros((0, 2)))),
        (KEYS.report("follower1"), report(plan=np.zeros(31))),
        (KEYS.report("follower1"), report(plan=np.zeros((32, 2)))),
        (KEYS.state("leader"), state(x=np.zeros(8))),
        (KEYS.state("leader"), state(contacts=np.zeros((2, 4)))),
        (KEYS.obstacles, obstacles(circles=np.zeros((1, 3)))),
        (KEYS.command("leader"), command(target=np.zeros(3))),
        (KEYS.stats_of("leader"), Stats(sender="leader", name="vessel-agent:leader", pid=1, host="h", counters={"links": 3})),
    ],
    "nonfinite": [
        (KEYS.report("follower1"), report(plan=np.full((31, 2), np.nan))),
        (KEYS.report("follower1"), report(plan=np.vstack([np.zeros((30, 2)), [[0.0, np.nan]]]))),  # one NaN, last
        (KEYS.report("follower1"), report(plan=np.vstack([[[-np.inf, 0.0]], np.zeros((30, 2))]))),  # one -inf, first
        (KEYS.state("leader"), state(x=np.full(9, np.inf))),
        (KEYS.obstacles, obstacles(circles=np.array([[np.nan, 0.0, 1.0, 0.0, 0.0]]))),
        (KEYS.command("leader"), command(target=np.array([np.nan, 0.0]))),
    ],
    "range": [
        (KEYS.command("leader"), command(n=20100.0)),  # the forged command of issue 11
        (KEYS.command("leader"), command(delta=3.0)),
        (KEYS.state("leader"), state(x=np.array([1e7, 0, 0, 31.6, 0, 0, 0, 0, 900.0]))),
        (KEYS.report("follower1"), report(speed=31.6)),
        (KEYS.report("follower1"), report(plan=np.vstack([np.zeros((30, 2)), [[0.0, 1e7]]]))),  # one point off the box
        (KEYS.report("follower1"), report(plan=np.vstack([np.zeros((30, 2)), [[1e308, 1e308]]]))),  # finite, huge
        (KEYS.report("follower1"), report(x=np.nan)),  # NaN is never inside
        (KEYS.report("follower1"), report(plan_step=5.0)),
        (KEYS.report("follower1"), report(role="admiral")),
        (KEYS.obstacles, obstacles(circles=np.array([[0.0, 0.0, -1.0, 0.0, 0.0]]))),
        (KEYS.clock, Tick(sender="world-sim", k=5, t=9.0)),  # a tick's time is its number's
    ],
    "stale": [
        (KEYS.report("follower1"), report(k=-1, t=-1.0)),
        (KEYS.command("leader"), command(k=4 - SCENARIO.run.duration, t=4.0 - SCENARIO.run.duration)),
        (KEYS.clock, Tick(sender="world-sim", k=3, t=3.0)),  # older than the clock
    ],
    "ahead": [
        (KEYS.report("follower1"), report(k=10_000, t=10_000.0)),  # after the run's end
        (KEYS.clock, Tick(sender="world-sim", k=10_000, t=10_000.0)),  # after the run's end
    ],
}


@pytest.mark.parametrize("reason,key,msg", [(r, k, m) for r, cases in BAD.items() for k, m in cases])
def test_each_reason(reason, key, msg):
    assert judge().check(key, msg) == reason


def test_a_second_copy_is_a_duplicate_and_a_tick_resend_is_not():
    v = judge()
    assert v.check(KEYS.report("follower1"), report()) is None
    assert v.check(KEYS.report("follower1"), report()) == "duplicate"
    tick = Tick(sender="world-sim", k=5, t=5.0)
    assert v.check(KEYS.clock, tick) is None
    assert v.check(KEYS.clock, tick) is None  # the simulator resends a tick to late nodes


def test_a_different_message_under_the_same_sender_and_tick_is_not_a_duplicate():
    # a forgery that arrives first must not shut out the real message: only the same bytes
    # again are a duplicate; the node's own checks choose between two different ones
    v, key = judge(), KEYS.report("follower1")
    forged, real = report(x=900.0), report()
    assert v.check(key, forged, messages.encode(forged)) is None
    assert v.check(key, real, messages.encode(real)) is None
    assert v.check(key, real, messages.encode(real)) == "duplicate"


def test_the_window_follows_the_ticks_and_a_frozen_receiver_takes_the_run_as_it_is():
    # woken from SIGSTOP, a node hears the run's newer ticks and reports in whatever order the
    # network gives: all are taken, whatever the wall clock did (no timing in the judgement)
    v = judge(ref=None)
    assert v.check(KEYS.clock, Tick(sender="world-sim", k=0, t=0.0)) is None
    assert v.check(KEYS.report("follower1"), report(k=41, t=41.0)) is None  # before its tick
    assert v.check(KEYS.clock, Tick(sender="world-sim", k=40, t=40.0)) is None
    assert v.check(KEYS.report("follower1"), report(k=40 - SCENARIO.controller.horizon, t=25.0)) is None  # as old as the horizon
    assert v.check(KEYS.report("follower1"), report(k=10, t=10.0)) == "stale"
    assert v.check(KEYS.clock, Tick(sender="world-sim", k=39, t=39.0)) == "stale"


def bus_pair(run_key: bytes | None = b"k" * 32, listener_key: bytes | None = b"k" * 32):
    hub = Hub()
    sender, receiver = MemoryBus(hub, "sender", run_key), MemoryBus(hub, "receiver", listener_key)
    got: list = []
    receiver.use(judge())
    receiver.subscribe(KEYS.all_reports, Report, got.append)
    return sender, receiver, got


def test_sealed_messages_pass_and_forged_or_unsigned_ones_are_counted_as_signature():
    sender, receiver, got = bus_pair()
    sender.publish(KEYS.report("follower1"), report())
    assert len(got) == 1 and messages.equal(got[0], report())
    outsider = MemoryBus(sender.hub, "outsider")  # no key
    outsider.publish(KEYS.report("follower1"), report(k=5, t=5.0))
    MemoryBus(sender.hub, "wrong", b"x" * 32).publish(KEYS.report("follower1"), report(k=5, t=5.0))
    sender.publish_raw(KEYS.report("follower1"), b"short")
    assert len(got) == 1
    assert receiver.rejection_counts() == {"report": {"signature": 3}}


def test_a_signed_message_moved_to_another_key_fails_its_signature():
    sender, receiver, got = bus_pair()
    sealed = sender.seal(KEYS.report("follower1"), report())
    sender.publish_raw(KEYS.report("follower2"), sealed)
    assert got == [] and receiver.rejection_counts() == {"report": {"signature": 1}}


def test_a_replay_is_a_duplicate():
    sender, receiver, got = bus_pair()
    sealed = sender.seal(KEYS.report("follower1"), report())
    for _ in range(3):
        sender.publish_raw(KEYS.report("follower1"), sealed)
    assert len(got) == 1 and receiver.rejection_counts() == {"report": {"duplicate": 2}}


def test_without_a_key_the_bus_works_as_before():
    sender, receiver, got = bus_pair(None, None)
    sender.publish(KEYS.report("follower1"), report())
    sender.publish(KEYS.report("intruder"), report(sender="intruder"))
    assert len(got) == 1 and receiver.rejection_counts() == {"report": {"unknown_sender": 1}}


def test_seal_keeps_the_message_bytes():
    body = messages.encode(report())
    sealed = messages.seal(body, KEYS.report("follower1"), b"key")
    assert sealed[: len(body)] == body and len(sealed) == len(body) + messages.TAG
    assert messages.unseal(sealed, KEYS.report("follower1"), b"key") == body


# -- the pilot guards its own inputs ----------------------------------------------


def snapshot(reports: dict) -> pilot.Snapshot:
    v = SCENARIO.vessel("follower1")
    x = np.zeros(9)
    x[:3] = (v.start[0], v.start[1], v.heading)
    return pilot.Snapshot(t=4.0, state=x, obstacles=np.zeros((0, 5)), contacts={}, reports=reports, role="follower", leader_id="leader")


@pytest.mark.parametrize("plan", [np.zeros((0, 2)), np.zeros(31), np.full((31, 2), np.nan), np.zeros((1, 2))], ids=["empty", "flat", "nan", "one"])
@pytest.mark.parametrize("sender", ["leader", "intruder"])
def test_an_unusable_report_is_no_report(plan, sender):
    p = pilot.Pilot.from_scenario(SCENARIO, "follower1")
    bad = report(sender=sender, role="leader", plan=plan, t=3.0, k=3)
    out, _ = pilot.step(p, snapshot({sender: bad}), pilot.Memory())
    ref, _ = pilot.step(p, snapshot({}), pilot.Memory())
    assert out.command == ref.command


def test_a_usable_report_is_used():
    good = report(sender="leader", role="leader", t=3.0, k=3)
    assert pilot.usable(good)
    assert not pilot.usable(replace(good, plan_step=float("nan")))


def test_the_cpu_meter_times_one_call_in_every_and_counts_it_that_many_times():
    from fleet.wire.bus import CpuMeter

    meter = CpuMeter()
    timed = [meter.start() for _ in range(3 * CpuMeter.EVERY)]
    assert [i for i, t in enumerate(timed) if t is not None] == [0, CpuMeter.EVERY, 2 * CpuMeter.EVERY]
    meter.stop(None)  # an untimed call adds nothing
    assert meter.seconds == 0.0
    sum(range(200_000))  # CPU between a timed start and its stop
    meter.stop(timed[0])
    assert meter.seconds >= CpuMeter.EVERY * 1e-4  # 200k additions take more than 0.1 ms


def test_a_duplicate_is_counted_but_not_warned_about(caplog: pytest.LogCaptureFixture) -> None:
    """The same bytes twice (a resend under load, or a replay) are dropped and counted; only
    drops that can mean an attack or a fault are warnings."""
    bus = MemoryBus(Hub(), "receiver")
    key = KEYS.report("follower1")
    with caplog.at_level("INFO", logger="fleet.wire.bus"):
        bus.reject(key, "duplicate")
        bus.reject(key, "stale")
    assert bus.rejection_counts() == {"report": {"duplicate": 1, "stale": 1}}
    levels = {r.getMessage().split("(")[1].split(")")[0]: r.levelname for r in caplog.records}
    assert levels == {"duplicate": "INFO", "stale": "WARNING"}

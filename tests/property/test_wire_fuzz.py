"""Decoding and validating hostile payloads never raises: every message type, random bytes,
wrong shapes, NaN and inf, huge arrays, out-of-range numbers. Each payload is rejected
(`messages.Rejected`, a validation reason) or accepted cleanly, and an accepted report is
one the pilot can use."""

from __future__ import annotations

import math

import msgpack
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleet.config import scenario as scenario_io
from fleet.wire import messages
from fleet.wire.messages import _LAYOUT, Keys, _wire
from fleet.wire.validate import Limits, Validator
from vessel_agent import pilot

from ..conftest import ROOT

SCENARIO = scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml")
KEYS = Keys("run")
KEY_OF = {
    "tick": KEYS.clock,
    "state": KEYS.state("leader"),
    "obstacles": KEYS.obstacles,
    "command": KEYS.command("leader"),
    "report": KEYS.report("leader"),
    "event": KEYS.events,
    "stats": KEYS.stats_of("leader"),
}
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, 0.5, -1.0, 4.0, 1e308, -1e308, math.nan, math.inf, 20100.0, 31.6]),
)
ints = st.one_of(st.integers(-(2**63), 2**64 - 1), st.integers(-3, 400))
names = st.one_of(st.sampled_from(["leader", "follower1", "follower2", "world-sim", "obstacle-gen", "ghost", ""]), st.text(max_size=8))


@st.composite
def arrays(draw) -> dict:
    """An array as the wire carries it, with a shape that may not match its data."""
    shape = draw(st.lists(st.one_of(st.integers(0, 40), st.sampled_from([0, 2**31 + 1, 2**62, 2**64 - 1])), max_size=6))
    count = math.prod(shape) if all(s <= 64 for s in shape) else draw(st.integers(0, 4))
    values = draw(st.lists(floats, min_size=count, max_size=count)) if count <= 2000 else []
    data = np.asarray(values, dtype="<f8").tobytes()
    if draw(st.booleans()):
        data = data[: draw(st.integers(0, len(data)))]
    return {"shape": shape, "data": data}


def wild(kind: str):
    """A value for a field of this codec kind: usually the right type, sometimes not."""
    right = {
        "array": arrays(),
        "strs": st.lists(names, max_size=4),
        "dict": st.dictionaries(names, st.one_of(names, ints, floats, st.lists(names, max_size=3)), max_size=4),
        "str": names,
        "int": ints,
        "float": floats,
        "bool": st.booleans(),
    }[kind]
    anything = st.one_of(st.none(), ints, floats, names, st.binary(max_size=16), st.lists(ints, max_size=3))
    return st.one_of(right, right, right, anything)


@st.composite
def bodies(draw) -> tuple[str, bytes]:
    """A msgpack map that is nearly a message: every field present or not, of its kind or not."""
    tag = draw(st.sampled_from(sorted(_LAYOUT)))
    body = {"v": draw(st.sampled_from([messages.SCHEMA, messages.SCHEMA, 0, "1"])), "kind": tag}
    for name, kind, _ in _LAYOUT[tag]:
        if draw(st.integers(0, 9)):
            body[_wire(name)] = draw(wild(kind))
    if draw(st.integers(0, 9)) == 0:
        body["extra"] = 1
    return tag, msgpack.packb(body, use_bin_type=True)


def judge(key: str, payload: bytes, expect: type | None) -> str | None:
    """The bus's path: decode, then validate; a reason, or None when accepted."""
    try:
        msg = messages.decode(payload, expect, Keys.vessel_of(key) if expect in (messages.Command, messages.Report) else None)
    except messages.Rejected as exc:
        assert exc.reason in ("malformed", "sender")
        return exc.reason
    v = Validator(SCENARIO)
    v.at(3)
    reason = v.check(key, msg)
    if reason is None and isinstance(msg, messages.Report):
        assert pilot.usable(msg)
    return reason


@SETTINGS
@given(st.binary(max_size=512), st.sampled_from(sorted(KEY_OF)))
def test_random_bytes_never_raise(payload, tag):
    judge(KEY_OF[tag], payload, messages.MESSAGES[tag])


@SETTINGS
@given(bodies())
def test_nearly_messages_never_raise(tagged):
    tag, payload = tagged
    judge(KEY_OF[tag], payload, messages.MESSAGES[tag])
    judge(KEY_OF[tag], payload, None)


@SETTINGS
@given(st.binary(max_size=300), st.binary(min_size=1, max_size=32))
def test_unsealing_a_forgery_is_a_signature_rejection(payload, run_key):
    try:
        messages.unseal(payload, KEYS.clock, run_key)
    except messages.Rejected as exc:
        assert exc.reason == "signature"
    else:  # only a payload with the right tag opens, which random bytes do not carry
        raise AssertionError("a random payload verified")


@SETTINGS
@given(st.integers(0, 40), st.integers(0, 3), floats)
def test_reports_with_any_plan_are_accepted_only_when_usable(rows, cols, fill):
    report = messages.Report(
        sender="leader", k=3, t=3.0, role="leader", x=0.0, y=0.0, course=0.0, speed=1.0, n=100.0,
        arrived=False, plan=np.full((rows, cols), fill), plan_step=0.5,
    )  # fmt: skip
    reason = judge(KEYS.report("leader"), messages.encode(report), messages.Report)
    ok = cols == 2 and 2 <= rows <= 31 and math.isfinite(fill) and Limits.of(SCENARIO).inside(fill, fill)
    assert (reason is None) == ok, reason

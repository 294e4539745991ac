"""Every wire type, the msgpack codec and the key expressions: the one owner of the wire format.

A message is a frozen dataclass, built by keyword; `KINDS` names its tag. On the wire it
is a msgpack map::

    {"v": SCHEMA, "kind": KIND, "from": sender, ...fields}

numpy arrays travel as ``{"shape": [...], "data": <float64 little-endian bytes>}``, so a
float crosses the bus bit for bit. `decode` never trusts its input: anything malformed,
of another schema version, of an unexpected kind, or claiming a sender other than the one
its key names raises `Rejected`, which the bus counts and drops. What a well-formed message
may say (shapes, ranges, senders, ticks) is `fleet.wire.validate`'s to judge.

With a run key, every payload travels sealed: the message bytes as above, unchanged, then
``HMAC-SHA256(run key, key expression + NUL + message bytes)`` (32 bytes); `unseal` drops
anything whose tag does not verify (`seal`, `unseal`).
"""

from __future__ import annotations

import hmac
import math
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import msgpack
import numpy as np

from fleet.core.report import Report

SCHEMA = 1


MAX_NDIM = 4  # no message carries an array of more axes
TAG = 32  # bytes of HMAC-SHA256 after a sealed message


class Rejected(ValueError):
    """A payload that is not a valid message of the expected kind and sender.

    reason: the counter it is filed under (``malformed``, ``sender``, ``signature``, or one
    of `fleet.wire.validate`'s).
    """

    def __init__(self, detail: str, reason: str = "malformed") -> None:
        super().__init__(detail)
        self.reason = reason


def _tag(run_key: bytes, key: str, message: bytes) -> bytes:
    return hmac.digest(run_key, key.encode() + b"\0" + message, "sha256")  # one call into OpenSSL


def seal(message: bytes, key: str, run_key: bytes | None) -> bytes:
    """The payload to put on `key`: the message bytes, then their tag when there is a run key."""
    return message if run_key is None else message + _tag(run_key, key, message)


def unseal(payload: bytes, key: str, run_key: bytes | None) -> bytes:
    """The message bytes of a payload heard on `key`; `Rejected` (signature) if its tag is wrong."""
    if run_key is None:
        return payload
    if len(payload) < TAG:
        raise Rejected("no signature", "signature")
    message, tag = payload[:-TAG], payload[-TAG:]
    if not hmac.compare_digest(tag, _tag(run_key, key, message)):
        raise Rejected("bad signature", "signature")
    return message


@dataclass(frozen=True, kw_only=True)
class Tick:
    """The simulator opens control tick k at time t; `alive` lists the agents it waits for."""

    sender: str
    k: int
    t: float
    alive: tuple[str, ...] = ()
    done: bool = False


@dataclass(frozen=True, kw_only=True)
class State:
    """One vessel's true state at tick k, and the other vessels it sees by radar.

    x: (9,) the model state; contacts: (C, 4) x, y, course, speed, one row per contact_ids.
    """

    sender: str
    k: int
    t: float
    vessel: str
    x: np.ndarray
    contact_ids: tuple[str, ...] = ()
    contacts: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))


@dataclass(frozen=True, kw_only=True)
class Obstacles:
    """Every obstacle at tick k: (M, 5) of x, y, radius, vx, vy."""

    sender: str
    k: int
    t: float
    ids: tuple[str, ...]
    circles: np.ndarray


@dataclass(frozen=True, kw_only=True)
class Command:
    """A vessel's actuator command for tick k and what the decision reports about itself.

    delta rad, n r/min; target: (2,) the point it steers for; T: decision time, s.
    """

    sender: str
    k: int
    t: float
    delta: float
    n: float
    target: np.ndarray
    T: float
    arrived: bool = False
    fallback: bool = False
    peer_modes: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Event:
    """Something that happened: collision, goal, formation_change, fault, leader_change."""

    sender: str
    t: float
    kind: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Stats:
    """A process's counters at the end of a run, and where it ran."""

    sender: str
    name: str
    pid: int
    host: str
    counters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Links:
    """Which nodes an agent hears, as it announces on `Keys.links`: an `Event` on the wire.

    Over Zenoh a peer is heard once the direct link that carried its token is up, so the
    simulator lets a (re)joining agent in only when it hears every live agent.
    """

    vessel: str
    hears: frozenset[str]

    def event(self) -> Event:
        """The announcement as the agent publishes it."""
        return Event(sender=self.vessel, t=0.0, kind="agent_ready", data={"vessel": self.vessel, "hears": sorted(self.hears)})

    @classmethod
    def of(cls, event: Event) -> Links | None:
        """An announcement read back from its event; None when it lists no nodes."""
        hears = event.data.get("hears", [])
        if not isinstance(hears, list):
            return None
        return cls(vessel=str(event.data.get("vessel")), hears=frozenset(str(h) for h in hears))


Message = Tick | State | Obstacles | Command | Report | Event | Stats
KINDS: dict[type, str] = {
    Tick: "tick",
    State: "state",
    Obstacles: "obstacles",
    Command: "command",
    Report: "report",
    Event: "event",
    Stats: "stats",
}
MESSAGES: dict[str, type] = {kind: cls for cls, kind in KINDS.items()}

_SCALARS: dict[str, tuple[type, ...]] = {
    "str": (str,),
    "int": (int,),
    "float": (float, int),
    "bool": (bool,),
}


def _kind_of(annotation: str) -> str:
    if annotation.startswith("np.ndarray"):
        return "array"
    if annotation.startswith("tuple[str"):
        return "strs"
    if annotation.startswith("dict"):
        return "dict"
    return annotation


def _pack_value(kind: str, value: Any) -> Any:
    if kind == "array":
        arr = np.ascontiguousarray(value, dtype="<f8")
        return {"shape": list(arr.shape), "data": arr.tobytes()}
    if kind == "strs":
        return list(value)
    if kind == "float":
        return float(value)
    return value


def _unpack_value(kind: str, name: str, value: Any) -> Any:
    if kind == "float":  # the commonest, first: decoding is on every receiver's hot path
        if type(value) is float or (type(value) is int and not isinstance(value, bool)):
            value = float(value)
            if not math.isfinite(value):
                raise Rejected(f"{name}: expected a finite number")
            return value
        raise Rejected(f"{name}: expected float" + (", got bool" if isinstance(value, bool) else ""))
    if kind == "array":
        if not isinstance(value, dict) or not isinstance(value.get("data"), bytes):
            raise Rejected(f"{name}: expected an array")
        shape = value.get("shape")
        if not isinstance(shape, list) or len(shape) > MAX_NDIM or not all(type(s) is int and s >= 0 for s in shape):
            raise Rejected(f"{name}: expected an array shape")
        count = math.prod(shape)  # exact: a huge shape cannot overflow to a small count
        if len(value["data"]) != 8 * count or (count == 0 and any(s > 2**31 for s in shape)):
            raise Rejected(f"{name}: array data does not match its shape")
        return np.frombuffer(value["data"], dtype="<f8").reshape(shape).astype(float)
    if kind == "strs":
        if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
            raise Rejected(f"{name}: expected a list of strings")
        return tuple(value)
    if kind == "dict":
        if not isinstance(value, dict) or not all(isinstance(s, str) for s in value):
            raise Rejected(f"{name}: expected a map")
        return value
    allowed = _SCALARS[kind]
    if isinstance(value, bool) and kind != "bool":
        raise Rejected(f"{name}: expected {kind}, got bool")
    if not isinstance(value, allowed):
        raise Rejected(f"{name}: expected {kind}")
    return value


_WIRE = {"sender": "from", "kind": "event"}  # field names the envelope keeps for itself


def _wire(name: str) -> str:
    return _WIRE.get(name, name)


_LAYOUT = {kind: [(f.name, _kind_of(str(f.type)), f) for f in fields(cls)] for kind, cls in MESSAGES.items()}
# per kind: (field name, wire name, value kind, required) and every key its map may hold,
# worked out once: decoding is per message on every receiver, so it is on the hot path
_DECODE = {
    kind: [(name, _wire(name), vkind, f.default is MISSING and f.default_factory is MISSING) for name, vkind, f in layout]
    for kind, layout in _LAYOUT.items()
}
_KEYS = {kind: frozenset({"v", "kind"} | {wire for _, wire, _, _ in layout}) for kind, layout in _DECODE.items()}


def encode(msg: Message) -> bytes:
    """A message as msgpack bytes."""
    tag = KINDS[type(msg)]
    body: dict[str, Any] = {"v": SCHEMA, "kind": tag}
    for name, kind, _ in _LAYOUT[tag]:
        body[_wire(name)] = _pack_value(kind, getattr(msg, name))
    return msgpack.packb(body, use_bin_type=True)


def decode(payload: bytes, expect: type | None = None, sender: str | None = None) -> Any:
    """A message from msgpack bytes; `Rejected` for anything malformed or unexpected.

    expect: the message class the key carries; sender: the sender the key names.
    """
    try:
        body = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises many kinds on garbage
        raise Rejected(f"not msgpack: {type(exc).__name__}") from None
    if not isinstance(body, dict):
        raise Rejected("not a map")
    if body.get("v") != SCHEMA:
        raise Rejected(f"schema version {body.get('v')!r}, expected {SCHEMA}")
    kind = body.get("kind")
    if not isinstance(kind, str) or kind not in MESSAGES:
        raise Rejected(f"unknown kind {kind!r}")
    cls = MESSAGES[kind]
    if expect is not None and cls is not expect:
        raise Rejected(f"kind {kind!r} on a key for {KINDS.get(expect)!r}")
    extra = body.keys() - _KEYS[kind]
    if extra:
        raise Rejected(f"unknown fields {sorted(map(str, extra))}")
    values: dict[str, Any] = {}
    for name, wire, ftype, required in _DECODE[kind]:
        if wire not in body:
            if required:
                raise Rejected(f"missing field {wire!r}")
            continue
        values[name] = _unpack_value(ftype, wire, body[wire])
    if sender is not None and values.get("sender") != sender:
        raise Rejected(f"claims sender {values.get('sender')!r} on a key of {sender!r}", "sender")
    return cls(**values)


def equal(a: Any, b: Any) -> bool:
    """Messages equal field by field, arrays compared by value."""
    if type(a) is not type(b):
        return False
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(np.asarray(x), np.asarray(y)):
                return False
        elif x != y:
            return False
    return True


@dataclass(frozen=True)
class Keys:
    """Key expressions of one run, all under ``fleet/<run>/``; wildcards have helpers of their own (docs/spec.md, "Bus keys and messages")."""

    run: str

    @property
    def root(self) -> str:
        return f"fleet/{self.run}"

    @property
    def clock(self) -> str:
        return f"{self.root}/clock"

    def state(self, vessel: str) -> str:
        return f"{self.root}/vessel/{vessel}/state"

    def command(self, vessel: str) -> str:
        return f"{self.root}/vessel/{vessel}/command"

    def report(self, vessel: str) -> str:
        return f"{self.root}/vessel/{vessel}/report"

    @property
    def all_states(self) -> str:
        return self.state("*")

    @property
    def all_commands(self) -> str:
        return self.command("*")

    @property
    def all_reports(self) -> str:
        return self.report("*")

    @property
    def obstacles(self) -> str:
        return f"{self.root}/obstacles"

    @property
    def events(self) -> str:
        return f"{self.root}/events"

    def links_of(self, vessel: str) -> str:
        """Which nodes an agent hears (the simulator's join check), apart from `events`: a key per
        vessel, so that the router's ACL lets only that vessel's identity put on it."""
        return f"{self.root}/links/{vessel}"

    @property
    def links(self) -> str:
        """Every agent's `links_of` (subscribe to it; publish on `links_of`)."""
        return self.links_of("*")

    def stats_of(self, sender: str) -> str:
        """A node's end-of-run counters (sender: a vessel id or ``obstacle-gen``), one key per sender."""
        return f"{self.root}/stats/{sender}"

    @property
    def stats(self) -> str:
        """Every node's `stats_of` (subscribe to it; publish on `stats_of`)."""
        return self.stats_of("*")

    @property
    def scenario(self) -> str:
        return f"{self.root}/scenario"

    def alive(self, role: str, name: str) -> str:
        return f"{self.root}/alive/{role}/{name}"

    def alive_any(self, role: str) -> str:
        """Every liveliness token of one role (``agent``, ``world-sim``, ``obstacle-gen``, ``viz``)."""
        return self.alive(role, "*")

    @property
    def alive_all(self) -> str:
        return f"{self.root}/alive/**"

    @staticmethod
    def token_of(key: str) -> tuple[str, str]:
        """The role and name a liveliness key names (``.../alive/<role>/<name>``)."""
        role, _, name = key.rpartition("/")
        return role.rpartition("/")[2], name

    @staticmethod
    def kind_of(key: str) -> str:
        """What a key carries, as counted: ``clock``, ``state``, ``report``, ``events``, ``links``, ``stats``..."""
        head, _, last = key.rstrip("/").rpartition("/")
        parent = head.rpartition("/")[2]
        return parent if parent in ("links", "stats") else last

    @staticmethod
    def sender_of(key: str) -> str | None:
        """The sender a per-sender key names (``.../links/<id>``, ``.../stats/<id>``), else None."""
        head, _, last = key.rstrip("/").rpartition("/")
        return last if head.rpartition("/")[2] in ("links", "stats") else None

    @staticmethod
    def vessel_of(key: str) -> str | None:
        """The vessel id a vessel key names (``.../vessel/<id>/...``)."""
        parts = key.split("/")
        if "vessel" in parts[:-1]:
            at = parts.index("vessel")
            if at + 1 < len(parts):
                return parts[at + 1]
        return None

"""Writing TOML: `dumps` turns a raw table back into text that `tomllib.loads` reads as it."""

from __future__ import annotations

import re
from collections.abc import Mapping
from datetime import date, datetime, time
from typing import Any

__all__ = ["dumps", "value"]

BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {
    '"': '\\"',
    "\\": "\\\\",
    "\n": "\\n",
    "\t": "\\t",
    "\r": "\\r",
    "\b": "\\b",
    "\f": "\\f",
}


def _key(name: str) -> str:
    return name if BARE_KEY.fullmatch(name) else _string(name)


def _string(text: str) -> str:
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def value(item: object) -> str:
    """One TOML value, inline (tables as inline tables)."""
    if isinstance(item, bool):
        return "true" if item else "false"
    if isinstance(item, int):
        return str(item)
    if isinstance(item, float):
        return repr(item)  # repr round-trips exactly; 'inf' and 'nan' are TOML too
    if isinstance(item, str):
        return _string(item)
    if isinstance(item, (datetime, date, time)):
        return item.isoformat()
    if isinstance(item, (list, tuple)):
        return "[" + ", ".join(value(v) for v in item) + "]"
    if isinstance(item, dict):
        if not item:
            return "{}"
        return "{ " + ", ".join(f"{_key(k)} = {value(v)}" for k, v in item.items()) + " }"
    raise TypeError(f"cannot write {type(item).__name__} as TOML")


def _is_table_array(item: object) -> bool:
    return isinstance(item, list) and bool(item) and all(isinstance(v, dict) for v in item)


def _entry(key: str, item: object) -> list[str]:
    """``key = value``; an array of arrays (a map's circles) one element per line."""
    if isinstance(item, list) and len(item) > 1 and all(isinstance(v, list) for v in item):
        return [f"{_key(key)} = [", *(f"    {value(v)}," for v in item), "]"]
    return [f"{_key(key)} = {value(item)}"]


def _write(lines: list[str], path: list[str], table: dict[str, Any]) -> None:
    """A [header] table's body, then its sub-tables and arrays of tables under their own headers."""
    nested = [(k, v) for k, v in table.items() if isinstance(v, dict) or _is_table_array(v)]
    for k, v in table.items():
        if not (isinstance(v, dict) or _is_table_array(v)):
            lines.extend(_entry(k, v))
    for k, v in nested:
        sub = [*path, _key(k)]
        if isinstance(v, dict):
            if not v or any(not (isinstance(x, dict) or _is_table_array(x)) for x in v.values()):
                lines.extend(["", "[" + ".".join(sub) + "]"])  # else its sub-tables define it
            _write(lines, sub, v)
        else:
            for item in v:
                lines.extend(["", "[[" + ".".join(sub) + "]]"])
                # elements of an array hold their nested tables inline: no header ambiguity
                for ik, iv in item.items():
                    lines.extend(_entry(ik, iv))


def dumps(raw: Mapping[str, Any]) -> str:
    """Write a TOML document that `tomllib.loads` reads back as `raw`.

    Tables become ``[headers]``, arrays of tables ``[[headers]]`` whose nested tables are
    inline; floats are written with repr so they come back bit for bit.
    """
    lines: list[str] = []
    _write(lines, [], dict(raw))
    return "\n".join(lines).lstrip("\n") + "\n"

"""Reading one TOML table, with errors that name the file, the dotted key and what was expected.

A `Table` knows its dotted key (``vessels[2].slot``) and which of its keys were read, so a
key nobody read is reported as unknown, with the nearest known key as a suggestion.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from fleet.config.writer import BARE_KEY, value

__all__ = ["ANY", "MISSING", "NON_NEGATIVE", "POSITIVE", "PROBABILITY", "Check", "ScenarioError", "Table", "is_number", "show"]

MISSING: Any = object()  # no default: the key is required


class ScenarioError(Exception):
    """A scenario that cannot be run: names the file, the dotted key and what was expected.

    `key` is "" when the whole file is at fault (missing, not UTF-8, not TOML); `got` is the
    offending value as written in the message, or None.
    """

    def __init__(self, file: str, key: str, expected: str, got: str | None = None) -> None:
        super().__init__(file, key, expected, got)
        self.file = file
        self.key = key
        self.expected = expected
        self.got = got

    def __str__(self) -> str:
        where = f"{self.file}: {self.key}" if self.key else self.file
        text = f"{where}: expected {self.expected}"
        if self.got is not None:
            text += f", got {self.got}"
        return " ".join(text.split())  # one line, whatever the parts held


@dataclasses.dataclass(frozen=True)
class Check:
    """A constraint on a number: what the message says is expected, and the test."""

    expected: str
    ok: Callable[[float], bool]


ANY = Check("a number", lambda x: True)
POSITIVE = Check("a number > 0", lambda x: x > 0)
NON_NEGATIVE = Check("a number >= 0", lambda x: x >= 0)
PROBABILITY = Check("a probability in [0, 1]", lambda x: 0 <= x <= 1)


def is_number(item: object, check: Check) -> bool:
    """A finite int or float (never a bool) that passes `check`."""
    return isinstance(item, (int, float)) and not isinstance(item, bool) and math.isfinite(item) and check.ok(float(item))


def show(item: object) -> str:
    """The value as it would be written in TOML, cut short for a message."""
    text = value(item) if isinstance(item, (str, int, float, list, tuple, dict)) else repr(item)
    return text if len(text) <= 60 else text[:57] + "..."


class Table:
    """One TOML table being read: its dotted key, its values and which keys were read."""

    def __init__(self, file: str, key: str, data: Mapping[str, Any]) -> None:
        self.file = file
        self.key = key
        self.data = data
        self.read: set[str] = set()

    def path(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def error(self, name: str, expected: str, item: object = MISSING) -> ScenarioError:
        """An error at ``key.name``; `item` is the offending value (absent: "nothing")."""
        got = "nothing" if item is MISSING else show(item)
        return ScenarioError(self.file, self.path(name), expected, got)

    def whole_error(self, expected: str) -> ScenarioError:
        """An error at this table's own key, about the table as a whole."""
        return ScenarioError(self.file, self.key, expected, show(dict(self.data)))

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: object = MISSING, expected: str = "a value") -> Any:
        """The value under `name` (marked read); `default` if absent, an error if required."""
        self.read.add(name)
        if name in self.data:
            return self.data[name]
        if default is MISSING:
            raise self.error(name, expected)
        return default

    def boolean(self, name: str, default: Any = MISSING) -> Any:
        """true or false."""
        item = self.raw(name, default, "true or false")
        if not isinstance(item, bool):
            raise self.error(name, "true or false", item)
        return item

    def number(self, name: str, default: Any = MISSING, rule: Check = ANY) -> Any:
        """A finite number (an int is fine, a bool is not) that passes `rule`, as float."""
        if name not in self.data:
            return self.raw(name, default, rule.expected)
        item = self.raw(name)
        if not is_number(item, rule):
            raise self.error(name, rule.expected, item)
        return float(item)

    def integer(self, name: str, default: Any, expected: str, ok: Callable[[int], bool]) -> Any:
        """An int (not a bool, not a float) that satisfies `ok`."""
        if name not in self.data:
            return self.raw(name, default, expected)
        item = self.raw(name)
        if isinstance(item, bool) or not isinstance(item, int) or not ok(item):
            raise self.error(name, expected, item)
        return item

    def string(self, name: str, default: Any = MISSING, choices: Sequence[str] = ()) -> Any:
        """A string, one of `choices` when given."""
        expected = " | ".join(f'"{c}"' for c in choices) if choices else "a string"
        if name not in self.data:
            return self.raw(name, default, expected)
        item = self.raw(name)
        if not isinstance(item, str) or (choices and item not in choices):
            raise self.error(name, expected, item)
        return item

    def ident(self, name: str, default: Any = MISSING) -> Any:
        """A name of letters, digits, '_' or '-' (it ends up in bus keys and directory names)."""
        expected = "a name of letters, digits, '_' or '-'"
        item = self.raw(name, default, expected)
        if not isinstance(item, str) or not BARE_KEY.fullmatch(item):
            raise self.error(name, expected, item)
        return item

    def numbers(self, name: str, count: int | None, default: Any, rule: Check, what: str) -> Any:
        """A list of `count` numbers (None: any number of them), each passing `rule`, as a tuple of floats."""
        each = rule.expected.replace("a number", "each", 1)
        expected = what + (f" ({each})" if rule is not ANY else "")
        if name not in self.data:
            return self.raw(name, default, expected)
        item = self.raw(name)
        if not isinstance(item, list) or count not in (None, len(item)) or not all(is_number(x, rule) for x in item):
            raise self.error(name, expected, item)
        return tuple(float(x) for x in item)

    def point(self, name: str, default: Any = MISSING) -> Any:
        """An [x, y] point in metres."""
        return self.numbers(name, 2, default, ANY, "a point [x, y]")

    def interval(self, name: str, default: Any = MISSING, rule: Check = ANY, strict: bool = True) -> Any:
        """A [min, max] pair with min < max (min <= max when not `strict`)."""
        pair = self.numbers(name, 2, default, rule, "a range [min, max]")
        if name in self.data and (pair[0] >= pair[1] if strict else pair[0] > pair[1]):
            order = "min < max" if strict else "min <= max"
            raise self.error(name, f"a range [min, max] with {order}", self.data[name])
        return pair

    def table(self, name: str, required: bool = False, expected: str = "a table") -> Table | None:
        """The sub-table under `name`, None when absent and not required."""
        if name not in self.data and not required:
            self.read.add(name)
            return None
        item = self.raw(name, expected=expected)
        if not isinstance(item, dict):
            raise self.error(name, expected, item)
        return Table(self.file, self.path(name), item)

    def tables(self, name: str) -> list[Table]:
        """The array of tables under `name`, each keyed ``name[i]``; [] when absent."""
        item = self.raw(name, [])
        if not isinstance(item, list):
            raise self.error(name, "an array of tables", item)
        out = []
        for i, element in enumerate(item):
            if not isinstance(element, dict):
                raise self.error(f"{name}[{i}]", "a table", element)
            out.append(Table(self.file, f"{self.path(name)}[{i}]", element))
        return out

    def done(self) -> None:
        """Fail on the first key that was not read (a misspelling, usually)."""
        for name in self.data:
            if name not in self.read:
                known = sorted(self.read)
                close = difflib.get_close_matches(name, known, n=1)
                if close:
                    expected = f"a known key (did you mean '{close[0]}'?)"
                else:
                    expected = "one of " + ", ".join(known) if known else "no keys here"
                raise ScenarioError(self.file, self.path(name), expected, "an unknown key")

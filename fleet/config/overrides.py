"""``--set KEY=VALUE`` overrides, applied to the raw TOML table before it is validated."""

from __future__ import annotations

import re
import tomllib
from typing import Any

from fleet.config.tables import ScenarioError, show

__all__ = ["apply"]

_PART = re.compile(r"([A-Za-z0-9_-]+)((?:\[[^\[\]]+\])*)")


def _steps(key: str, item: str, file: str) -> list[str | int]:
    """The path of a dotted key: names, ``[i]`` indices and ``[id]`` element ids."""
    steps: list[str | int] = []
    for part in key.split("."):
        match = _PART.fullmatch(part)
        if match is None:
            raise ScenarioError(file, key, "a dotted key such as vessels[1].slot.distance", show(item))
        steps.append(match.group(1))
        for index in re.findall(r"\[([^\[\]]+)\]", match.group(2)):
            steps.append(int(index) if index.strip().lstrip("-").isdigit() else index.strip())
    return steps


def _parse(text: str) -> object:
    """The TOML value `text` spells, or `text` itself as a string when it spells none."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return parsed["v"] if set(parsed) == {"v"} else text


def apply(raw: dict[str, Any], item: str, file: str) -> None:
    """Apply one ``KEY=VALUE`` (dotted KEY, ``name[i]`` or ``name[id]`` into arrays) to `raw`."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(file, key or item, "an override KEY=VALUE such as controller.horizon=10", show(item))
    steps = _steps(key, item, file)
    value = _parse(text.strip())
    node: Any = raw
    for step, following in zip(steps, [*steps[1:], None], strict=True):
        last = following is None
        if isinstance(step, int):
            if not isinstance(node, list) or not -len(node) <= step < len(node):
                raise ScenarioError(file, key, f"an index into an existing array (at [{step}])", show(item))
            if last:
                node[step] = value
            else:
                node = node[step]
        elif isinstance(node, list):
            found = [x for x in node if isinstance(x, dict) and x.get("id") == step]
            if not found or last:
                raise ScenarioError(file, key, f"an element with id = '{step}'", show(item))
            node = found[0]
        elif isinstance(node, dict):
            if last:
                node[step] = value
            else:
                node = node.setdefault(step, {} if isinstance(following, str) else [])
        else:
            raise ScenarioError(file, key, f"a table or array before '{step}'", show(item))

"""Bad input: each fails with a one-line message naming the file, the dotted key and what was expected."""

from __future__ import annotations

import pickle
from collections.abc import Callable
from pathlib import Path

import pytest

from fleet.config.scenario import ScenarioError, load, loads
from tests.unit.config.bad_cases import BAD
from tests.unit.config.cases import BASE, edit


@pytest.mark.parametrize(("text", "key", "files"), [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_a_bad_scenario_fails_naming_file_and_key(tmp_path: Path, text: str, key: str, files: dict[str, bytes]) -> None:
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    path = tmp_path / "case.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load(path)
    err = info.value
    message = str(err)
    assert "\n" not in message
    assert err.file == str(path)
    assert err.key == key
    assert message.startswith(f"{path}: {key}: expected " if key else f"{path}: expected ")


@pytest.mark.parametrize(
    ("write", "expected"),
    [
        (lambda p: None, "an existing scenario file"),
        (lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00"), "a UTF-8 text file"),
        (lambda p: p.write_bytes(b'[run]\nname = "a\x00b"\n'), "a UTF-8 text file"),
        (lambda p: p.mkdir(), "a scenario file"),
    ],
    ids=["missing", "binary", "nul byte", "directory"],
)
def test_an_unreadable_file_fails_naming_the_file(tmp_path: Path, write: Callable[[Path], object], expected: str) -> None:
    path = tmp_path / "case.toml"
    write(path)
    with pytest.raises(ScenarioError) as info:
        load(path)
    assert (info.value.file, info.value.key, info.value.expected) == (str(path), "", expected)
    assert "\n" not in str(info.value)


def test_the_message_reads_like_the_spec() -> None:
    text = edit("distance = 120.0, angle_deg = 55.0", "distance = -5, angle_deg = 55.0")
    with pytest.raises(ScenarioError) as info:
        loads(text, source="scenarios/x.toml")
    assert str(info.value) == "scenarios/x.toml: vessels[1].slot.distance: expected a number > 0, got -5"


def test_messages_name_the_detail_a_user_needs(tmp_path: Path) -> None:
    def message(text: str, files: dict[str, bytes] | None = None) -> str:
        for name, data in (files or {}).items():
            (tmp_path / name).write_bytes(data)
        (tmp_path / "s.toml").write_text(text)
        with pytest.raises(ScenarioError) as info:
            load(tmp_path / "s.toml")
        return str(info.value)

    assert "did you mean 'heading_deg'" in message(edit("goal = [0.0, 1500.0]", "goal = [0.0, 1500.0]\nheading = 9"))
    assert "nowhere.csv" in message(BASE + '[map]\ncircles = "nowhere.csv"\n')
    assert "bad.csv:3" in message(BASE + '[map]\ncircles = "bad.csv"\n', {"bad.csv": b"#\n1, 2, 3\nx\n"})
    assert f"line {BASE.count(chr(10)) + 1}," in message(BASE + "[run\n")
    assert "[[vessels]]" in message("")


def test_a_scenario_error_survives_pickling() -> None:
    err = ScenarioError("f.toml", "run.seed", "an integer >= 0", "-1")
    assert str(pickle.loads(pickle.dumps(err))) == str(err)

"""`fleet.tools.fingerprint`: the code fingerprint of a sweep's cells follows content, not paths."""

from __future__ import annotations

import shutil
from pathlib import Path

from fleet.tools.fingerprint import code_version, fingerprint, package_roots

ROOT = Path(__file__).resolve().parents[2]


def tree(base: Path, files: dict[str, str]) -> list[Path]:
    """Write files (path relative to base -> text); the top folders, as fingerprint roots."""
    for rel, text in files.items():
        (base / rel).parent.mkdir(parents=True, exist_ok=True)
        (base / rel).write_text(text)
    return sorted({base / Path(rel).parts[0] for rel in files})


FILES = {
    "pkg/__init__.py": "",
    "pkg/model.py": "def step(x):\n    return x + 1\n",
    "pkg/sub/cost.py": "W = 2.0\n",
    "other/node.py": "from pkg.model import step\n",
}


def test_moving_or_renaming_a_file_keeps_the_fingerprint(tmp_path):
    before = fingerprint(tree(tmp_path / "a", FILES))
    moved = dict(FILES)
    moved["other/deep/costs_renamed.py"] = moved.pop("pkg/sub/cost.py")  # another folder, package and name
    moved["pkg/new/__init__.py"] = ""  # a new empty package file holds no code
    assert fingerprint(tree(tmp_path / "b", moved)) == before
    # the same tree elsewhere on disk, its roots in another order
    assert fingerprint(reversed(tree(tmp_path / "c" / "deeper", FILES))) == before


def test_changing_adding_or_deleting_code_changes_it(tmp_path):
    before = fingerprint(tree(tmp_path / "a", FILES))
    changed = dict(FILES, **{"pkg/sub/cost.py": "W = 2.5\n"})
    commented = dict(FILES, **{"pkg/model.py": FILES["pkg/model.py"] + "# a comment\n"})
    added = dict(FILES, **{"pkg/extra.py": "X = 1\n"})
    copied = dict(FILES, **{"pkg/copy.py": FILES["pkg/sub/cost.py"]})  # a second module with the same text counts
    deleted = {k: v for k, v in FILES.items() if k != "other/node.py"}
    prints = [fingerprint(tree(tmp_path / str(i), files)) for i, files in enumerate((changed, commented, added, copied, deleted))]
    assert before not in prints and len(set(prints)) == len(prints)


def test_the_project_fingerprint_does_not_depend_on_where_it_lives(tmp_path):
    roots = package_roots()
    assert [r.name for r in roots] == ["fleet", "vessel_agent", "world_sim"]
    assert code_version() == fingerprint(roots) and len(code_version()) == 16
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    copies = [Path(shutil.copytree(r, tmp_path / "elsewhere" / f"{r.name}-copy", ignore=ignore)) for r in roots]
    assert fingerprint(copies) == code_version()

"""The fingerprint of the code a run executes: `fleet sweep` writes it to every cell's code.txt.

sha256 over the source bytes of every module of `fleet`, `vessel_agent` and `world_sim`:
each file is hashed on its own, and the sorted digests are hashed together. No path, file
name or package name goes in, so the fingerprint is a function of the set of module
contents only. Changing any byte of any module (code, comment, blank line) changes it,
and so does adding or deleting a module.

Moving a file, to another folder or another of the three packages, leaves it as it was. A
pure rename (a file's name changes, no byte of any file does) leaves it as it was too, on
purpose: what a run computes depends on the code, not on where it is kept. A rename the
code follows changes the importers' ``import`` lines, and with them the fingerprint.

Empty (or blank) files are left out: they hold no code, and moving modules into a new
folder adds such an ``__init__.py``. Every other module counts, the offline tools
(`fleet.tools.sweep`, `report`, `cli`) too: leaving some out would take a list of file
names, the very thing the fingerprint must not depend on. So editing them marks finished
cells as "run with other code" (a warning; a finished cell is still reused).
"""

from __future__ import annotations

import hashlib
import importlib.util
from collections.abc import Iterable
from pathlib import Path

PACKAGES = ("fleet", "vessel_agent", "world_sim")
DIGITS = 16  # hex digits kept: collisions are not a concern between a handful of versions


def fingerprint(roots: Iterable[Path]) -> str:
    """The fingerprint of every non-blank .py file under `roots` (each file counted once)."""
    files = {f.resolve() for root in roots for f in Path(root).rglob("*.py") if f.is_file()}
    sources = (f.read_bytes() for f in files)
    digests = sorted(hashlib.sha256(data).digest() for data in sources if data.strip())
    return hashlib.sha256(b"".join(digests)).hexdigest()[:DIGITS]


def package_roots(packages: Iterable[str] = PACKAGES) -> list[Path]:
    """The folders the packages are imported from (none for a package that is not found)."""
    roots: list[Path] = []
    for package in packages:
        spec = importlib.util.find_spec(package)
        roots += [Path(r) for r in (spec.submodule_search_locations or [])] if spec else []
    return roots


def code_version() -> str:
    """The fingerprint of the project's code as this interpreter imports it."""
    return fingerprint(package_roots())

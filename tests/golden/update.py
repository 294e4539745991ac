"""Recompute the golden hashes: `python -m tests.golden.update [SCENARIO ...]`.

Run it only when a change is meant to alter the controller or the plant, and say why in the
commit and in docs/changelog.md. Without arguments every pinned scenario is recomputed.
"""

import hashlib
import json
import sys
import tempfile
from pathlib import Path

from fleet.config import scenario as scenario_io
from fleet.tools.launcher import run_memory

ROOT = Path(__file__).resolve().parents[2]
HASHES = Path(__file__).with_name("hashes.json")


def timeseries_sha256(name: str) -> str:
    """SHA-256 of the timeseries.csv of one shipped scenario run in lockstep on the memory bus."""
    with tempfile.TemporaryDirectory() as tmp:
        run_memory(scenario_io.load(ROOT / "scenarios" / f"{name}.toml"), Path(tmp))
        return hashlib.sha256((Path(tmp) / "timeseries.csv").read_bytes()).hexdigest()


def main(names: list[str]) -> None:
    pinned = json.loads(HASHES.read_text()) if HASHES.exists() else {}
    shipped = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    for name in names or shipped:
        pinned[name] = timeseries_sha256(name)
        print(f"{name}: {pinned[name]}", flush=True)
    HASHES.write_text(json.dumps(dict(sorted(pinned.items())), indent=2) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])

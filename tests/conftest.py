"""Scenario runs shared by the outcome tests: each scenario runs once per session.

Under pytest-xdist (`make test` runs the tests the wall clock does not pace on one worker per
core) the workers share one cache on disk: the first to ask for a run makes it under a file lock,
the others wait on that lock and read its metrics.json (fleet-30 runs once, not per worker).
"""

import fcntl
import hashlib
import json
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from fleet.config import scenario as scenario_io
from fleet.tools.launcher import run_memory

ROOT = Path(__file__).resolve().parents[1]

# Property tests judge the code, not the machine: on a shared 2-core runner, generating
# inputs or running one example can take seconds, which Hypothesis would report as a
# failure (seen: test_writer's round trip at load 40). Examples and shrinking are unchanged.
settings.register_profile("fleet", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("fleet")
_CACHE: dict[tuple[str, tuple[str, ...]], tuple[dict, Path]] = {}


@pytest.fixture(scope="session")
def run_scenario(tmp_path_factory):
    """Run a shipped scenario over the in-memory bus (cached): (metrics, run directory).
    `name` may name a subfolder's scenario (`"untuned/head-on-traffic"`)."""

    base = tmp_path_factory.getbasetemp()
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "scenario-runs"
    shared.mkdir(exist_ok=True)

    def run(name: str, *overrides: str) -> tuple[dict, Path]:
        key = (name, overrides)
        if key not in _CACHE:
            digest = hashlib.sha256(json.dumps(key).encode()).hexdigest()[:12]
            out = shared / f"{name.replace('/', '-')}-{digest}"
            with open(shared / f"{out.name}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # held while another worker makes this run
                done = out / "metrics.json"
                if not (out / ".complete").exists():
                    sc = scenario_io.load(ROOT / "scenarios" / f"{name}.toml", overrides)
                    run_memory(sc, out)
                    (out / ".complete").touch()
                _CACHE[key] = (json.loads(done.read_text()), out)
        return _CACHE[key]

    return run

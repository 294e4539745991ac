"""Scenario runs shared by the outcome tests: each scenario runs once per session."""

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
    """Run a shipped scenario over the in-memory bus (cached): (metrics, run directory)."""

    def run(name: str, *overrides: str) -> tuple[dict, Path]:
        key = (name, overrides)
        if key not in _CACHE:
            sc = scenario_io.load(ROOT / "scenarios" / f"{name}.toml", overrides)
            out = tmp_path_factory.mktemp(name)
            _CACHE[key] = (run_memory(sc, out), out)
        return _CACHE[key]

    return run

"""The numerical core imports nothing but numpy and the standard library (ARCHITECTURE.md).

numba is the one exception, and only through `fleet.kernels`, which falls back to the numpy
reference when numba is missing; this test runs the core with numba switched off too.
"""

import subprocess
import sys

CORE = [
    "fleet.params",
    "fleet.model",
    "fleet.geometry",
    "fleet.metrics",
    "vessel_agent.control_set",
    "vessel_agent.cost",
    "vessel_agent.cas",
    "vessel_agent.formation",
    "vessel_agent.pilot",
    "world_sim.obstacles",
    "world_sim.plant",
    "world_sim.world",
]
MIDDLEWARE = ("zenoh", "rerun", "msgpack", "matplotlib")


def imported_by(modules: list[str], env_extra: dict[str, str]) -> set[str]:
    code = "import sys\n" + "".join(f"import {m}\n" for m in modules) + "print('\\n'.join(sorted(sys.modules)))"
    env = {"PATH": "/usr/bin:/bin"} | env_extra
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    return {m.split(".")[0] for m in out.stdout.split()}


def test_core_imports_no_middleware():
    top = imported_by(CORE, {})
    assert not top & set(MIDDLEWARE), top & set(MIDDLEWARE)


def test_core_runs_without_numba():
    top = imported_by(CORE, {"FLEET_NO_NUMBA": "1"})
    assert "numba" not in top
    assert not top & set(MIDDLEWARE)

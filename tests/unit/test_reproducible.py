"""Every process of a run loads numpy with its AVX-512 loops off (`fleet/__init__.py`,
docs/architecture.md, "Reproducible numbers"): the same scenario, the same bytes on any
x86-64 machine. Checked at the moment numpy is first imported by each entry point."""

import os
import subprocess
import sys
import tomllib

import pytest

from ..conftest import ROOT


def entry_points() -> list[str]:
    """Every module a process starts in: the console scripts of pyproject.toml and every
    module of the three packages that runs as `python -m` (a `__main__` guard or file)."""
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    found = {target.partition(":")[0] for target in scripts.values()}
    for package in ("fleet", "vessel_agent", "world_sim"):
        for path in (ROOT / package).rglob("*.py"):
            if path.name == "__main__.py" or 'if __name__ == "__main__"' in path.read_text():
                found.add(".".join(path.relative_to(ROOT).with_suffix("").parts))
    return sorted(found)


ENTRY_POINTS = entry_points()

WATCH = """
import os, sys
class Watch:
    def find_spec(self, name, path=None, target=None):
        if name == "numpy":
            print("at numpy:", os.environ.get("NPY_DISABLE_CPU_FEATURES", "<unset>"))
            sys.meta_path.remove(self)
        return None
sys.meta_path.insert(0, Watch())
import importlib
importlib.import_module(sys.argv[1])
if "numpy" not in sys.modules:  # loaded later, on first use: after fleet set the variable
    print("at numpy:", os.environ.get("NPY_DISABLE_CPU_FEATURES", "<unset>"))
"""


@pytest.mark.parametrize("module", ENTRY_POINTS)
def test_numpy_loads_with_avx512_loops_off(module):
    env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
    out = subprocess.run([sys.executable, "-c", WATCH, module], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    line = next(line for line in out.stdout.splitlines() if line.startswith("at numpy:"))
    assert "X86_V4" in line.split() and "AVX512F" in line.split(), line


def test_a_setting_in_the_environment_wins():
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES="X86_V3")
    code = "import fleet, os; print(os.environ['NPY_DISABLE_CPU_FEATURES'])"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "X86_V3"

"""The launcher's look at numba's cache (`kernels.cache_is_warm`) and its start-up budget."""

from fleet.config import scenario as scenario_io
from fleet.core import kernels
from fleet.tools import launcher

from ..conftest import ROOT


def test_the_cache_is_warm_once_the_launcher_has_compiled_and_never_for_a_kernel_it_lacks(monkeypatch):
    assert kernels.AVAILABLE, f"the numba path is off ({kernels.REASON}); numba is a declared dependency"
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    launcher.warm_kernels(scenario_io.load(ROOT / "scenarios" / "paper-test-1.toml"))
    assert kernels.cache_is_warm()
    assert not kernels.cache_is_warm(("no_such_kernel",))
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/elsewhere")
    assert not kernels.cache_is_warm()  # moved: unknown, so compile first


def test_the_start_up_budget_grows_with_the_fleet():
    assert launcher.startup_budget(3) == launcher.startup_budget(10) == 60.0
    assert launcher.startup_budget(30) == 100.0
    assert launcher.startup_budget(100) == 240.0

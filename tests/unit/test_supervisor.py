"""The launcher's reading of a node's exit while the run starts: whose doing was it?"""

from __future__ import annotations

import signal
import sys

import pytest

from fleet.tools.supervisor import Child, Supervisor, ended


def exited(tmp_path, signum: int | None = None, code: int = 0) -> Child:
    """An agent child that has already ended: by `signum`, or with exit status `code`."""
    body = f"import os, signal; os.kill(os.getpid(), {int(signum)})" if signum else f"raise SystemExit({code})"
    ch = Child("vessel-agent:follower2", [sys.executable, "-c", body])
    ch.start({}, tmp_path)
    ch.proc.wait(timeout=30)
    return ch


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_an_agent_killed_from_outside_at_start_up_is_left_to_the_simulator(tmp_path, signum):
    """The clock may have started without this session hearing it yet: then the agent is
    lost to the run (the simulator's `agent_lost`), never a crash of the start."""
    ch = exited(tmp_path, signum=signum)
    Supervisor([ch], {}, tmp_path, {}).check(during_startup=True)  # no raise
    assert ended(ch) == f" (killed by signal {int(signum)})"


@pytest.mark.parametrize("signum", [signal.SIGSEGV, signal.SIGABRT])
def test_an_agent_that_dies_of_its_own_fault_at_start_up_is_a_crash(tmp_path, signum):
    ch = exited(tmp_path, signum=signum)
    with pytest.raises(RuntimeError, match=rf"vessel-agent:follower2 crashed \(exit status -{int(signum)}\)"):
        Supervisor([ch], {}, tmp_path, {}).check(during_startup=True)


def test_an_agent_error_exit_is_a_crash_at_any_time(tmp_path):
    ch = exited(tmp_path, code=3)
    for during_startup in (True, False):
        with pytest.raises(RuntimeError, match="crashed"):
            Supervisor([ch], {}, tmp_path, {}).check(during_startup=during_startup)


def test_a_start_that_never_completes_names_the_killed_node(tmp_path):
    ch = exited(tmp_path, signum=signal.SIGKILL)
    sup = Supervisor([ch], {}, tmp_path, {})
    key = "fleet/run/alive/agent/follower2"
    with pytest.raises(RuntimeError, match=r"did not come up within 0 s: follower2 \(killed by signal 9\)"):
        sup.wait_up(set(), {key: ch}, timeout=0.0)

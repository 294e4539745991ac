"""`fleet sweep --cluster`: the cells on a Dask distributed cluster give the local pool's table.

Dask distributed is the `cluster` extra, which `make install` installs: these tests fail
rather than skip without it.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from fleet.tools import sweep, sweep_cluster
from fleet.wire.zenoh_bus import free_port

ROOT = Path(__file__).resolve().parents[2]
TEST_ONE = ROOT / "scenarios" / "paper-test-1.toml"
SHORT = "run.duration=20"  # 20 s of Test one: reports, obstacles and the formation error, no goal


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


def without_wall_time(table: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in table]


@pytest.fixture(scope="module")
def pool(tmp_path_factory) -> Path:
    """2 seeds x loss 0 x latency 0 on the local pool: the reference."""
    out = tmp_path_factory.mktemp("pool")
    sweep.sweep(TEST_ONE, [0.0], [0.0], 2, out, workers=2, overrides=(SHORT,))
    return out


def test_a_local_cluster_writes_the_pool_rows(pool, tmp_path, capsys):
    out = tmp_path / "cluster"
    code = sweep.main([str(TEST_ONE), "--seeds", "2", "--set", SHORT, "--out", str(out), "--cluster", "local:2"])
    assert code == 0
    assert "2 workers on cluster local:2" in capsys.readouterr().out
    table, reference = rows(out), rows(pool)
    assert len(table) == 2 and all(r["error"] == "" for r in table)
    assert without_wall_time(table) == without_wall_time(reference)
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["cluster"] == "local:2" and meta["workers"] == 2 and meta["ran"] == 2 and meta["failed"] == 0
    assert json.loads((pool / "sweep.json").read_text())["cluster"] is None
    for cell in ("loss=0_latency=0_seed=7", "loss=0_latency=0_seed=8"):
        # the files the workers wrote came back byte for byte: the same run as the pool's
        for name in ("timeseries.csv", "scenario.toml", "code.txt"):
            assert (out / "cells" / cell / name).read_bytes() == (pool / "cells" / cell / name).read_bytes(), (cell, name)
        assert (out / "cells" / cell / "code.txt").read_text().strip() == sweep.code_version()
    assert sorted(p.name for p in (out / "cells").iterdir()) == ["loss=0_latency=0_seed=7", "loss=0_latency=0_seed=8"]


@pytest.fixture
def scheduler():
    """A scheduler with one worker process, reached by its address as a remote one would be."""
    import distributed

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=":0") as cluster:
        yield cluster.scheduler_address


def test_a_scheduler_address_fails_retries_and_resumes_as_the_pool_does(scheduler, tmp_path):
    # a cell killed by its timeout on the worker is recorded as failed, its error kept
    sweep.sweep(TEST_ONE, [0.0], [0.0], 1, tmp_path, overrides=("run.duration=5",), timeout=0.01, cluster=scheduler)
    (row,) = rows(tmp_path)
    assert row["error"] == "timed out after 0.01 s" and row["collisions"] == ""
    failed = tmp_path / "cells" / "loss=0_latency=0_seed=7.failed"
    assert (failed / "error.txt").read_text().startswith("timed out after 0.01 s")
    # the next call runs it again, and it completes
    sweep.sweep(TEST_ONE, [0.0], [0.0], 1, tmp_path, overrides=("run.duration=5",), cluster=scheduler)
    (row,) = rows(tmp_path)
    assert row["error"] == "" and float(row["sim_time"]) == 5.0
    assert not failed.exists() and not (tmp_path / "cells" / "loss=0_latency=0_seed=7.partial").exists()
    done = tmp_path / "cells" / "loss=0_latency=0_seed=7" / "metrics.json"
    before = done.stat().st_mtime_ns
    # and a finished cell is never sent again
    sweep.sweep(TEST_ONE, [0.0], [0.0], 1, tmp_path, overrides=("run.duration=5",), cluster=scheduler)
    meta = json.loads((tmp_path / "sweep.json").read_text())
    assert meta["ran"] == 0 and meta["reused"] == 1 and meta["cluster"] == scheduler and meta["workers"] == 1
    assert done.stat().st_mtime_ns == before
    assert [h["ran"] for h in meta["history"]] == [1, 1, 0]


@pytest.mark.parametrize("value", ["local:0", "local:-1", "garbage", "tcp://", "host:99999", "UNREACHABLE"])
def test_a_bad_cluster_is_one_line_and_exit_2(value, tmp_path, capsys):
    if value == "UNREACHABLE":
        value = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    out = tmp_path / "out"
    code = sweep.main([str(TEST_ONE), "--out", str(out), "--cluster", value, "--cluster-timeout", "1"])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fleet: --cluster {value}: ") and "Traceback" not in err, err
    assert not (out / "cells").exists()  # nothing ran, nothing was made


def test_workers_and_cluster_together_are_refused(tmp_path):
    with pytest.raises(sweep.SweepError, match="--workers: not with --cluster"):
        sweep.sweep(TEST_ONE, [0.0], [0.0], 1, tmp_path, workers=1, cluster="local:1")


def test_addresses_are_read_as_dask_reads_them():
    assert sweep_cluster.parse("local:3") == sweep_cluster.ClusterSpec("local:3", local=3)
    assert sweep_cluster.parse("tcp://10.0.0.5:8786").address == "tcp://10.0.0.5:8786"
    assert sweep_cluster.parse("sched.example:8786").address == "tcp://sched.example:8786"
    assert sweep_cluster.parse("tls://[::1]:8786").address == "tls://[::1]:8786"

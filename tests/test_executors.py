"""Where batches run (replication.engine.executors): local workers die with their parent; a Dask cluster gives the same tables."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest
from helpers import tiny_config

from replication.engine.cache import Cache
from replication.engine.executors import Executor, LocalExecutor, available_cores, make_executor, run_all
from replication.engine.pipeline import Pipeline
from replication.experiments.results import METHODS
from replication.studies import STAGES

ROOT = Path(__file__).resolve().parents[1]

PARENT = textwrap.dedent("""
    import sys, time
    from replication.engine.executors import LocalExecutor
    pool = LocalExecutor(2, oversubscribe=True)
    results = pool.map(time.sleep, [(600,)] * 4)
    print("ready", flush=True)
    next(results)
""")


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").exists(), reason="reads the process table from /proc (Linux)")
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_killing_the_parent_leaves_no_worker_alive(how):
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert parent.stdout.readline().strip() == "ready"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            workers = [pid for pid in _children(parent.pid) if "spawn_main" in _cmdline(pid)]
            if len(workers) == 2:
                break
            time.sleep(0.2)
        assert len(workers) == 2, "the pool did not start its two workers"
        workers = _children(parent.pid)  # the workers and any helper process of the pool
        os.kill(parent.pid, how)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(_alive(pid) for pid in workers):
            time.sleep(0.1)
        assert not [pid for pid in workers if _alive(pid)], f"processes still alive 5 s after {how.name}"
    finally:
        parent.kill()


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def test_jobs_beyond_the_cores_are_refused_unless_asked():
    cores = available_cores()
    with pytest.raises(ValueError, match=rf"--jobs={cores * 250}.*{cores} cores.*--oversubscribe"):
        make_executor(cores * 250)
    with pytest.raises(ValueError, match="--jobs=0"):
        make_executor(0)
    assert LocalExecutor(cores + 1, oversubscribe=True).workers == cores + 1
    assert isinstance(make_executor(1), Executor) and not isinstance(make_executor(1), LocalExecutor)


def test_a_pool_returns_every_result_in_order():
    with LocalExecutor(2, oversubscribe=True) as pool:
        assert run_all(pool, pow, [(2, k) for k in range(10)]) == [2**k for k in range(10)]


def _sweep_table(executor, cache_dir) -> pd.DataFrame:
    with executor:
        sweep = Pipeline(tiny_config(), STAGES, Cache(cache_dir), executor).result("sweep")
    return sweep.table().drop(columns=["seconds"])


@pytest.mark.slow
def test_a_local_dask_cluster_gives_the_local_pools_tables(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    from replication.engine.executors import DaskExecutor

    local = _sweep_table(LocalExecutor(2, oversubscribe=True), tmp_path / "local")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        remote = _sweep_table(DaskExecutor(cluster.scheduler_address), tmp_path / "dask")
    pd.testing.assert_frame_equal(local, remote)
    assert len(list((tmp_path / "dask" / "view-run").glob("*.npz"))) == len(remote) // len(METHODS)  # filed here, one per run

"""Where batches run (replication.engine.executors): local workers die with their parent; a Dask cluster gives the same tables."""

import http.server
import math
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from helpers import tiny_config

from replication.engine import executors
from replication.engine.cache import Cache
from replication.engine.executors import Executor, ExecutorError, LocalExecutor, available_cores, make_executor, run_all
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


# Nothing waits for ever: a silent scheduler, a call that never ends, a worker that dies.

@pytest.fixture
def silent_server(request):
    """A local TCP server that never answers as a Dask scheduler: ``tcp://127.0.0.1:PORT``."""
    kind = request.param
    if kind == "http":
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        yield f"tcp://127.0.0.1:{server.server_address[1]}"
        server.shutdown()
        server.server_close()
        return
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    accepted = []
    if kind == "accepts":  # takes every connection and sends nothing
        threading.Thread(target=lambda: accepted.extend(iter(listener.accept, None)), daemon=True).start()
    yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    listener.close()


@pytest.mark.parametrize("silent_server", ["listens", "accepts", "http"], indirect=True)
def test_a_server_that_never_answers_is_refused_within_the_bound(silent_server, monkeypatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setattr(executors, "HANDSHAKE_TIMEOUT_S", 2)
    start = time.monotonic()
    with pytest.raises(ValueError) as info:
        executors.DaskExecutor(silent_server)
    assert time.monotonic() - start < 2 + 2
    assert str(info.value).startswith(f"--scheduler={silent_server!r}: no Dask scheduler answered within 2 s (")
    assert "\n" not in str(info.value)


SILENT = textwrap.dedent("""
    import socket
    from replication.engine import executors
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    executors.HANDSHAKE_TIMEOUT_S = 3
    executors.DaskExecutor(f"tcp://127.0.0.1:{listener.getsockname()[1]}")
""")


def test_a_process_refused_by_a_silent_server_exits_at_once():
    pytest.importorskip("dask.distributed")
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", SILENT], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert time.monotonic() - start < 25, "the process lingered after the ValueError"
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1].startswith("ValueError: --scheduler='tcp://127.0.0.1:")


@pytest.mark.parametrize("value", [0, -1, math.nan, math.inf, "x", None, True])
def test_a_task_timeout_must_be_a_positive_finite_number(value):
    for make in (lambda: make_executor(2, None, True, task_timeout=value),
                 lambda: LocalExecutor(2, True, task_timeout=value),
                 lambda: make_executor(1, "tcp://127.0.0.1:9", task_timeout=value)):
        with pytest.raises(ValueError, match=r"^--task-timeout=.* is not allowed: expected a positive finite"):
            make()
    assert LocalExecutor(2, True, task_timeout="2.5").task_timeout == 2.5


def _die_or_sleep(index: int) -> int:
    """The first call kills its worker process; the others run for ten minutes."""
    if index == 0:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(600)
    return index


def test_a_local_worker_killed_mid_call_ends_the_batch_in_one_line():
    start = time.monotonic()
    with pytest.raises(ExecutorError) as info, LocalExecutor(2, oversubscribe=True) as pool:
        run_all(pool, _die_or_sleep, [(k,) for k in range(3)])
    assert str(info.value) == ("a worker process of the local pool died (exit code -9) while running a call; "
                               "rerun: every finished result is in the cache")
    assert time.monotonic() - start < 30, "closing the pool waited for the calls still running"


@pytest.fixture
def dask_cluster():
    """A scheduler in this process and one worker process (no nanny to restart it): (address, worker)."""
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", cluster.scheduler_address,
                                   "--no-nanny", "--nthreads", "1", "--no-dashboard"], cwd=ROOT,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 60
            while not cluster.scheduler.workers and time.monotonic() < deadline:
                time.sleep(0.1)
            assert cluster.scheduler.workers, "the Dask worker did not start"
            yield cluster.scheduler_address, worker
        finally:
            worker.kill()
            worker.wait()


@pytest.mark.parametrize("where", ["local", "dask"])
def test_a_call_that_never_finishes_ends_the_batch(where, request):
    if where == "dask":
        address, _ = request.getfixturevalue("dask_cluster")
        executor = executors.DaskExecutor(address, task_timeout=2)
    else:
        executor = make_executor(2, None, True, task_timeout=2)
    start = time.monotonic()
    with pytest.raises(ExecutorError) as info, executor:
        run_all(executor, time.sleep, [(600,), (600,)])
    assert time.monotonic() - start < 20
    assert str(info.value).startswith(f"no call finished within 2 s on {executor.description}: 2 of 2 calls left")
    assert "\n" not in str(info.value)


def test_a_dask_cluster_without_workers_ends_the_batch(dask_cluster, monkeypatch):
    address, worker = dask_cluster
    monkeypatch.setattr(executors, "WORKER_LOSS_GRACE_S", 2)
    with executors.DaskExecutor(address) as executor:
        threading.Timer(1.0, worker.kill).start()
        start = time.monotonic()
        with pytest.raises(ExecutorError) as info:
            run_all(executor, time.sleep, [(600,), (600,)])
    assert time.monotonic() - start < 15
    assert str(info.value).startswith(f"the Dask cluster at {address} has had no workers for ")
    assert "with 2 of 2 calls left" in str(info.value)

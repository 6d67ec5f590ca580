"""Where batches of stage computations run: in this process, in a local process pool, or on a Dask cluster.

One interface (:class:`Executor`): ``map(fn, args)`` yields ``(index, result)``
as each call finishes, so the pipeline can store every result the moment it
arrives.  The functions are pure (inputs in, result out) and never touch the
cache, so a cluster needs no shared file system: results come back to this
process, which files them.

The local pool starts at most as many workers as there are calls, and never
more than this machine's cores unless asked (``oversubscribe``).  Its workers
die with their parent: each asks the kernel to kill it when the parent dies
(``PR_SET_PDEATHSIG`` on Linux) and also watches its parent's pid, so neither
``kill -9`` nor SIGTERM of the pipeline leaves a worker behind.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from replication.engine.signals import ignore_signals, raise_if_stopped

_PR_SET_PDEATHSIG = 1
#: With ``oversubscribe``, at most this many workers per core.
MAX_OVERSUBSCRIPTION = 8


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity, which containers restrict)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class Executor:
    """Runs ``fn(*args)`` for each args tuple; :meth:`map` yields ``(index, result)`` in completion order."""

    workers = 1
    description = "this process"

    def map(self, fn: Callable[..., Any], args: list[tuple]) -> Iterator[tuple[int, Any]]:
        for index, call in enumerate(args):
            raise_if_stopped()
            yield index, fn(*call)

    def close(self) -> None:
        pass

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalExecutor(Executor):
    """A pool of ``workers`` spawned processes that die with their parent; calls run here when only one is left."""

    def __init__(self, workers: int, oversubscribe: bool = False):
        cores = available_cores()
        if not isinstance(workers, int) or workers < 1:
            raise ValueError(f"--jobs={workers!r} is not allowed: expected an integer >= 1")
        if workers > cores and not oversubscribe:
            raise ValueError(f"--jobs={workers} is more than this machine's {cores} cores: use at most {cores}, "
                             "or pass --oversubscribe to start that many workers anyway")
        if workers > MAX_OVERSUBSCRIPTION * cores:
            raise ValueError(f"--jobs={workers} is not allowed: expected at most {MAX_OVERSUBSCRIPTION} x {cores} cores "
                             f"= {MAX_OVERSUBSCRIPTION * cores} workers, even with --oversubscribe")
        self.workers = workers
        self.description = f"a local pool of up to {workers} processes"
        self._pool: ProcessPoolExecutor | None = None

    def _ensure_pool(self, calls: int) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=min(self.workers, calls),
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_die_with_parent, initargs=(os.getpid(),))
        return self._pool

    def map(self, fn: Callable[..., Any], args: list[tuple]) -> Iterator[tuple[int, Any]]:
        if self.workers == 1 or len(args) <= 1:
            yield from super().map(fn, args)
            return
        pool = self._ensure_pool(len(args))
        futures = {pool.submit(fn, *call): index for index, call in enumerate(args)}
        try:
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED, timeout=1.0)
                raise_if_stopped()
                for future in done:
                    yield futures[future], future.result()
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __exit__(self, kind, *exc) -> None:
        if kind is not None and issubclass(kind, KeyboardInterrupt) and self._pool is not None:
            # stopped (Ctrl-C, SIGTERM, SIGHUP): do not wait for the running calls; the workers ignore the signals
            processes = list(self._pool._processes.values())
            for process in processes:
                process.kill()
            for process in processes:
                process.join(timeout=5)
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self.close()


def _die_with_parent(parent: int) -> None:
    """Worker initialiser: end this process as soon as ``parent`` is gone, however it ended; leave SIGINT, SIGTERM
    and SIGHUP to the parent, which kills the pool (a worker interrupted mid-call would print its own traceback)."""
    ignore_signals()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the watcher below still works
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="watch-parent").start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


class DaskExecutor(Executor):
    """The same calls on a Dask distributed cluster (``--scheduler tcp://HOST:PORT``)."""

    def __init__(self, address: str):
        try:
            from dask.distributed import Client
        except ImportError as error:
            raise ValueError(f"--scheduler={address!r} needs Dask distributed: "
                             "pip install 'view-estimation-replication[cluster]'") from error
        try:
            self._client = Client(address, timeout="20s")
        except (OSError, TimeoutError) as error:
            raise ValueError(f"--scheduler={address!r}: no Dask scheduler answers there ({error})") from error
        self.workers = max(len(self._client.scheduler_info().get("workers", {})), 1)
        self.description = f"the Dask cluster at {address} ({self.workers} workers)"
        self._check_arithmetic(address)

    def _check_arithmetic(self, address: str) -> None:
        """Refuse a cluster whose workers do not compute with the arithmetic pins (:mod:`replication.cpu`): their
        results would differ in the last bits from this machine's, and eq. (7) would amplify that."""
        from replication import cpu

        states = self._client.run(cpu.in_effect)
        unpinned = {worker: cpu.problems(state) for worker, state in states.items() if not state["pinned"]}
        if unpinned and not cpu.unpinned():
            self._client.close()
            worker, why = next(iter(unpinned.items()))
            raise ValueError(f"--scheduler={address!r}: {len(unpinned)} of {len(states)} Dask workers compute "
                             f"without the arithmetic pins ({worker}: {'; '.join(why)}), so their results would "
                             "differ in the last bits from another CPU's: start each worker with "
                             "eval \"$(python -m replication env)\" before 'dask worker'")

    def map(self, fn: Callable[..., Any], args: list[tuple]) -> Iterator[tuple[int, Any]]:
        from dask.distributed import as_completed

        futures = [self._client.submit(fn, *call, pure=False) for call in args]
        index = {future.key: i for i, future in enumerate(futures)}
        try:
            for future, result in as_completed(futures, with_results=True):
                raise_if_stopped()
                yield index[future.key], result
        finally:
            self._client.cancel(futures)

    def close(self) -> None:
        self._client.close()


def make_executor(jobs: int | None = None, scheduler: str | None = None, oversubscribe: bool = False) -> Executor:
    """A Dask executor when ``scheduler`` is given, else a local pool of ``jobs`` (default: every core)."""
    if scheduler:
        return DaskExecutor(scheduler)
    jobs = available_cores() if jobs is None else jobs
    return LocalExecutor(jobs, oversubscribe) if jobs != 1 else Executor()


def run_all(executor: Executor, fn: Callable[..., Any], args: Iterable[tuple]) -> list[Any]:
    """Every result, in the order of ``args``."""
    args = list(args)
    results: list[Any] = [None] * len(args)
    for index, result in executor.map(fn, args):
        results[index] = result
    return results

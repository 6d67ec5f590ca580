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

Nothing waits for ever: connecting to a scheduler takes at most :data:`HANDSHAKE_TIMEOUT_S`, a batch ends with
:class:`ExecutorError` when no call finishes for ``task_timeout`` seconds (:data:`TASK_TIMEOUT_S`), when a local
worker process dies, or when a Dask cluster has had no workers for :data:`WORKER_LOSS_GRACE_S`.  Every finished
result has been yielded (and filed) by then, so a rerun starts where the batch stopped.
"""

from __future__ import annotations

import asyncio
import ctypes
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from replication.engine.signals import ignore_signals, raise_if_stopped

_PR_SET_PDEATHSIG = 1
#: With ``oversubscribe``, at most this many workers per core.
MAX_OVERSUBSCRIPTION = 8
#: Seconds a Dask scheduler has to answer the connection and its first request.
HANDSHAKE_TIMEOUT_S = 20
#: Default seconds a batch waits for its next call to finish before it gives up (``--task-timeout``).
TASK_TIMEOUT_S = 3600
#: Seconds a Dask cluster may have no workers, while calls wait, before the batch gives up.
WORKER_LOSS_GRACE_S = 30
#: How often (seconds) a waiting batch checks for signals, its deadline and the cluster's workers.
_POLL_S = 1.0


class ExecutorError(RuntimeError):
    """A batch that cannot finish (no call finished in time, a worker died, a cluster lost its workers); its str
    is one line for the user."""


def check_task_timeout(value: Any) -> float:
    """``value`` as seconds, or ValueError naming ``--task-timeout``: a positive finite number."""
    try:
        seconds = float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError):
        seconds = math.nan
    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"--task-timeout={value!r} is not allowed: expected a positive finite number of seconds "
                         f"(the default is {TASK_TIMEOUT_S})")
    return seconds


def _timed_out(seconds: float, left: int, total: int, where: str) -> ExecutorError:
    return ExecutorError(f"no call finished within {seconds:g} s on {where}: {left} of {total} calls left "
                         "(every finished result is in the cache; rerun, with a larger --task-timeout if calls "
                         "take that long)")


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
    #: whether the calls run in other processes (the build then draws its figures aside too)
    elsewhere = False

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

    def __init__(self, workers: int, oversubscribe: bool = False, task_timeout: float = TASK_TIMEOUT_S):
        self.task_timeout = check_task_timeout(task_timeout)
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
        self.elsewhere = workers > 1
        self._pool: ProcessPoolExecutor | None = None
        self._processes: list = []  # the pool's worker processes (multiprocessing.Process)
        self._abandoned = False  # a batch gave up: its calls may still run, so close() kills the workers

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
        self._processes = list((pool._processes or {}).values())
        finished = False
        try:
            pending = set(futures)
            last = time.monotonic()
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED, timeout=_POLL_S)
                raise_if_stopped()
                if done:
                    last = time.monotonic()
                elif time.monotonic() - last > self.task_timeout:
                    raise _timed_out(self.task_timeout, len(pending), len(futures), self.description)
                for future in done:
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        raise self._worker_died() from None
                    yield futures[future], result
            finished = True
        finally:
            for future in futures:
                future.cancel()
            if not finished:
                self._abandoned = True

    def _worker_died(self) -> ExecutorError:
        deadline = time.monotonic() + 2  # the pool's own thread may be reaping the dead worker just now
        while not (codes := [p.exitcode for p in self._processes if p.exitcode is not None]):
            if time.monotonic() > deadline:
                break
            time.sleep(0.05)
        code = f"exit code {codes[0]}" if codes else "exit code unknown"
        return ExecutorError(f"a worker process of the local pool died ({code}) while running a call; "
                             "rerun: every finished result is in the cache")

    def _kill_pool(self) -> None:
        """End the workers now, whatever they run (they ignore SIGINT, SIGTERM and SIGHUP)."""
        processes = list({id(p): p for p in [*self._processes, *(self._pool._processes or {}).values()]}.values())
        for process in processes:
            process.kill()
        for process in processes:
            process.join(timeout=5)

    def close(self) -> None:
        if self._pool is not None:
            if self._abandoned:  # calls of a batch that gave up may still run: do not wait for them
                self._kill_pool()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            self._processes = []
            self._abandoned = False

    def __exit__(self, kind, *exc) -> None:
        if kind is not None and issubclass(kind, KeyboardInterrupt):
            # stopped (Ctrl-C, SIGTERM, SIGHUP): do not wait for the running calls; the workers ignore the signals
            self._abandoned = True
        self.close()


def _die_with_parent(parent: int) -> None:
    """Worker initialiser: end this process as soon as ``parent`` is gone, however it ended; leave SIGINT, SIGTERM
    and SIGHUP to the parent, which kills the pool (a worker interrupted mid-call would print its own traceback)."""
    ignore_signals()
    killed_with_parent()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="watch-parent").start()


def killed_with_parent() -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (``PR_SET_PDEATHSIG``; Linux): a worker's
    initialiser, and the ``preexec_fn`` of a child process (the benchmark's builds)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: a worker's watcher still works
        pass


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


class DaskExecutor(Executor):
    """The same calls on a Dask distributed cluster (``--scheduler tcp://HOST:PORT``)."""

    elsewhere = True

    def __init__(self, address: str, task_timeout: float = TASK_TIMEOUT_S):
        self.task_timeout = check_task_timeout(task_timeout)
        try:
            from dask.distributed import Client
        except ImportError as error:
            raise ValueError(f"--scheduler={address!r} needs Dask distributed: "
                             "pip install 'view-estimation-replication[cluster]'") from error
        self.address = address
        _probe_scheduler(address)
        try:
            self._client = Client(address, timeout=f"{HANDSHAKE_TIMEOUT_S}s")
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
        from dask.distributed import wait as wait_for_any
        from distributed.client import FuturesCancelledError
        from distributed.scheduler import KilledWorker

        futures = [self._client.submit(fn, *call, pure=False) for call in args]
        index = {future.key: i for i, future in enumerate(futures)}
        try:
            pending = set(futures)
            last = time.monotonic()
            workerless_since: float | None = None
            while pending:
                try:
                    with self._client.as_current():
                        done, pending = wait_for_any(pending, timeout=_POLL_S, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    done = set()
                except FuturesCancelledError as error:
                    raise ExecutorError(f"the Dask cluster at {self.address} cancelled calls "
                                        f"({str(error).strip().splitlines()[0]}); "
                                        "rerun: every finished result is in the cache") from None
                raise_if_stopped()
                now = time.monotonic()
                if done:
                    last = now
                    done = list(done)
                    try:
                        results = self._client.gather(done)
                    except KilledWorker as error:
                        raise ExecutorError(f"the Dask cluster at {self.address} lost a worker each time it ran a "
                                            f"call ({error.task}); rerun: every finished result is in the cache") \
                            from None
                    for future, result in zip(done, results, strict=True):
                        yield index[future.key], result
                    continue
                if now - last > self.task_timeout:
                    raise _timed_out(self.task_timeout, len(pending), len(futures), self.description)
                if self._client.nthreads():
                    workerless_since = None
                elif workerless_since is None:
                    workerless_since = now
                elif now - workerless_since > WORKER_LOSS_GRACE_S:
                    raise ExecutorError(f"the Dask cluster at {self.address} has had no workers for "
                                        f"{now - workerless_since:.0f} s, with {len(pending)} of {len(futures)} "
                                        "calls left; start workers there and rerun: every finished result is in "
                                        "the cache")
        finally:
            self._client.cancel(futures)

    def close(self) -> None:
        self._client.close()


def _probe_scheduler(address: str) -> None:
    """Dask's own handshake and a first request, bounded by :data:`HANDSHAKE_TIMEOUT_S`, or ValueError.

    ``Client(address, timeout=...)`` bounds only the TCP connect: ``distributed.comm.connect`` then writes its
    handshake and reads the peer's with no timeout, so a listener that takes the connection and never answers
    (the kernel completes the TCP handshake for any listening socket; an HTTP server waits for a newline) leaves
    it waiting for ever.  Here the TCP connect (with Dask's retries) gets half the bound, the whole exchange the
    bound, and it all runs in a daemon thread with its own event loop, so nothing it leaves behind (a socket, a
    DNS look-up) can delay this process's exit."""
    from distributed.comm import connect
    from distributed.security import Security

    connected = threading.Event()

    async def probe() -> Any:
        comm = await connect(address, timeout=HANDSHAKE_TIMEOUT_S / 2, **Security().get_connection_args("client"))
        connected.set()
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    outcome: list = []

    def run() -> None:
        try:
            outcome.append(asyncio.run(asyncio.wait_for(probe(), HANDSHAKE_TIMEOUT_S)))
        except BaseException as error:  # reported in the calling thread
            outcome.append(error)

    thread = threading.Thread(target=run, daemon=True, name="probe-dask-scheduler")
    thread.start()
    thread.join(HANDSHAKE_TIMEOUT_S + 1)
    answer = outcome[0] if outcome else TimeoutError()
    if isinstance(answer, TimeoutError):
        why = ("something took the connection but sent no Dask handshake: is that the scheduler's port?"
               if not connected.is_set() else "it took the handshake but did not answer a request")
    elif isinstance(answer, BaseException):
        cause = answer.__cause__ or answer
        why = (f"nothing took the connection: {type(cause).__name__}: {cause}" if isinstance(answer, OSError) and
               not connected.is_set() else f"{type(answer).__name__}: {answer}").splitlines()[0]
    elif not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        kind = answer.get("type") if isinstance(answer, dict) else type(answer).__name__
        raise ValueError(f"--scheduler={address!r}: a Dask {kind} answers there, not a scheduler")
    else:
        return
    raise ValueError(f"--scheduler={address!r}: no Dask scheduler answered within {HANDSHAKE_TIMEOUT_S} s ({why})")


def make_executor(jobs: int | None = None, scheduler: str | None = None, oversubscribe: bool = False,
                  task_timeout: float = TASK_TIMEOUT_S) -> Executor:
    """A Dask executor when ``scheduler`` is given, else a local pool of ``jobs`` (default: every core); either
    gives up when no call finishes for ``task_timeout`` seconds."""
    task_timeout = check_task_timeout(task_timeout)
    if scheduler:
        return DaskExecutor(scheduler, task_timeout)
    jobs = available_cores() if jobs is None else jobs
    return LocalExecutor(jobs, oversubscribe, task_timeout) if jobs != 1 else Executor()


def run_all(executor: Executor, fn: Callable[..., Any], args: Iterable[tuple]) -> list[Any]:
    """Every result, in the order of ``args``."""
    args = list(args)
    results: list[Any] = [None] * len(args)
    for index, result in executor.map(fn, args):
        results[index] = result
    return results

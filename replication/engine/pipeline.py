"""The pipeline: a declared graph of stages, evaluated from the configuration to the report, caching in one place.

A :class:`Stage` names the configuration fields it reads, the stages it
needs, and a function.  Two kinds:

- a *cached* stage (``result`` set) is a pure computation, called once per
  parameter value (a seed, a :class:`~replication.experiments.results.RunSpec`): its
  function receives a :class:`~replication.config.ConfigView` of the fields
  it declares, the results of the stages it needs, and its parameters.  Its
  key hashes the values of those fields, its parameters, the keys of its
  inputs, and the source of the module that defines it and of every module
  of this package that module imports, found by reading their imports
  (:func:`code_version`).  Batches of calls run on an
  :mod:`~replication.engine.executors` executor; each result is stored in the
  :class:`~replication.engine.cache.Cache` as it arrives.  Builds that share a
  cache directory compute each entry once: a build computes the missing
  entries whose lock (:meth:`~replication.engine.cache.Cache.lock`) it takes
  at once, and only then waits for the others and loads them.
- any other stage runs here, once per build, on the results of the stages it
  needs (held in memory, never re-read from files): the batches of runs of
  Figs. 5-8, the summaries, the figures and the report.

Data flows one way: configuration -> values -> demonstrations -> view runs
-> ablation and sweeps -> summaries -> figures -> report.  :meth:`Pipeline.result`
computes exactly the stages a target needs, so ``--only fig4`` learns values
and nothing else.
"""

from __future__ import annotations

import functools
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from replication.config import Config
from replication.engine.cache import MISSING, Cache, key_of
from replication.engine.codec import encode
from replication.engine.codeversion import code_version
from replication.engine.configview import ConfigView, field_value
from replication.engine.executors import Executor
from replication.engine.output import Output
from replication.engine.profiling import StageProfiles
from replication.engine.signals import raise_if_stopped


@dataclass(frozen=True)
class Stage:
    """One node of the graph: what it reads, what it needs, and the function that makes its result."""

    name: str
    fn: Callable[..., Any]
    reads: tuple[str, ...] = ()
    needs: tuple[str, ...] = ()
    result: Any = None  # the result type of a cached stage; None: computed here, once per build, not cached
    params: Any = None  # the type of a cached stage's parameters (None: it has none)
    inputs: Callable[[Any], list[tuple[str, Any]]] | None = None  # the (stage, params) each call needs
    given_params: bool = True  # False: the parameters only choose the inputs, and fn does not take them
    renders: Callable[[Config], bool] | None = None  # whether a call with this configuration renders (needs GL)
    #: the configuration a call is computed and keyed with, where fields the stage reads cannot change its result
    #: (e.g. the observer's head, for what is made in the demonstrator's place): calls that differ only there share
    #: one entry
    canonical: Callable[[Config], Config] | None = None
    #: a sort key of a call's parameters: the calls a batch computes go to the executor in its order (stably), so
    #: that calls sharing what a process keeps between calls (a set's projection from one place) run in a row
    locality: Callable[[Any], Any] | None = None

    @property
    def cached(self) -> bool:
        return self.result is not None

    def calls_needed(self, params: Any) -> list[tuple[str, Any]]:
        if self.inputs is not None:
            return self.inputs(params)
        return [(name, None) for name in self.needs]


def _plain(value: Any) -> Any:
    """A configuration value or parameters as the JSON of a key (no arrays)."""
    tree, arrays = encode(value)
    if arrays:
        raise TypeError("key inputs cannot hold arrays")
    return tree


def execute(fn: Callable[..., Any], stage: str, reads: tuple[str, ...], config: Config, inputs: list[Any],
            params: Any, has_params: bool) -> tuple[Any, float]:
    """One call of a cached stage, where the executor runs it: the result and its wall time."""
    start = time.perf_counter()
    view = ConfigView(config, reads, stage)
    result = fn(view, *inputs, params) if has_params else fn(view, *inputs)
    return result, time.perf_counter() - start


@dataclass(frozen=True)
class Call:
    """One call of a cached stage: with which configuration, and which parameters."""

    stage: str
    config: Config
    params: Any = None


class StageContext:
    """What a stage that runs here sees: the configuration, the results it declared it needs, the output."""

    def __init__(self, pipeline: Pipeline, stage: Stage):
        self._pipeline, self._stage = pipeline, stage
        self.config = pipeline.config
        self.out = pipeline.out

    def result(self, name: str) -> Any:
        self._declared(name)
        return self._pipeline.result(name)

    def compute(self, name: str, calls: list[tuple[Config, Any]], desc: str | None = None) -> list[Any]:
        """Results of a cached stage for each (configuration, parameters), computed where missing."""
        self._declared(name)
        return self._pipeline.compute([Call(name, config, params) for config, params in calls],
                                      desc or self._stage.name)

    def available(self, name: str) -> Any:
        """A result this build has already made, or None (for the report, which shows what was built)."""
        return self._pipeline.products.get(name)

    def _declared(self, name: str) -> None:
        if name not in self._stage.needs:
            raise KeyError(f"stage {self._stage.name!r} used {name!r}, which it does not declare in needs")


@dataclass
class StageStats:
    """How a stage went in this build: wall time here, and for a cached stage, calls computed and loaded."""

    seconds: float = 0.0
    computed: int = 0
    loaded: int = 0
    compute_seconds: float = 0.0  # summed over the calls computed, wherever they ran


#: At most this many entry locks (open files) are held at once; a batch of missing entries larger than this is
#: computed in parts of this size (still far more calls than workers).
LOCK_BATCH = 256


class Pipeline:
    """Evaluates the stages a target needs, each once, through the cache and the executor.

    :meth:`Pipeline.result` computes exactly the stages a target needs; :meth:`Pipeline.compute` gives the results
    of calls of cached stages, from memory, from the cache, or computed (inputs first).

    Parameters
    ----------
    config : Config
        The configuration of the build; every call of a stage is made with it unless it names another.
    stages : dict of str to Stage
        The graph: every stage, by name.
    cache : Cache, optional
        Where cached stages' results are stored and looked up; by default ``Cache()``, in its default directory.
    executor : Executor, optional
        What runs batches of calls of cached stages; by default ``Executor()``, in this process.
    out : Output, optional
        Where the stages computed here write their figures and tables; None if the build writes nothing.
    progress : bool, optional
        Whether to show a progress bar for each batch; None (the default) shows one only on a terminal.
    profiles : StageProfiles, optional
        Profile every call of a cached stage, by stage (:mod:`replication.engine.profiling`); only with an
        executor that runs calls in this process (the default).

    Raises
    ------
    ValueError
        If ``profiles`` is given with an executor that runs calls in other processes.
    """

    def __init__(self, config: Config, stages: dict[str, Stage], cache: Cache | None = None,
                 executor: Executor | None = None, out: Output | None = None, progress: bool | None = None,
                 profiles: StageProfiles | None = None):
        if profiles is not None and executor is not None and type(executor) is not Executor:
            raise ValueError(f"profiles: a profile sees only calls run in this process, not on {executor.description}: "
                             "build with --jobs 1")
        self.profiles = profiles
        self.config = config
        self.stages = stages
        self.cache = cache or Cache()
        self.executor = executor or Executor()
        self.out = out
        self.progress = progress
        self.products: dict[str, Any] = {}
        self.stats: dict[str, StageStats] = defaultdict(StageStats)
        self._memo: dict[str, Any] = {}
        self._keys: dict[Call, tuple[str, dict]] = {}

    # --- keys --------------------------------------------------------------------------------------------------

    def _canonical(self, call: Call) -> Call:
        canonical = self.stages[call.stage].canonical
        return call if canonical is None else Call(call.stage, canonical(call.config), call.params)

    def key(self, call: Call) -> tuple[str, dict]:
        """The cache key of a call and its inputs: configuration fields, parameters, code and input keys."""
        call = self._canonical(call)
        if call not in self._keys:
            stage = self.stages[call.stage]
            inputs = {
                "stage": stage.name,
                "code": code_version(stage.fn.__module__),
                "reads": {path: _plain(field_value(call.config, path)) for path in stage.reads},
                "params": _plain(call.params),
                "inputs": [self.key(Call(name, call.config, params))[0] for name, params in stage.calls_needed(call.params)],
            }
            self._keys[call] = (key_of(inputs), inputs)
        return self._keys[call]

    # --- cached stages -----------------------------------------------------------------------------------------

    def compute(self, calls: list[Call], desc: str) -> list[Any]:
        """The results of calls of cached stages: from memory, from the cache, or computed (inputs first).

        Locks (for a shared cache): the inputs of the missing entries are made first (this method, a level down),
        with no lock held here; then each missing entry whose lock is free is locked, looked up again, and computed
        in one batch on the executor; those locks are released (on any exception too); only then does this wait
        for each entry another process holds, one at a time, and load it, computing it after all if that process
        did not store it.  A process waits only while it holds no lock, so no two can deadlock.
        """
        calls = [self._canonical(call) for call in calls]
        results: list[Any] = [None] * len(calls)
        missing: dict[str, tuple[Call, dict, list[int]]] = {}
        for i, call in enumerate(calls):
            stage = self.stages[call.stage]
            key, inputs = self.key(call)
            if key in self._memo:
                results[i] = self._memo[key]
                continue
            if key not in missing:
                value = self.cache.load(stage.name, key, inputs, stage.result)
                if value is not MISSING:
                    self._memo[key] = results[i] = value
                    self.stats[stage.name].loaded += 1
                    continue
                missing[key] = (call, inputs, [])
            missing[key][2].append(i)
        if not missing:
            return results
        # the inputs of what is missing, one batch per stage they come from
        wanted: dict[str, dict[str, Call]] = defaultdict(dict)
        for call, _, _ in missing.values():
            for name, params in self.stages[call.stage].calls_needed(call.params):
                need = Call(name, call.config, params)
                wanted[name][self.key(need)[0]] = need
        for name, needed in wanted.items():
            self.compute(list(needed.values()), f"{desc}: {name}")
        # compute the entries this process locks, LOCK_BATCH at a time (each lock is an open file); wait for the
        # others only once its own locks are released
        theirs, items = [], list(missing.items())
        stages = {self.stages[call.stage] for call, _, _ in missing.values()}
        if len(stages) == 1 and (locality := next(iter(stages)).locality) is not None:
            items.sort(key=lambda item: locality(item[1][0].params))
        for start in range(0, len(items), LOCK_BATCH):
            mine, held = [], []
            try:
                for key, entry in items[start:start + LOCK_BATCH]:
                    lock = self.cache.lock(entry[0].stage, key)
                    if not lock.acquire(blocking=False):
                        theirs.append((key, entry))
                        continue
                    held.append(lock)
                    if not self._loaded(key, entry, results):  # it may have been stored since it was looked for
                        mine.append((key, entry))
                self._run(mine, results, desc)
            finally:
                for lock in held:
                    lock.release()
        for key, entry in theirs:
            with self.cache.lock(entry[0].stage, key):
                if not self._loaded(key, entry, results):
                    self._run([(key, entry)], results, desc)
        return results

    def _loaded(self, key: str, entry: tuple[Call, dict, list[int]], results: list[Any]) -> bool:
        """Whether the cache now holds a missing entry: if so, it is taken as loaded."""
        call, inputs, positions = entry
        value = self.cache.load(call.stage, key, inputs, self.stages[call.stage].result)
        if value is MISSING:
            return False
        self._memo[key] = value
        for i in positions:
            results[i] = value
        self.stats[call.stage].loaded += 1
        return True

    def _run(self, entries: list[tuple[str, tuple[Call, dict, list[int]]]], results: list[Any], desc: str) -> None:
        """Compute missing entries, whose inputs are in memory, on the executor; store each as it arrives."""
        if not entries:
            return
        jobs = []
        for _, (call, _, _) in entries:
            stage = self.stages[call.stage]
            needed = [self._memo[self.key(Call(name, call.config, params))[0]]
                      for name, params in stage.calls_needed(call.params)]
            jobs.append((stage.fn, stage.name, stage.reads, call.config, needed, call.params,
                         stage.params is not None and stage.given_params))
        from tqdm import tqdm

        disable = None if self.progress is None else not self.progress  # None: a bar only on a terminal
        with tqdm(total=len(jobs), desc=desc, leave=False, disable=disable) as bar:
            run = execute if self.profiles is None else functools.partial(self.profiles.call, execute)
            for index, (value, seconds) in self.executor.map(run, jobs):
                key, (call, inputs, positions) = entries[index]
                self.cache.store(call.stage, key, inputs, value, self.stages[call.stage].result)
                self._memo[key] = value
                for i in positions:
                    results[i] = value
                stats = self.stats[call.stage]
                stats.computed += 1
                stats.compute_seconds += seconds
                bar.update()

    # --- stages computed here ---------------------------------------------------------------------------------

    def result(self, name: str) -> Any:
        """The result of a stage (computing what it needs first); a cached stage without parameters too."""
        if name not in self.stages:
            raise KeyError(f"no stage named {name!r}: expected one of {sorted(self.stages)}")
        stage = self.stages[name]
        if stage.cached:
            if stage.params is not None:
                raise TypeError(f"stage {name!r} takes parameters: use compute()")
            start = time.perf_counter()
            value = self.compute([Call(name, self.config)], name)[0]
            self.stats[name].seconds += time.perf_counter() - start
            return value
        if name not in self.products:
            for need in stage.needs:
                if not (self.stages[need].cached and self.stages[need].params is not None):
                    self.result(need)
            start = time.perf_counter()
            try:
                self.products[name] = stage.fn(StageContext(self, stage))
            except Exception:
                # a signal that arrived while the stage ran stops the build, whatever the stage raised then (a C
                # extension whose import a signal interrupts raises ImportError, with the stop as its cause)
                raise_if_stopped()
                raise
            self.stats[name].seconds += time.perf_counter() - start
        return self.products[name]

    def renders(self, target: str) -> bool:
        """Whether building ``target`` renders anything, so needs a working GL backend."""
        return any(self.stages[name].renders(self.config) for name in self.plan(target) if self.stages[name].renders)

    def plan(self, target: str) -> list[str]:
        """Every stage ``target`` needs, directly or not, before it (the stages a build of it evaluates)."""
        order: list[str] = []

        def visit(name: str) -> None:
            if name in order:
                return
            for need in self.stages[name].needs:
                visit(need)
            order.append(name)

        visit(target)
        return order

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
  :class:`~replication.engine.cache.Cache` as it arrives.
- any other stage runs here, once per build, on the results of the stages it
  needs (held in memory, never re-read from files): the batches of runs of
  Figs. 5-8, the summaries, the figures and the report.

Data flows one way: configuration -> values -> demonstrations -> view runs
-> ablation and sweeps -> summaries -> figures -> report.  :meth:`Pipeline.result`
computes exactly the stages a target needs, so ``--only fig4`` learns values
and nothing else.
"""

from __future__ import annotations

import ast
import functools
import gzip
import hashlib
import importlib.util
import io
import json
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from replication.config import Config, ConfigView, config_hash, field_value
from replication.engine.cache import MISSING, Cache, atomic_write_bytes, atomic_write_text, key_of, unwritable
from replication.engine.codec import encode
from replication.engine.executors import Executor

#: Modules left out of code versions: the package root (it only names the GL backend and the version) and the
#: configuration module, whose values already enter every key through the fields a stage reads.
UNVERSIONED = frozenset({"replication", "replication.config"})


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

    @property
    def cached(self) -> bool:
        return self.result is not None

    def calls_needed(self, params: Any) -> list[tuple[str, Any]]:
        if self.inputs is not None:
            return self.inputs(params)
        return [(name, None) for name in self.needs]


def module_source(name: str) -> str:
    """The source text of a module of this package, read from its file (the module itself is not imported)."""
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        raise ValueError(f"module {name!r} not found")
    return Path(spec.origin).read_text()


def _imports(name: str, source: str) -> set[str]:
    """Modules of this package that ``source`` (module ``name``) imports, anywhere in the file."""
    package = name if _is_package(name) else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            candidates = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{parent}.{base}" if base else parent
            candidates = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for candidate in candidates:
            if candidate.split(".")[0] != "replication":
                continue
            try:
                if importlib.util.find_spec(candidate) is None:
                    continue
            except (ModuleNotFoundError, ValueError):  # an attribute, not a module
                continue
            parts = candidate.split(".")
            found.update(".".join(parts[:i]) for i in range(1, len(parts) + 1))  # parents run on import too
    return found


def _is_package(name: str) -> bool:
    spec = importlib.util.find_spec(name)
    return spec is not None and spec.submodule_search_locations is not None


def module_closure(name: str) -> list[str]:
    """``name`` and every module of this package it imports, directly or not (less :data:`UNVERSIONED`)."""
    seen, stack = set(), [name]
    while stack:
        current = stack.pop()
        if current in seen:
            continue
        seen.add(current)
        stack.extend(_imports(current, module_source(current)) - seen)
    return sorted(seen - UNVERSIONED)


@functools.cache
def code_version(module: str) -> str:
    """Hash of the source of a stage's module and of its :func:`module_closure`.

    Read once per process, so editing a file during a run cannot file results
    of the old code under the new code's key.
    """
    digest = hashlib.sha256()
    for name in module_closure(module):
        digest.update(name.encode() + b"\0" + module_source(name).encode() + b"\0")
    return digest.hexdigest()[:16]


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


@dataclass
class Artifact:
    """A figure or table this build made, held in memory for the report, with the script that made it."""

    kind: str
    name: str
    path: Path
    section: str
    caption: str
    script: str
    data: Any = None  # the figure's bytes, or the table
    show: bool = True
    tables: tuple[str, ...] = ()  # a figure's: the tables it draws from
    seeds: str = ""  # a figure's: which seeds (demonstration sets) made it
    perception: str = ""  # a figure's: which perception made it


class Output:
    """Where a build writes: figures and tables under ``out_dir``, and what the report shows of them."""

    def __init__(self, out_dir: Path | str, config: Config):
        self.out_dir = Path(out_dir)
        self.config_hash = config_hash(config)
        self.perception = config.perception.mode
        self.artifacts: list[Artifact] = []
        self.texts: dict[str, list[str]] = defaultdict(list)

    def check_writable(self) -> None:
        """Fail now, before anything is computed, if the outputs could not be written (creates nothing)."""
        if reason := unwritable(self.out_dir):
            raise ValueError(f"--out={str(self.out_dir)!r} is not allowed: {reason}; choose another output directory")

    def figure(self, figure, name: str, *, section: str, caption: str, script: str, tables: tuple[str, ...],
               seeds: str, perception: str | None = None, fmt: str = "svg") -> Artifact:
        """Save a figure, with the tables it draws from, the seeds and perception that made it (the run's by
        default), for the line under it in the report."""
        buffer = io.BytesIO()
        metadata = ({"Date": None, "Description": f"config {self.config_hash}"} if fmt == "svg"
                    else {"Description": f"config {self.config_hash}"})
        figure.savefig(buffer, format=fmt, bbox_inches="tight", dpi=130, metadata=metadata)
        path = self.out_dir / "figures" / f"{name}.{fmt}"
        atomic_write_bytes(path, buffer.getvalue())
        return self._add(Artifact("figure", name, path, section, caption, script, buffer.getvalue(), tables=tables,
                                  seeds=seeds, perception=perception or self.perception))

    def table(self, table: pd.DataFrame, name: str, *, section: str, caption: str, script: str,
              show: bool = True, compressed: bool = False) -> Artifact:
        """Save a table as CSV, or with ``compressed`` as gzipped CSV (``.csv.gz``, without a timestamp, so the
        same table gives the same bytes) for the per-episode tables that would be several MB."""
        text = table.to_csv(index=False)
        path = self.out_dir / "tables" / f"{name}.csv{'.gz' if compressed else ''}"
        if compressed:
            atomic_write_bytes(path, gzip.compress(text.encode(), mtime=0))
        else:
            atomic_write_text(path, text)
        return self._add(Artifact("table", name, path, section, caption, script, table, show))

    def json(self, data: Any, name: str) -> Path:
        path = self.out_dir / "tables" / f"{name}.json"
        atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, default=_jsonable))
        return path

    def text(self, section: str, html: str) -> None:
        """A paragraph of the report's section, computed from this build's results."""
        self.texts[section].append(html)

    def _add(self, artifact: Artifact) -> Artifact:
        self.artifacts.append(artifact)
        return artifact


def _jsonable(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot serialise {type(value).__name__}")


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


class Pipeline:
    """Evaluates the stages a target needs, each once, through the cache and the executor."""

    def __init__(self, config: Config, stages: dict[str, Stage], cache: Cache | None = None,
                 executor: Executor | None = None, out: Output | None = None, progress: bool | None = None):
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

    def key(self, call: Call) -> tuple[str, dict]:
        """The cache key of a call and its inputs: configuration fields, parameters, code and input keys."""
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
        """The results of calls of cached stages: from memory, from the cache, or computed (inputs first)."""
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
        jobs = []
        for call, _, _ in missing.values():
            stage = self.stages[call.stage]
            needed = [self._memo[self.key(Call(name, call.config, params))[0]]
                      for name, params in stage.calls_needed(call.params)]
            jobs.append((stage.fn, stage.name, stage.reads, call.config, needed, call.params,
                         stage.params is not None and stage.given_params))
        from tqdm import tqdm

        entries = list(missing.items())
        disable = None if self.progress is None else not self.progress  # None: a bar only on a terminal
        with tqdm(total=len(jobs), desc=desc, leave=False, disable=disable) as bar:
            for index, (value, seconds) in self.executor.map(execute, jobs):
                key, (call, inputs, positions) = entries[index]
                self.cache.store(call.stage, key, inputs, value)
                self._memo[key] = value
                for i in positions:
                    results[i] = value
                stats = self.stats[call.stage]
                stats.computed += 1
                stats.compute_seconds += seconds
                bar.update()
        return results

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
            self.products[name] = stage.fn(StageContext(self, stage))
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

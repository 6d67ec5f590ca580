"""The pipeline's one-way data flow: configuration -> simulate -> learn -> evaluate -> tables -> figures -> report.

A :class:`Run` holds the configuration, where outputs go and the cache.
Figure scripts in ``figures/`` receive a Run, ask it for stage results
(computed through the cache when missing), draw, and save through it, so
every figure and table knows the script that made it.
"""

from __future__ import annotations

import importlib.util
import io
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import pandas as pd

from replication.cache import Cache, atomic_write_bytes, atomic_write_text
from replication.config import Config, config_hash, stable_hash

REPO_ROOT = Path(__file__).resolve().parents[1]
FIGURES_DIR = REPO_ROOT / "figures"


@dataclass
class Artifact:
    """A saved figure or table, with the script that made it."""

    kind: str
    name: str
    path: Path
    section: str
    caption: str
    script: str
    extra: dict[str, Any] = field(default_factory=dict)


class Run:
    def __init__(self, config: Config, out_dir: Path | str = "reports", cache: Cache | None = None, jobs: int = 1):
        self.config = config
        self.out_dir = Path(out_dir)
        self.cache = cache or Cache()
        self.jobs = jobs
        self.artifacts: list[Artifact] = []
        self.timings: dict[str, float] = {}
        self.notes: dict[str, Any] = {}
        self._memo: dict[str, Any] = {}

    @property
    def hash(self) -> str:
        return config_hash(self.config)

    @property
    def figures_dir(self) -> Path:
        return self.out_dir / "figures"

    @property
    def tables_dir(self) -> Path:
        return self.out_dir / "tables"

    def stage(self, name: str, inputs: Any, modules: tuple[ModuleType, ...], compute) -> Any:
        """A cached stage, memoised within the run, with its wall time recorded."""
        memo_key = stable_hash([name, inputs], length=32)
        if memo_key not in self._memo:
            start = time.perf_counter()
            self._memo[memo_key] = self.cache.get_or_compute(name, inputs, modules, compute)
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - start
        return self._memo[memo_key]

    def save_figure(self, figure, name: str, *, section: str, caption: str, script: str, fmt: str = "svg") -> Artifact:
        buffer = io.BytesIO()
        figure.savefig(buffer, format=fmt, bbox_inches="tight", dpi=130, metadata=_figure_metadata(fmt, self.hash))
        path = self.figures_dir / f"{name}.{fmt}"
        atomic_write_bytes(path, buffer.getvalue())
        artifact = Artifact("figure", name, path, section, caption, script)
        self.artifacts.append(artifact)
        return artifact

    def save_table(self, table: pd.DataFrame, name: str, *, section: str, caption: str, script: str,
                   show: bool = True) -> Artifact:
        path = self.tables_dir / f"{name}.csv"
        atomic_write_text(path, table.to_csv(index=False))
        artifact = Artifact("table", name, path, section, caption, script, {"show": show})
        self.artifacts.append(artifact)
        return artifact

    def save_json(self, data: Any, name: str) -> Path:
        path = self.tables_dir / f"{name}.json"
        atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, default=_jsonable))
        return path


def _figure_metadata(fmt: str, config_hash_: str) -> dict[str, str] | None:
    if fmt == "svg":
        return {"Date": None, "Description": f"config {config_hash_}"}
    if fmt == "png":
        return {"Description": f"config {config_hash_}"}
    return None


def _jsonable(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot serialise {type(value).__name__}")


def figure_scripts(directory: Path = FIGURES_DIR) -> list[Path]:
    """The figure scripts in the order of the paper's figures (``fig*.py``)."""
    return sorted(directory.glob("fig*.py"))


def load_script(path: Path) -> ModuleType:
    if str(path.parent) not in sys.path:
        sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(f"figures.{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module

"""An on-disk cache for expensive stages, keyed by configuration and code.

Each entry is one file: a JSON header line (stage, key, SHA-256 of the payload)
followed by the pickled payload.  A file whose header, key or checksum does
not match is stale or damaged: it is reported, removed and recomputed, never
silently used.  Writes go to a temporary file that is renamed into place, so
an interrupted run never leaves half an entry behind.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
import os
import pickle
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

from replication.config import stable_hash

DEFAULT_DIR = Path(os.environ.get("REPLICATION_CACHE", ".cache"))


@functools.cache
def code_version(*modules: ModuleType) -> str:
    """Hash of the source of the modules a stage depends on.

    Memoised: it is read once per process, so editing a file while a run is
    going cannot file results of the old code under the new code's key.
    """
    digest = hashlib.sha256()
    for module in sorted(modules, key=lambda m: m.__name__):
        digest.update(module.__name__.encode())
        digest.update(inspect.getsource(module).encode())
    return digest.hexdigest()[:12]


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(Path(path), text.encode())


class Cache:
    def __init__(self, directory: Path | str = DEFAULT_DIR, enabled: bool = True):
        self.directory = Path(directory)
        self.enabled = enabled

    def path(self, stage: str, key: str) -> Path:
        return self.directory / stage / f"{key}.pkl"

    def key(self, stage: str, inputs: Any, modules: tuple[ModuleType, ...]) -> str:
        return stable_hash({"stage": stage, "inputs": inputs, "code": code_version(*modules)}, length=16)

    def load(self, stage: str, key: str) -> Any:
        """The stored payload, or ``None`` if absent, stale or damaged (damaged files are removed)."""
        path = self.path(stage, key)
        if not self.enabled or not path.exists():
            return None
        try:
            raw = path.read_bytes()
            header_line, payload = raw.split(b"\n", 1)
            header = json.loads(header_line)
            if header.get("stage") != stage or header.get("key") != key:
                raise ValueError("header does not match the entry's stage and key")
            if hashlib.sha256(payload).hexdigest() != header.get("sha256"):
                raise ValueError("checksum mismatch")
            return pickle.loads(payload)
        except Exception as error:  # any damage means: recompute
            warnings.warn(f"cache entry {path} is damaged ({error}); recomputing", stacklevel=2)
            path.unlink(missing_ok=True)
            return None

    def store(self, stage: str, key: str, value: Any) -> None:
        if not self.enabled:
            return
        payload = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        header = json.dumps({"stage": stage, "key": key, "sha256": hashlib.sha256(payload).hexdigest()})
        atomic_write_bytes(self.path(stage, key), header.encode() + b"\n" + payload)

    def get_or_compute(self, stage: str, inputs: Any, modules: tuple[ModuleType, ...],
                       compute: Callable[[], Any]) -> Any:
        key = self.key(stage, inputs, modules)
        value = self.load(stage, key)
        if value is None:
            value = compute()
            self.store(stage, key, value)
        return value

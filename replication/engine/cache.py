"""An on-disk cache of stage results that can be trusted: no pickle, verified on every read, written atomically.

Each entry is one ``.npz`` file, read with ``allow_pickle=False``: the
result's arrays, and a JSON header holding the cache format, the stage, the
key, the key's inputs (configuration fields, parameters, code version, the
keys of the stage's inputs) and the result's JSON tree (:mod:`replication.engine.codec`).
On reading, the header must name the same stage and key and the same inputs
as the reader expects, and the tree must decode into the reader's result type.
An entry that fails is reported in one line (a :class:`CacheEntryWarning`)
as damaged (unreadable), foreign (another computation's result filed under
this key) or stale (written by other code), removed, and recomputed.  The zip
container checks each member's CRC, so a damaged byte is caught.  Writes go to
a temporary file in the same directory that is renamed into place: an
interrupted run never leaves half an entry.
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from replication.config import stable_hash
from replication.engine.codec import decode, encode

DEFAULT_DIR = Path(os.environ.get("REPLICATION_CACHE", ".cache"))

#: Version of the entry layout; entries of another version are stale.
FORMAT = 2

#: What :meth:`Cache.load` returns when there is no usable entry.
MISSING = object()


class CacheEntryWarning(UserWarning):
    """A cache entry could not be used and is being recomputed."""


def canonical(inputs: Any) -> str:
    """The canonical JSON text of a key's inputs (sorted keys, no spaces)."""
    return json.dumps(inputs, sort_keys=True, separators=(",", ":"), allow_nan=False)


def key_of(inputs: Any) -> str:
    """The cache key: a hash of the canonical JSON of the inputs."""
    return stable_hash(inputs, length=20)


def unwritable(directory: Path) -> str | None:
    """Why files could not be made in ``directory`` (created as needed), or None; creates nothing to find out."""
    path = Path(directory).absolute()
    while not path.exists():
        path = path.parent
    if not path.is_dir():
        return f"{path} is not a directory"
    if not os.access(path, os.W_OK | os.X_OK):
        return f"{path} is not writable"
    return None


def atomic_write(path: Path, write) -> None:
    """Call ``write(handle)`` on a temporary file beside ``path``, then rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    atomic_write(path, lambda handle: handle.write(data))


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(Path(path), text.encode())


class Cache:
    """Stage results on disk under ``directory/<stage>/<key>.npz``."""

    def __init__(self, directory: Path | str = DEFAULT_DIR, enabled: bool = True):
        self.directory = Path(directory)
        self.enabled = enabled

    def path(self, stage: str, key: str) -> Path:
        return self.directory / stage / f"{key}.npz"

    def check_writable(self) -> None:
        """Fail now, before anything is computed, if entries could not be written (creates nothing)."""
        if self.enabled and (reason := unwritable(self.directory)):
            raise ValueError(f"--cache-dir={str(self.directory)!r} is not allowed: {reason}; choose another, or run "
                             "with --no-cache")

    def load(self, stage: str, key: str, inputs: Any, result_type: Any) -> Any:
        """The stored result, or :data:`MISSING` if there is none or it cannot be trusted."""
        path = self.path(stage, key)
        if not self.enabled or not path.exists():
            return MISSING
        try:
            with np.load(path, allow_pickle=False) as entry:
                header = json.loads(str(entry["__header__"][()]))
                problem = self._check(header, stage, key, inputs)
                if problem is None:
                    arrays = {name: entry[name] for name in entry.files if name != "__header__"}
                    return decode(result_type, header["tree"], arrays)
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError) as error:
            problem = f"damaged ({type(error).__name__}: {error})"
        warnings.warn(f"cache entry {path} is {problem}; recomputing", CacheEntryWarning, stacklevel=2)
        path.unlink(missing_ok=True)
        return MISSING

    @staticmethod
    def _check(header: Any, stage: str, key: str, inputs: dict) -> str | None:
        if not isinstance(header, dict) or not isinstance(header.get("inputs"), dict):
            return "damaged (its header is not a cache header)"
        if header.get("format") != FORMAT:
            return f"stale (cache format {header.get('format')!r}, expected {FORMAT})"
        if header.get("stage") != stage or header.get("key") != key:
            return f"foreign (it holds {header.get('stage')!r}/{header.get('key')!r})"
        stored = header["inputs"]
        if canonical(stored) == canonical(inputs):
            return None
        if stored.get("code") != inputs.get("code"):
            return "stale (written by another version of the stage's code)"
        changed = sorted(k for k in set(stored) | set(inputs) if canonical(stored.get(k)) != canonical(inputs.get(k)))
        return f"foreign (its inputs differ in {', '.join(changed)})"

    def store(self, stage: str, key: str, inputs: Any, value: Any) -> None:
        if not self.enabled:
            return
        tree, arrays = encode(value)
        # not sort_keys: a result's dicts keep their order (the methods of a run's scores, say)
        header = json.dumps({"format": FORMAT, "stage": stage, "key": key, "inputs": inputs, "tree": tree},
                            allow_nan=False)
        atomic_write(self.path(stage, key), lambda handle: np.savez(handle, __header__=np.array(header), **arrays))

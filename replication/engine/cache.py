"""An on-disk cache of stage results that can be trusted: no pickle, verified on every read, written atomically.

Each entry is one ``.npz`` file holding the result's arrays and a JSON
header: the cache format, the stage, the key, the key's inputs (configuration
fields, parameters, code version, the keys of the stage's inputs), the
result's JSON tree (:mod:`replication.engine.codec`) and, for every array, a
SHA-256 of its dtype, shape and bytes.  On reading, every member is read in
full (so the zip container's CRC is checked) with ``allow_pickle=False``; the
members must be exactly the header and the arrays it lists, each matching its
digest; the header must name the same stage and key and the same inputs as
the reader expects; and the tree must decode into the reader's result type,
every array of the kind and shape its field's annotation says
(:class:`~replication.engine.codec.Array`).  Only a regular file is ever
opened: a directory, FIFO, socket or symbolic link at an entry's path is
never read.

Whatever is wrong with an entry, :meth:`Cache.load` reports it in one line
(one :class:`CacheEntryWarning`) as damaged (unreadable, or not what its
header says), foreign (another computation's result filed under this key) or
stale (written by other code or another cache format), removes it and
returns :data:`MISSING`, so it is recomputed; it never raises for an entry.
:func:`install_one_line_warnings` makes Python show these warnings on one
line.  Writes go to a temporary file in the same directory that is renamed
into place: an interrupted run never leaves half an entry.

Two builds may share a cache directory: :meth:`Cache.lock` is an exclusive
lock per entry (``fcntl.flock`` on ``.locks/<stage>/<key>.lock``), which
:meth:`replication.engine.pipeline.Pipeline.compute` takes so that each entry
is computed once.  Lock files are left in place: removing one while another
process waits on it would let two processes hold "the" lock.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import shutil
import stat
import tempfile
import warnings
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from replication.config import stable_hash
from replication.engine.codec import decode, encode
from replication.paths import resolve_path

try:
    import fcntl
except ImportError:  # not POSIX: no locks, so builds that share a cache may compute an entry twice
    fcntl = None

DEFAULT_DIR = Path(os.environ.get("REPLICATION_CACHE", ".cache"))

#: Version of the entry layout; entries of another version are stale.  3: the header holds each array's digest.
FORMAT = 3

#: What :meth:`Cache.load` returns when there is no usable entry.
MISSING = object()

#: The folder of the per-entry lock files, under the cache directory.
LOCKS = ".locks"

HEADER = "__header__"


class CacheEntryWarning(UserWarning):
    """A cache entry could not be used and is being recomputed."""


def install_one_line_warnings() -> None:
    """Show every :class:`CacheEntryWarning` as one line, ``warning: cache entry ... is damaged (...); recomputing``,
    instead of Python's two (file, line number and category, then the source line that warned).

    Wraps :func:`warnings.formatwarning`, which both Python's default display and :mod:`logging`'s capture of
    warnings use; other warnings keep their format, and nothing changes for code that records warnings
    (``pytest.warns``, ``warnings.catch_warnings(record=True)``).  The command line calls it once; calling it
    again does nothing.
    """
    original = warnings.formatwarning
    if getattr(original, "_one_line_cache_warnings", False):
        return

    def formatwarning(message, category, filename, lineno, line=None):
        if isinstance(category, type) and issubclass(category, CacheEntryWarning):
            return f"warning: {one_line(str(message))}\n"
        return original(message, category, filename, lineno, line)

    formatwarning._one_line_cache_warnings = True
    warnings.formatwarning = formatwarning


def one_line(text: str) -> str:
    """``text`` with its line breaks (and the spaces around them) made single spaces."""
    return re.sub(r"\s*[\r\n]+\s*", " ", text).strip()


def canonical(inputs: Any) -> str:
    """The canonical JSON text of a key's inputs (sorted keys, no spaces)."""
    return json.dumps(inputs, sort_keys=True, separators=(",", ":"), allow_nan=False)


def key_of(inputs: Any) -> str:
    """The cache key: a hash of the canonical JSON of the inputs."""
    return stable_hash(inputs, length=20)


def array_digest(array: np.ndarray) -> str:
    """SHA-256 of an array's dtype, shape and bytes (in C order, whatever its memory layout)."""
    array = np.asarray(array)
    digest = hashlib.sha256(json.dumps([array.dtype.str, list(array.shape)]).encode() + b"\0")
    digest.update(array.tobytes(order="C"))
    return digest.hexdigest()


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


def _kind_of(mode: int) -> str | None:
    """What a file of ``st_mode`` is, unless it is a regular file (None)."""
    if stat.S_ISREG(mode):
        return None
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device")):
        if test(mode):
            return name
    return "not a file"


def _remove(path: Path, seen: os.stat_result | None = None) -> None:
    """Remove whatever is at ``path`` (a directory with its contents; a link, not its target); with ``seen``, only
    if it is still that file (another process may have stored a good entry there since)."""
    try:
        now = os.lstat(path)
    except FileNotFoundError:
        return
    if seen is not None and (now.st_ino, now.st_dev) != (seen.st_ino, seen.st_dev):
        return
    if stat.S_ISDIR(now.st_mode):
        shutil.rmtree(path, ignore_errors=True)
    else:
        Path(path).unlink(missing_ok=True)


def _describe(error: Exception) -> str:
    """An error reading an entry, in a few words on one line (never numpy's advice to allow pickle)."""
    text = str(error)
    if "pickle" in text.lower():  # numpy: "Object arrays cannot be loaded when allow_pickle=False"
        return "it holds Python objects"
    text = one_line(text)
    if len(text) > 200:
        text = text[:200] + "..."
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


class _Damaged(Exception):
    """Why an entry's file is not an entry."""


def _read_members(handle) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, each member read in full (so its CRC is checked), no pickle."""
    members: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(handle) as archive:
        for info in archive.infolist():
            name = info.filename
            if not name.endswith(".npy") or name[:-4] in members:
                raise _Damaged(f"it holds a member {name!r} that no entry has")
            data = archive.read(info)
            buffer = io.BytesIO(data)
            array = np.lib.format.read_array(buffer, allow_pickle=False)
            if buffer.tell() != len(data):
                raise _Damaged(f"its member {name!r} has {len(data) - buffer.tell()} bytes beyond its array")
            members[name[:-4]] = array
    return members


class EntryLock:
    """An exclusive lock on one cache entry between processes (``fcntl.flock``); no lock at all when ``path`` is
    None (a disabled cache, or a system without ``fcntl``).  Released by :meth:`release`, by leaving a ``with``
    block, or by the kernel when the process ends."""

    def __init__(self, path: Path | None):
        self.path = path
        self._fd: int | None = None

    def acquire(self, blocking: bool = True) -> bool:
        """Take the lock, waiting for it if ``blocking``; False if another process holds it and not ``blocking``."""
        if self.path is None or fcntl is None:
            return True
        if self._fd is not None:
            raise RuntimeError(f"the lock {self.path} is already held")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
        except OSError:  # no place for a lock file: go on unlocked (storing the entry will say what is wrong)
            return True
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(fd)
            return False
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return True

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_UN)
            finally:
                os.close(fd)

    def __enter__(self) -> EntryLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


class Cache:
    """Stage results on disk under ``directory/<stage>/<key>.npz``."""

    def __init__(self, directory: Path | str = DEFAULT_DIR, enabled: bool = True):
        self.given = directory  # as the user wrote it, for the messages
        self.directory = resolve_path(directory, links=False)
        self.enabled = enabled

    def path(self, stage: str, key: str) -> Path:
        return self.directory / stage / f"{key}.npz"

    def lock(self, stage: str, key: str) -> EntryLock:
        """The lock of one entry (not yet taken); a disabled cache needs none."""
        return EntryLock(self.directory / LOCKS / stage / f"{key}.lock" if self.enabled else None)

    def check_writable(self, stages: Iterable[str] = ()) -> None:
        """Fail now, before anything is computed, if entries could not be written (creates nothing): the directory,
        and the folder of each of ``stages`` (and of the locks) where something that is no folder has its name."""
        if not self.enabled:
            return
        if reason := unwritable(self.directory):
            raise ValueError(f"--cache-dir={str(self.directory)!r} is not allowed: {reason}; choose another, or run "
                             "with --no-cache")
        for name in (*stages, LOCKS):
            folder = self.directory / name
            if os.path.lexists(folder) and not folder.is_dir():
                raise ValueError(f"--cache-dir={str(self.directory)!r} is not allowed: {folder} exists and is not a "
                                 "directory, where the cache keeps its entries; remove it, choose another directory, "
                                 "or run with --no-cache")

    def load(self, stage: str, key: str, inputs: Any, result_type: Any) -> Any:
        """The stored result, or :data:`MISSING` if there is none or it cannot be trusted (then reported in one
        :class:`CacheEntryWarning` and removed).  Raises nothing for whatever is at the entry's path."""
        if not self.enabled:
            return MISSING
        path = self.path(stage, key)
        try:
            seen = os.lstat(path)
        except FileNotFoundError:
            return MISSING
        except Exception as error:  # e.g. cache/<stage> is a file
            return self._refuse(path, None, f"damaged ({_describe(error)})")
        if kind := _kind_of(seen.st_mode):
            return self._refuse(path, seen, f"not a regular file ({kind})")
        try:
            fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
            with os.fdopen(fd, "rb") as handle:
                opened = os.fstat(handle.fileno())
                if kind := _kind_of(opened.st_mode):  # replaced since the lstat
                    return self._refuse(path, None, f"not a regular file ({kind})")
                members = _read_members(handle)
            header, problem = self._verify(members, stage, key, inputs)
            if problem is None:
                return decode(result_type, header["tree"], {k: a for k, a in members.items() if k != HEADER})
        except _Damaged as error:
            problem = f"damaged ({one_line(str(error))})"
        except Exception as error:  # anything in the file: never a traceback, always a recompute
            problem = f"damaged ({_describe(error)})"
        return self._refuse(path, seen, problem)

    @staticmethod
    def _refuse(path: Path, seen: os.stat_result | None, problem: str) -> Any:
        warnings.warn(one_line(f"cache entry {path} is {problem}; recomputing"), CacheEntryWarning, stacklevel=3)
        try:
            _remove(path, seen)
        except OSError:
            pass  # storing the recomputed entry replaces it, or says why it cannot
        return MISSING

    @classmethod
    def _verify(cls, members: dict[str, np.ndarray], stage: str, key: str, inputs: Any) -> tuple[Any, str | None]:
        """The header of an entry's file, and why its members are not this entry (None: they are, bar decoding)."""
        text = members.get(HEADER)
        if text is None or text.shape != () or text.dtype.kind != "U":
            return None, "damaged (it has no header)"
        header = json.loads(str(text[()]))
        if not isinstance(header, dict) or not isinstance(header.get("inputs"), dict):
            return header, "damaged (its header is not a cache header)"
        if header.get("format") != FORMAT:
            return header, f"stale (cache format {header.get('format')!r}, expected {FORMAT})"
        if header.get("stage") != stage or header.get("key") != key:
            return header, f"foreign (it holds {header.get('stage')!r}/{header.get('key')!r})"
        digests = header.get("digests")
        if not isinstance(digests, dict) or "tree" not in header:
            return header, "damaged (its header is not a cache header)"
        names = set(members) - {HEADER}
        if lacking := sorted(set(digests) - names):
            return header, f"damaged (it lacks arrays its header lists: {', '.join(lacking[:5])})"
        if extra := sorted(names - set(digests)):
            return header, f"damaged (it holds arrays its header does not list: {', '.join(extra[:5])})"
        for name in sorted(names):
            if array_digest(members[name]) != digests[name]:
                found = members[name]
                return header, (f"damaged (array {name!r} does not match its digest: {found.dtype} of shape "
                                f"{found.shape})")
        return header, cls._check(header, inputs)

    @staticmethod
    def _check(header: dict, inputs: Any) -> str | None:
        stored = header["inputs"]
        if canonical(stored) == canonical(inputs):
            return None
        if stored.get("code") != inputs.get("code"):
            return "stale (written by another version of the stage's code)"
        changed = sorted(k for k in set(stored) | set(inputs) if canonical(stored.get(k)) != canonical(inputs.get(k)))
        return f"foreign (its inputs differ in {', '.join(changed)})"

    def store(self, stage: str, key: str, inputs: Any, value: Any, result_type: Any = None) -> None:
        """File ``value`` under ``stage``/``key``, replacing whatever is at the path.  With ``result_type`` (the
        stage's declared result type), first check that ``value`` decodes as one: a result its own type refuses
        (an array of another shape than its annotation says, say) is a bug, raised here as a
        :class:`~replication.engine.codec.CodecError`, not filed to be refused at every later load."""
        if not self.enabled:
            return
        tree, arrays = encode(value)
        if result_type is not None:
            decode(result_type, tree, arrays)
        digests = {name: array_digest(array) for name, array in arrays.items()}
        # not sort_keys: a result's dicts keep their order (the methods of a run's scores, say)
        header = json.dumps({"format": FORMAT, "stage": stage, "key": key, "inputs": inputs, "digests": digests,
                             "tree": tree}, allow_nan=False)
        path = self.path(stage, key)
        if os.path.lexists(path) and os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)  # a rename cannot replace a directory (any other file it replaces)
        atomic_write(path, lambda handle: np.savez(handle, **{HEADER: np.array(header)}, **arrays))

"""The archived results of this version: the full and quick runs' tables under ``results/``, with what made them.

``results/full`` and ``results/quick`` each hold ``tables/`` (every CSV and JSON table of that run, no figures) and
``MANIFEST.json``: the package version, the configuration hash and the configuration, the commit and whether the
tree was clean, the versions of Python, MuJoCo, numpy and the rest, the platform and CPU, and each table's
SHA-256. ``results/history.csv`` has one row per archived state (version, kind, configuration hash, digest of
the tables, commit), appended whenever the archive changes; ``CHANGELOG.md`` says for each version what changed
and why, and a test holds the two together.

Made by ``python -m replication archive [--quick]`` (``nox -s archive``), which builds the run from the cache and
replaces the archive of its kind whole, atomically: the new archive is written beside the old one
(``.quick.new``), the old one renamed aside (``.quick.old``) and the new one into place, with signals held off
between the two renames and a lock (``flock`` on ``results/``) held throughout.  A process killed between them anyway
(SIGKILL, a power cut) leaves the old archive aside and none in place; the next command that reads or writes the
archive puts the old one back (:func:`recover`), since the history never recorded the new one.  One killed after
both renames leaves the new archive in place, which recovery records in the history if it is not there yet.
Readers hold the lock shared (:func:`reading`), so none sees the moment between the renames.  Checked by
``python -m replication verify`` (:mod:`replication.archive.verify`).
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import hashlib
import io
import json
import os
import shutil
import time
from pathlib import Path

import pandas as pd

from replication.engine.cache import atomic_write_text
from replication.engine.folders import load_json
from replication.engine.signals import deferred_signals
from replication.paths import ARCHIVE_ROOT

HISTORY_FIELDS = ("version", "kind", "config_hash", "tables_digest", "git_commit", "git_dirty", "generated_utc",
                  "source")
#: What provenance the manifest keeps of the build.
KEPT = ("config_hash", "git_commit", "git_dirty", "generated_utc", "python", "platform", "cpu", "cpu_level",
        "cpu_count", "arithmetic", "packages", "quick", "seed", "config")


def archive_dir(quick: bool, root: Path = ARCHIVE_ROOT) -> Path:
    return root / ("quick" if quick else "full")


def read_manifest(directory: Path) -> dict | None:
    path = directory / "MANIFEST.json"
    return load_json(path.read_bytes()) if path.exists() else None


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def tables_digest(tables: dict[str, dict]) -> str:
    """One digest of a set of tables: SHA-256 over their names and SHA-256s, in name order."""
    return hashlib.sha256("".join(f"{name}:{t['sha256']}\n" for name, t in sorted(tables.items())).encode()
                          ).hexdigest()[:16]


def archived_tables(build_dir: Path) -> list[Path]:
    """The tables of a build that belong in the archive: every CSV and JSON under ``tables/`` except benchmarks
    (which time the machine)."""
    return sorted(p for p in (build_dir / "tables").glob("*") if is_table(p) and not p.name.startswith("benchmark"))


#: What the tables of a build are: CSV, gzipped CSV and JSON.
TABLE_SUFFIXES = (".csv", ".csv.gz", ".json")


def is_table(path: Path) -> bool:
    return path.name.endswith(TABLE_SUFFIXES)


def write_archive(build_dir: Path, provenance: dict, version: str, root: Path = ARCHIVE_ROOT) -> Path:
    """Replace the archive of the build's kind with its tables and manifest, whole: everything is written into
    a new folder that is then renamed into place, so an interrupted archive leaves the old one intact (or, after
    a SIGKILL between the two renames, aside, where :func:`recover` finds it)."""
    quick = bool(provenance["quick"])
    destination = archive_dir(quick, root)
    staging, old = root / f".{destination.name}.new", root / f".{destination.name}.old"
    with _locked(root, wait=True):
        _recover(root)
        (staging / "tables").mkdir(parents=True)
        tables = {}
        for path in archived_tables(build_dir):
            shutil.copy2(path, staging / "tables" / path.name)
            tables[path.name] = {"sha256": sha256(path), "bytes": path.stat().st_size}
        manifest = {"version": version, "kind": destination.name, **{k: provenance.get(k) for k in KEPT},
                    "tables": tables, "tables_digest": tables_digest(tables)}
        atomic_write_text(staging / "MANIFEST.json", json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        with deferred_signals():
            if destination.exists():
                os.replace(destination, old)
            os.replace(staging, destination)
            _record(root, manifest)
        shutil.rmtree(old, ignore_errors=True)
    return destination


def recover(root: Path = ARCHIVE_ROOT) -> list[str]:
    """Undo an archive's swap that a kill interrupted, and remove what it left: the old archive, renamed aside
    (``.quick.old``) with none in its place, goes back; a half-written new one (``.quick.new``) goes.  Returns
    what was done, one line each; does nothing while another process archives (it holds the lock), or where the
    archive cannot be written (an installed copy), and writes nothing (not even the lock) where nothing is left."""
    if not any(os.path.lexists(root / f".{kind}.{end}") for kind in ("full", "quick") for end in ("old", "new")):
        return []
    try:
        with _locked(root, wait=False) as held:
            return _recover(root) if held else []
    except OSError:
        return []


def _recover(root: Path) -> list[str]:
    done = []
    for kind in ("full", "quick"):
        destination, old, new = root / kind, root / f".{kind}.old", root / f".{kind}.new"
        if not destination.exists() and old.is_dir() and not old.is_symlink():
            os.replace(old, destination)
            done.append(f"{destination}: put back from {old.name}, where an interrupted archive left it")
        elif old.exists() and (manifest := _readable_manifest(destination)) is not None:
            _record(root, manifest)  # killed after both renames: the new archive, recorded if it was not
        for leftover in (old, new):
            if leftover.exists() or leftover.is_symlink():
                shutil.rmtree(leftover) if leftover.is_dir() and not leftover.is_symlink() else leftover.unlink()
                done.append(f"{leftover}: removed (left by an interrupted archive)")
    return done


def _readable_manifest(directory: Path) -> dict | None:
    try:
        manifest = read_manifest(directory)
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) and all(k in manifest for k in HISTORY_FIELDS[:5]) else None


#: How long a reader waits for an archive being written [s] before it reads anyway (and finds what it finds).
READ_WAIT_S = 60.0


@contextlib.contextmanager
def reading(root: Path = ARCHIVE_ROOT):
    """Hold the archive's lock shared while reading it, so that no reader sees the moment between an archive's two
    renames; waits at most :data:`READ_WAIT_S` for a writer, and holds nothing where ``root`` cannot be opened."""
    try:
        handle = os.open(root, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        yield
        return
    try:
        deadline = time.monotonic() + READ_WAIT_S
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    break
                time.sleep(0.05)
        yield
    finally:
        os.close(handle)


@contextlib.contextmanager
def _locked(root: Path, wait: bool):
    """Hold the archive's lock, ``fcntl.flock`` on the folder ``root`` itself (so that no lock file is left in
    the archive): yields whether it is held (always, with ``wait``)."""
    if not root.is_dir():
        if not wait:
            yield False
            return
        root.mkdir(parents=True)
    handle = os.open(root, os.O_RDONLY | os.O_DIRECTORY)
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(handle)  # which releases the lock


def history(root: Path = ARCHIVE_ROOT) -> list[dict]:
    path = root / "history.csv"
    if not path.exists():
        return []
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def _record(root: Path, manifest: dict) -> None:
    """Append the archive's state to ``history.csv`` unless it is the last recorded state of its kind."""
    rows = history(root)
    row = {"version": manifest["version"], "kind": manifest["kind"], "config_hash": manifest["config_hash"],
           "tables_digest": manifest["tables_digest"], "git_commit": manifest["git_commit"],
           "git_dirty": str(bool(manifest.get("git_dirty"))).lower(), "generated_utc": manifest["generated_utc"],
           "source": "archive"}
    same = [r for r in rows if r["kind"] == row["kind"]]
    keys = ("version", "config_hash", "tables_digest")
    if same and all(same[-1][k] == row[k] for k in keys):
        return
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, HISTORY_FIELDS, lineterminator="\n", restval="")  # rows before git_dirty: ""
    writer.writeheader()
    writer.writerows([*rows, row])
    atomic_write_text(root / "history.csv", buffer.getvalue())


def read_table(path: Path) -> pd.DataFrame | dict:
    """An archived or built table: a CSV (gzipped or not) as a frame, a JSON table as a dict (:func:`load_json`)."""
    if path.suffix == ".json":
        return load_json(path.read_bytes())
    return pd.read_csv(path, keep_default_na=True)

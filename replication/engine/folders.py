"""Folders of tables with a manifest, written and read by the engine for studies archived apart from the full build
(the convergence study, the multiverse): each a folder with its tables and a manifest that names the command,
commit and time that made it.  Written atomically; read so that a damaged folder never stops a build.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from replication.engine.cache import atomic_write_text

#: What the manifest keeps of the provenance of the build that made a study.
KEPT = ("config_hash", "git_commit", "git_dirty", "generated_utc", "python", "platform", "cpu", "packages")


def write(directory: Path, tables: dict[str, pd.DataFrame], provenance: dict, seconds: float, command: str,
          config: dict, **extra) -> Path:
    """A study's tables (name -> table, each ``<name>.csv``) and its ``MANIFEST.json``, each written atomically."""
    directory.mkdir(parents=True, exist_ok=True)
    for name, table in tables.items():
        atomic_write_text(directory / f"{name}.csv", table.to_csv(index=False))
    manifest = {**{k: provenance.get(k) for k in KEPT}, "command": command, "seconds": round(seconds, 1),
                "config": config, **extra}
    atomic_write_text(directory / "MANIFEST.json", json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return directory


def rewrite(directory: Path, tables: dict[str, pd.DataFrame], manifest: dict) -> Path:
    """Replace some tables of a folder and its manifest, each written atomically (the other tables stay)."""
    for name, table in tables.items():
        atomic_write_text(directory / f"{name}.csv", table.to_csv(index=False))
    atomic_write_text(directory / "MANIFEST.json", json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return directory


def load_json(data: bytes):
    """JSON from an archive's file: UTF-8 (without a byte-order mark), with no key given twice in an object (where
    Python's reader would keep the last one silently)."""
    return json.loads(data.decode("utf-8"), object_pairs_hook=_unique_keys)


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    seen: dict = {}
    for key, value in pairs:
        if key in seen:
            raise ValueError(f"the key {key!r} appears twice in one object")
        seen[key] = value
    return seen


def read(directory: Path, checks: dict[str, Callable[[pd.DataFrame], object]]
         ) -> tuple[dict[str, pd.DataFrame] | None, dict] | None:
    """The archived study (its tables by name, and its manifest), or None where it has not been run.  Each table
    is read and passed to its check (which raises on a table without the study's columns).  A damaged study never
    stops a build: it reads as ``(None, {"unreadable": "<file>: <reason>"})``, which the report states."""
    manifest_path = directory / "MANIFEST.json"
    paths = [directory / f"{name}.csv" for name in checks]
    if not manifest_path.exists() and not any(p.exists() for p in paths):
        return None
    tables = {}
    for path in [*paths, manifest_path]:
        try:
            if path == manifest_path:
                manifest = load_json(path.read_bytes())
                if not isinstance(manifest, dict):
                    raise ValueError("not a JSON object")
            else:
                frame = pd.read_csv(path)
                checks[path.stem](frame)
                tables[path.stem] = frame
        except Exception as error:  # any damage: the report says which file and why
            return None, {"unreadable": f"{path}: {type(error).__name__}: {' '.join(str(error).split())[:160]}"}
    return tables, manifest

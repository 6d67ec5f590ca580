"""The archived convergence study (decision 12): ``results/convergence/``, its table, summary and manifest.

Made by ``python -m replication convergence`` (``nox -s convergence``) apart from the full build, which it does not
fit; read by every build, whose report shows it with the command and commit that made it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from replication.archive.store import ARCHIVE_ROOT
from replication.engine.cache import atomic_write_text
from replication.experiments.convergence import summary

DIRECTORY = ARCHIVE_ROOT / "convergence"
COMMAND = "python -m replication convergence (nox -s convergence)"


def write(table: pd.DataFrame, provenance: dict, seconds: float, directory: Path = DIRECTORY) -> Path:
    """The study's tables and manifest, each written atomically."""
    directory.mkdir(parents=True, exist_ok=True)
    medians = summary(table)
    atomic_write_text(directory / "convergence.csv", table.to_csv(index=False))
    atomic_write_text(directory / "convergence_summary.csv", medians.to_csv(index=False))
    kept = {k: provenance.get(k) for k in ("config_hash", "git_commit", "git_dirty", "generated_utc", "python",
                                          "platform", "cpu", "packages")}
    manifest = {**kept, "command": COMMAND, "seconds": round(seconds, 1),
                "config": provenance["config"]["evaluation"] | {"view": provenance["config"]["view"]}}
    atomic_write_text(directory / "MANIFEST.json", json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return directory


def read_archived(directory: Path = DIRECTORY) -> tuple[pd.DataFrame | None, dict] | None:
    """The archived study (its per-run table and manifest), or None where it has not been run.  A damaged study
    never stops a build: it reads as ``(None, {"unreadable": "<file>: <reason>"})``, which the report states."""
    table, manifest = directory / "convergence.csv", directory / "MANIFEST.json"
    if not table.exists() and not manifest.exists():
        return None
    for path in (table, manifest):
        try:
            if path.name.endswith(".json"):
                data = json.loads(path.read_bytes().decode("utf-8"))
                if not isinstance(data, dict):
                    raise ValueError("not a JSON object")
            else:
                frame = pd.read_csv(path)
                summary(frame)  # has the study's columns
        except Exception as error:  # any damage: the report says which file and why
            return None, {"unreadable": f"{path}: {type(error).__name__}: {' '.join(str(error).split())[:160]}"}
    return frame, data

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


def read_archived(directory: Path = DIRECTORY) -> tuple[pd.DataFrame, dict] | None:
    """The archived study (its per-run table and manifest), or None where it has not been run."""
    if not (directory / "convergence.csv").is_file() or not (directory / "MANIFEST.json").is_file():
        return None
    return pd.read_csv(directory / "convergence.csv"), json.loads((directory / "MANIFEST.json").read_text())

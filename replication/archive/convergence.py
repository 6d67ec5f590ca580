"""The archived convergence study (decision 12): ``results/convergence/``, its table, summary and manifest.

Made by ``python -m replication convergence`` (``nox -s convergence``) apart from the full build, which it does not
fit; read by every build, whose report shows it with the command and commit that made it
(:mod:`replication.archive.studies`).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from replication.archive import studies
from replication.archive.store import ARCHIVE_ROOT
from replication.experiments.convergence import summary

DIRECTORY = ARCHIVE_ROOT / "convergence"
COMMAND = "python -m replication convergence (nox -s convergence)"


def write(table: pd.DataFrame, provenance: dict, seconds: float, directory: Path = DIRECTORY) -> Path:
    """The study's tables and manifest, each written atomically."""
    config = provenance["config"]["evaluation"] | {"view": provenance["config"]["view"]}
    return studies.write(directory, {"convergence": table, "convergence_summary": summary(table)}, provenance,
                         seconds, COMMAND, config)


def read_archived(directory: Path = DIRECTORY) -> tuple[pd.DataFrame | None, dict] | None:
    """The archived study (its per-run table and manifest), or None where it has not been run; a damaged one reads
    as ``(None, {"unreadable": "<file>: <reason>"})``."""
    archived = studies.read(directory, {"convergence": summary})
    if archived is None:
        return None
    tables, manifest = archived
    return (None if tables is None else tables["convergence"]), manifest

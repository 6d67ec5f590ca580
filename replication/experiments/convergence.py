"""How many demonstrations is "many" (decision 12): the convergence study, run apart from the full build.

At the placements where the paper claims success, under the default reading, T is learned from
``evaluation.convergence_demos`` demonstrations (three times the sweep's) with each of
``evaluation.convergence_betas``, and the triangle error recorded every ``evaluation.convergence_every``.  It
takes longer than the full build's time target allows, so it is its own command (``python -m replication
convergence``, ``nox -s convergence``): it writes ``results/convergence/`` (the table, its summary and a manifest
of what made them), and every report shows that archived table and says which command made it, and when.

A run's plateau: the first checkpoint from which its placement's median error over the seeds stays within
:data:`PLATEAU_CELLS` of the median at the last checkpoint.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from replication.archive.store import ARCHIVE_ROOT
from replication.engine.cache import atomic_write_text

DIRECTORY = ARCHIVE_ROOT / "convergence"
COMMAND = "python -m replication convergence (nox -s convergence)"
#: A median error within this of its final value has reached its plateau [cells].
PLATEAU_CELLS = 0.05
KEYS = ["series", "back_m", "right_m", "angle_deg", "beta"]


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per placement, beta and checkpoint: the median, lowest and highest triangle error over the seeds."""
    return (table.groupby([*KEYS, "demos"], sort=False).rms_cells
            .agg(seeds="size", median_rms_cells="median", min_rms_cells="min", max_rms_cells="max").reset_index())


def plateaus(medians: pd.DataFrame) -> pd.DataFrame:
    """Per placement and beta: where the median error reaches its plateau, and the medians at the first learning
    checkpoint, at the sweep's number of demonstrations if it is a checkpoint, and at the end."""
    rows = []
    for key, group in medians.groupby(KEYS, sort=False):
        group = group.sort_values("demos")
        final = group.median_rms_cells.iloc[-1]
        off = np.abs(group.median_rms_cells.to_numpy() - final) > PLATEAU_CELLS
        plateau = group.demos.iloc[int(np.flatnonzero(off)[-1]) + 1] if off.any() else group.demos.iloc[0]
        rows.append({**dict(zip(KEYS, key, strict=True)), "plateau_demos": int(plateau), "final_demos":
                     int(group.demos.iloc[-1]), "final_median_rms_cells": float(final),
                     "least_median_rms_cells": float(group.median_rms_cells.min()),
                     "at_least_demos": int(group.demos.iloc[int(np.argmin(group.median_rms_cells.to_numpy()))])})
    return pd.DataFrame(rows)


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

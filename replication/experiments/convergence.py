"""How many demonstrations is "many" (decision 12): the convergence study, run apart from the full build.

At the placements where the paper claims success, under the default reading, T is learned from
``evaluation.convergence_demos`` demonstrations (three times the sweep's) with each of
``evaluation.convergence_betas``, and the triangle error recorded every ``evaluation.convergence_every``.  It
takes longer than the full build's time target allows, so it is its own command (``python -m replication
convergence``, ``nox -s convergence``): :mod:`replication.studies.convergence` writes ``results/convergence/``,
and every report shows that archived table and says which command made it, and when.

A run's plateau: the first checkpoint from which its placement's median error over the seeds stays within
:data:`PLATEAU_CELLS` of the median at the last checkpoint.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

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

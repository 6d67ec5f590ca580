"""Fig. 8 judged at every threshold (decisions 15, 21): the TD method's success at each placement as the threshold on
the triangle's RMS error or on its relative corner error varies, the paper's pattern at each threshold, and their
tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.engine.pipeline import Stage
from replication.engine.tables import Table, tables_stage
from replication.studies.claims import EPS, SUCCESS_RATE, paper_limits
from replication.studies.stats import PLACEMENT_KEYS, with_rate

#: The measures a success threshold can be put on: the RMS error in cells (decision 15) and the corners' RMS error
#: relative to the true triangle's size.
THRESHOLD_MEASURES = {"rms_cells": "threshold_cells", "relative_corner_rms": "relative_thresholds"}


def thresholds(config, measure: str) -> np.ndarray:
    """The thresholds of the curve on ``measure``, from its (from, to, step) field, and for the RMS error the
    chosen one (``evaluation.success_rms_cells``)."""
    e = config.evaluation
    low, high, step = getattr(e, THRESHOLD_MEASURES[measure])
    grid = np.round(low + step * np.arange(int(np.floor((high - low) / step + 1e-9)) + 1), 10)
    return np.union1d(grid, [e.success_rms_cells]) if measure == "rms_cells" else grid


def threshold_curve(config, sweep_table: pd.DataFrame) -> pd.DataFrame:
    """The TD method's success rate at every placement as a function of the threshold on each measure, the other
    conditions of success (corners in their goal regions, the shape guard) held (decisions 15, 21); with exact 95%
    intervals.  At the chosen RMS threshold it is the sweep summary's success rate."""
    td = sweep_table[sweep_table.method == "td"]
    rows = []
    for key, group in td.groupby(PLACEMENT_KEYS, sort=False):
        other = (group.vertices_in_goal.to_numpy() == 3) & group.shape_ok.to_numpy(bool)
        for measure in THRESHOLD_MEASURES:
            values = group[measure].fillna(np.inf).to_numpy(float)
            for threshold in thresholds(config, measure):
                rows.append({**dict(zip(PLACEMENT_KEYS, key, strict=True)), "measure": measure,
                             "threshold": float(threshold), "seeds": len(group),
                             "successes": int(np.sum(other & (values < threshold))),
                             "chosen": bool(measure == "rms_cells" and threshold == config.evaluation.success_rms_cells)})
    return with_rate(pd.DataFrame(rows), "successes", "seeds")


@dataclass(frozen=True)
class ThresholdTables:
    """The threshold curve (``threshold_curve.csv``) and, at each threshold, how many placements get the paper's
    mark (``threshold_pattern.csv``)."""

    curve: pd.DataFrame
    pattern: pd.DataFrame


def threshold_tables(config, sweep_table: pd.DataFrame) -> ThresholdTables:
    curve = threshold_curve(config, sweep_table)
    return ThresholdTables(curve, threshold_pattern(curve, paper_limits(config)))


def threshold_pattern(curve: pd.DataFrame, limits) -> pd.DataFrame:
    """Per reading, measure, series (and both series together) and threshold: the placements of the paper's series
    (the control left out), how many get the paper's mark under the paper's ``limits`` (decision 19), and whether
    all do."""
    judged = curve[~((curve.series == "rotation") & (curve.angle_deg.abs() < EPS))].copy()
    if judged.empty:
        return pd.DataFrame(columns=["reading", "measure", "series", "threshold", "placements", "matching",
                                     "reproduces"])
    judged["mark"] = np.where(judged.success_rate >= SUCCESS_RATE, "success", "failure")
    judged["paper"] = [limits.mark(s, r, a) for s, r, a in zip(judged.series, judged.right_m, judged.angle_deg,
                                                              strict=True)]
    judged["match"] = judged.mark == judged.paper
    rows = []
    for series, part in [*judged.groupby("series", sort=False), ("both", judged)]:
        for (reading, measure, threshold), group in part.groupby(["reading", "measure", "threshold"], sort=False):
            rows.append({"reading": reading, "measure": measure, "series": series, "threshold": threshold,
                         "placements": len(group), "matching": int(group.match.sum()),
                         "reproduces": bool(group.match.all())})
    return pd.DataFrame(rows)


MEASURE_TEXT = {"rms_cells": ("RMS threshold", "cells"), "relative_corner_rms": ("relative threshold", "")}


#: The report section this study fills.
SECTION = "sweeps"
SCRIPT = "replication/studies/thresholds.py"
TABLES = (
    Table("threshold_curve", "threshold-tables", lambda tables: tables.curve, show=False,
          caption="The TD method's success at every placement and threshold, on each measure, with exact 95% "
                  "intervals; the other conditions of success held."),
    Table("threshold_pattern", "threshold-tables", lambda tables: tables.pattern, show=False,
          caption="At each threshold: the placements of each series that get the paper's mark, and whether all do."),
)
STAGES = (
    Stage("threshold-tables", lambda ctx: threshold_tables(ctx.config, ctx.result("sweep").table()),
          reads=("evaluation.threshold_cells", "evaluation.relative_thresholds", "evaluation.success_rms_cells"),
          needs=("sweep",)),
    tables_stage("write-thresholds", SECTION, SCRIPT, TABLES),
)

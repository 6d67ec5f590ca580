"""Findings of the values section (Sec. II-B, III-B, Fig. 4): how the values were learned, and their shape."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replication.model.value import Values
from replication.report.summaries import ValuesSummary


@dataclass(frozen=True)
class ValuesFindings:
    gamma: float
    alpha: float
    step_deg: float
    step_cells: float
    epsilon: float
    explore_sweeps: int
    tolerance: float
    grid: int
    reachable_cells: int
    reachable_share: float
    dp_difference: float
    demonstrator_reachable_cells: int
    demonstrator_dp_difference: float
    slope_ratio_min: float
    slope_ratio_max: float


def values_findings(config, values: Values, summary: ValuesSummary) -> ValuesFindings:
    mdp, table = values.observer.mdp, summary.table
    ratio = table.steepest_slope_per_cell / table.gentlest_slope_per_cell
    return ValuesFindings(
        config.value.gamma, config.value.alpha, float(np.rad2deg(mdp.step_rad)), config.value.step_cells,
        config.value.epsilon, config.value.explore_sweeps, config.value.tolerance, mdp.grid.grid,
        int(mdp.reachable.sum()), float(mdp.reachable.mean()), float(table.max_abs_diff_from_DP.max()),
        int(values.demonstrator.mdp.reachable.sum()), float(summary.demonstrator_dp_diff), float(ratio.min()),
        float(ratio.max()))

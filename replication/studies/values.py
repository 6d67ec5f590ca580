"""The values study (Sec. II-B, III-B, Fig. 4): value learning against exact dynamic programming, the shape of the
value maps, its tables and its findings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.engine.pipeline import Stage
from replication.engine.tables import Table, tables_stage
from replication.model.value import CellMDP, Values, dynamic_programming


def slope_profile(mdp: CellMDP, values: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Mean value drop per grid cell along the 8 compass directions from the goal's centre, within 6 cells."""
    grid = mdp.grid.grid
    v = values.reshape(grid, grid)
    rows, cols = np.nonzero(goal.reshape(grid, grid))
    r0, c0 = int(round(rows.mean())), int(round(cols.mean()))
    slopes = []
    for dr, dc in [(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)]:
        drops = []
        for k in range(1, 7):
            r, c = r0 + k * dr, c0 + k * dc
            if not (0 <= r < grid and 0 <= c < grid):
                break
            step = np.hypot(dr, dc)
            drops.append((v[r - dr, c - dc] - v[r, c]) / step)
        slopes.append(np.mean(drops) if drops else np.nan)
    return np.array(slopes)


@dataclass(frozen=True)
class ValuesSummary:
    """Fig. 4's numbers: per object, cells, sweeps, TD updates, the largest difference from exact DP, slopes."""

    table: pd.DataFrame  # values_summary.csv
    values: pd.DataFrame  # values.csv: object, grid row i, column j, V, reachable
    demonstrator_dp_diff: float  # the demonstrator's largest difference from DP, over its objects

    @property
    def peak(self) -> float:
        """The largest learned value, over every object and state."""
        return float(self.table["max_V"].max())


def values_summary(config, values: Values) -> ValuesSummary:
    mdp, learned = values.observer.mdp, values.observer.learned
    grid = mdp.grid
    summary, rows = [], []
    for k, name in enumerate(mdp.object_names):
        dp = dynamic_programming(mdp, mdp.goals[k], config.value.gamma)
        slopes = slope_profile(mdp, learned.values[k], mdp.goals[k])
        summary.append({
            "object": name, "reachable_cells": int(mdp.reachable.sum()), "goal_cells": int(mdp.goals[k].sum()),
            "valued_cells": int((learned.values[k] > 0).sum()), "max_V": float(learned.values[k].max()),
            "sweeps": int(learned.sweeps[k]), "td_updates": int(learned.td_updates[k]),
            "max_abs_diff_from_DP": float(np.abs(dp - learned.values[k]).max()),
            "gentlest_slope_per_cell": float(np.nanmin(slopes)), "steepest_slope_per_cell": float(np.nanmax(slopes)),
        })
        for s in range(grid.n_states):
            rows.append({"object": name, "i": s // grid.grid, "j": s % grid.grid, "V": learned.values[k][s],
                         "reachable": bool(mdp.reachable[s])})
    demo = values.demonstrator
    demo_diff = max(float(np.abs(dynamic_programming(demo.mdp, g, config.value.gamma) - demo.learned.values[i]).max())
                    for i, g in enumerate(demo.mdp.goals))
    return ValuesSummary(pd.DataFrame(summary), pd.DataFrame(rows), demo_diff)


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


#: The report section this study fills.
SECTION = "values"
SCRIPT = "replication/studies/values.py"
TABLES = (
    Table("values", "values-summary", lambda s: s.values, show=False,
          caption="The observer's learned values: object, grid row i, column j, V, reachable."),
    Table("values_summary", "values-summary", lambda s: s.table,
          caption="Value learning per object: cells, sweeps, TD updates, largest difference from exact dynamic "
                  "programming, and the gentlest and steepest mean slope around the goal."),
)
STAGES = (
    Stage("values-summary", lambda ctx: values_summary(ctx.config, ctx.result("values")),
          reads=("value.gamma",), needs=("values",)),
    Stage("findings-values", lambda ctx: values_findings(
        ctx.config, ctx.result("values"), ctx.result("values-summary")), needs=("values", "values-summary")),
    tables_stage("write-values", SECTION, SCRIPT, TABLES),
)

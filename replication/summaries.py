"""Summaries of the stage results that the figures, the claims and the report read (Sec. III-B, Figs. 4-8).

Value learning against exact dynamic programming and the shape of the value
maps (Fig. 4); the Fig. 5-6 runs beside their baselines and the rendered
check; the ablation per variant; and the sweep per placement and method, with
seeded bootstrap 95% intervals (decision 16).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.results import RenderedCheck, RunResult
from replication.seeding import stage_rng
from replication.sweeps import Ablation, Sweep
from replication.value import CellMDP, Values, dynamic_programming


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


def view_summary(runs: dict[str, RunResult], checks: dict[str, RenderedCheck]) -> pd.DataFrame:
    """The Fig. 5-6 runs: final errors of the TD method and the baselines (cells), rho, and the rendered check."""
    rows = []
    for key, result in runs.items():
        check, score = checks[key], result.scores["td"]
        rows.append({
            "configuration": key, "seed": result.spec.seed, "perception": result.perception,
            "demos": result.demos, "td_steps": result.td_steps, "seconds": round(result.seconds, 1),
            "rho_median": round(result.rho_median, 3),
            **{f"{m}_rms_cells": s.rms_cells for m, s in result.scores.items()},
            "region_affine_rms_cells": result.region_affine_rms_cells,
            "td_vertices_in_goal": score.vertices_in_goal, "td_success": score.success,
            "rendered_frames": check.frames, "rendered_vs_projected_max_px": check.max_px,
            "rendered_vs_projected_median_px": check.median_px,
            "td_rms_cells_rendered_triangle": check.td_rms_cells_rendered,
        })
    return pd.DataFrame(rows)


def ablation_summary(ablation: Ablation) -> pd.DataFrame:
    """Per variant and configuration: median final error, range, the identity's error, success, corners in goal."""
    return (ablation.table().groupby(["variant", "configuration"], sort=False)
            .agg(median_rms_cells=("final_rms_cells", "median"), min_rms=("final_rms_cells", "min"),
                 max_rms=("final_rms_cells", "max"), identity_rms=("identity_rms_cells", "median"),
                 success_rate=("success", "mean"), corners_in_goal=("vertices_in_goal", "mean"))
            .reset_index())


def bootstrap_ci(values: np.ndarray, statistic, n: int, rng: np.random.Generator) -> tuple[float, float]:
    """Percentile bootstrap 95% interval of ``statistic`` (a numpy reduction taking ``axis``) over ``values``."""
    values = np.asarray(values, float)
    if values.size == 0:
        return float("nan"), float("nan")
    draws = rng.integers(0, values.size, size=(n, values.size))
    stats = statistic(values[draws], axis=1)
    return float(np.nanpercentile(stats, 2.5)), float(np.nanpercentile(stats, 97.5))


def sweep_summary(config, sweep: Sweep) -> pd.DataFrame:
    """Per series, placement and method: success rate and median error, each with a bootstrap 95% interval."""
    table = sweep.table()
    rng = stage_rng(config, "bootstrap")
    rows = []
    keys = ["series", "back_m", "right_m", "angle_deg", "method"]
    for key, group in table.groupby(keys, sort=False):
        success = group["success"].to_numpy(float)
        # an unseen triangle (NaN error) counts as failure and as an infinite error for the median
        errors = group["rms_cells"].fillna(np.inf).to_numpy(float)
        s_lo, s_hi = bootstrap_ci(success, np.mean, config.evaluation.bootstrap, rng)
        e_lo, e_hi = bootstrap_ci(errors, np.median, config.evaluation.bootstrap, rng)
        rows.append({**dict(zip(keys, key, strict=True)), "seeds": len(group), "success_rate": success.mean(),
                     "success_lo": s_lo, "success_hi": s_hi, "median_rms_cells": float(np.median(errors)),
                     "median_lo": e_lo, "median_hi": e_hi})
    return pd.DataFrame(rows)

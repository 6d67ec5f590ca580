"""Findings of the view-estimation section (Sec. II-C to II-E, Figs. 5-6): which reading of the method's choices
works, measured over the ablation's grid, and the controls."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.experiments.sweeps import Ablation, is_grid_variant

FIGURES = ("fig5", "fig6")


@dataclass(frozen=True)
class Count:
    """k of n."""

    k: int
    n: int


@dataclass(frozen=True)
class Control:
    variant: str
    control: float
    fig5: float
    fig6: float


@dataclass(frozen=True)
class ViewFindings:
    seeds: int
    demos: int
    best: str
    best_fig5: float
    best_fig6: float
    identity_fig5: float
    identity_fig6: float
    beta: float
    best_at_beta: str
    default: str
    literal_median: float
    observed_median: float
    collapsed_literal: Count
    collapsed_observed: Count
    step_median: float
    collapsed_step: Count
    demo_median: float
    collapsed_demo: Count
    grid_success: float
    controls: tuple[Control, ...]


def _collapsed(table: pd.DataFrame, pattern: str) -> Count:
    """Grid runs whose variant contains ``pattern`` that end at more than twice the identity's error."""
    rows = table[table.variant.str.contains(pattern, regex=False) & table.variant.map(is_grid_variant)
                 & table.configuration.isin(FIGURES)]
    return Count(int((rows.final_rms_cells.fillna(np.inf) > 2 * rows.identity_rms_cells).sum()), len(rows))


def view_findings(config, ablation: Ablation, summary: pd.DataFrame) -> ViewFindings:
    table, variants = ablation.table(), ablation.variants
    wide = summary.pivot(index="variant", columns="configuration", values="median_rms_cells").loc[variants]
    grid = wide.loc[[v for v in variants if is_grid_variant(v)], list(FIGURES)]
    best = grid.mean(axis=1).idxmin()
    at_beta = grid.loc[[v for v in grid.index if v.endswith(f"beta={config.view.beta:g}")]]
    default = f"{config.view.reward} / {config.view.granularity} / beta={config.view.beta:g}"
    # the medians over the same runs as the collapse counts: the grid's, at Figs. 5 and 6
    at_figures = summary[summary.configuration.isin(FIGURES)]
    part = {name: at_figures[at_figures.variant.str.contains(name, regex=False)]
            for name in ("literal /", "observed /", "/ step /", "/ demo /")}
    controls = [name for name in variants if "like-me" in name] + [default]
    return ViewFindings(
        config.evaluation.ablation_seeds, config.evaluation.ablation_demos, best, float(grid.loc[best, "fig5"]),
        float(grid.loc[best, "fig6"]), float(summary[summary.configuration == "fig5"].identity_rms.median()),
        float(summary[summary.configuration == "fig6"].identity_rms.median()), config.view.beta,
        at_beta.mean(axis=1).idxmin(), default, float(part["literal /"].median_rms_cells.median()),
        float(part["observed /"].median_rms_cells.median()), _collapsed(table, "literal"),
        _collapsed(table, "observed"), float(part["/ step /"].median_rms_cells.median()),
        _collapsed(table, "/ step /"), float(part["/ demo /"].median_rms_cells.median()),
        _collapsed(table, "/ demo /"),
        float(table[table.variant.map(is_grid_variant) & table.configuration.isin(FIGURES)].success.mean()),
        tuple(Control(name, float(wide.loc[name, "control"]), float(wide.loc[name, "fig5"]),
                      float(wide.loc[name, "fig6"])) for name in controls if name in wide.index))

"""The view-estimation study (Sec. II-C to II-E, III-B, Figs. 5-6): the base seed's run at each of the paper's two
placements with its rendered check, the ablation of the method's choices, their tables and the findings of which
reading of the method works.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import (
    sweeps,
)
from replication.experiments.results import RenderedCheck, RenderedCheckSpec, RunResult, RunSpec
from replication.experiments.sweeps import Ablation, is_grid_variant
from replication.sim.geometry import FIGURE_PLACEMENTS
from replication.studies.stats import with_rate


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
            "td_vertices_in_goal": score.vertices_in_goal, "td_success": score.success,
            "rendered_frames": check.frames, "rendered_vs_projected_max_px": check.max_px,
            "rendered_vs_projected_median_px": check.median_px,
            "td_rms_cells_rendered_triangle": check.td_rms_cells_rendered,
        })
    return pd.DataFrame(rows)


def ablation_summary(ablation: Ablation) -> pd.DataFrame:
    """Per variant and configuration: median final error, range, the identity's error, success with its exact 95%
    interval, corners in goal."""
    summary = (ablation.table().groupby(["variant", "configuration"], sort=False)
               .agg(median_rms_cells=("final_rms_cells", "median"), min_rms=("final_rms_cells", "min"),
                    max_rms=("final_rms_cells", "max"), identity_rms=("identity_rms_cells", "median"),
                    successes=("success", "sum"), runs=("success", "size"), corners_in_goal=("vertices_in_goal", "mean"))
               .reset_index())
    return with_rate(summary, "successes", "runs")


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
    demos: int  # demonstrations each grid run watched
    learned: tuple[int, ...]  # the counts the grid's runs learned from (``demos`` of view_ablation.csv), fewest first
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
        config.evaluation.ablation_seeds, config.evaluation.ablation_demos,
        tuple(sorted({int(n) for n in table[table.variant.map(is_grid_variant)].demos})), best, float(grid.loc[best, "fig5"]),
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


def _view_runs(ctx: StageContext) -> dict[str, RunResult]:
    """Figs. 5-6: the base seed's run at each placement, with the triangle kept along the learning curve."""
    specs = [(ctx.config, RunSpec(placement, ctx.config.evaluation.first_seed, snapshots=True)) for _, placement in
             FIGURE_PLACEMENTS]
    results = ctx.compute("view-run", specs, "Figs. 5-6")
    return {key: result for (key, _), result in zip(FIGURE_PLACEMENTS, results, strict=True)}


def _rendered_checks(ctx: StageContext) -> dict[str, RenderedCheck]:
    view_runs = ctx.result("view-runs")
    calls = [(ctx.config, RenderedCheckSpec(placement, ctx.config.evaluation.first_seed, tuple(view_runs[key].phi_px.tolist())))
             for key, placement in FIGURE_PLACEMENTS]
    results = ctx.compute("rendered-check", calls, "rendered check")
    return {key: check for (key, _), check in zip(FIGURE_PLACEMENTS, results, strict=True)}


def _ablation(ctx: StageContext) -> sweeps.Ablation:
    """Every ablation variant at the control and the Figs. 5-6 placements, ``evaluation.ablation_seeds`` seeds
    each; a one-at-a-time variant that is the default itself is left out."""
    config = ctx.config
    plain = sweeps.variant_config(config, {})
    variants = {name: change for name, change in sweeps.ablation_variants().items()
                if sweeps.is_grid_variant(name) or sweeps.variant_config(config, change) != plain}
    calls, labels = [], []
    for name, change in variants.items():
        variant = sweeps.variant_config(config, change)
        for key, placement in sweeps.CONTROL_AND_FIGURES:
            for seed in config.evaluation.ablation_seed_range:
                calls.append((variant, RunSpec(placement, seed)))
                labels.append((name, key))
    results = ctx.compute("view-run", calls, "ablation")
    return sweeps.Ablation(list(variants), [(n, k, r) for (n, k), r in zip(labels, results, strict=True)])


#: The report section this study fills.
SECTION = "view"
#: The titles of Figs. 5 and 6, by key, of the placement ``p``.
TITLES = {"fig5": "Fig. 5: observer {p.back:g} m back and {p.right:g} m right, same orientation",
          "fig6": "Fig. 6: observer {p.angle_deg:g} degrees around the table"}


def figure_title(key: str, placement) -> str:
    """The title of Fig. 5 or 6 (``key``) at its placement."""
    return TITLES[key].format(p=placement)


def identity_median(table: pd.DataFrame, configuration: str) -> float:
    """The identity's median final error at one configuration of the ablation, over every variant and seed."""
    return float(table[table.configuration == configuration]["identity_rms_cells"].median())


SCRIPT = "replication/studies/view.py"
TABLES = (
    *(Table(f"{key}_learning", "view-runs", lambda runs, key=key: runs[key].curve.table(), show=False,
            caption=f"{figure_title(key, placement)}: learning curve (demonstrations seen, TD steps, RMS and max "
                    "error in cells, phi_ij).") for key, placement in FIGURE_PLACEMENTS),
    Table("view_summary", "view-summary", lambda summary: summary,
          caption="Figs. 5-6 runs: final errors of the TD method and the baselines on the triangle (cells), rho, "
                  "and the check of projected against rendered colour perception."),
    Table("view_ablation", "ablation", lambda ablation: ablation.table(), show=False,
          caption="Ablation: one row per variant, configuration and seed."),
    Table("view_ablation_summary", "ablation-summary", lambda summary: summary,
          caption="Ablation summary over {{ config.evaluation.ablation_seeds }} seeds, {{ "
                  "config.evaluation.ablation_demos }} demonstrations per run: median final RMS error (cells), range, "
                  "the identity's error, success rate with its exact 95% interval, and corners in their goal regions."),
)
STAGES = (
    Stage("view-runs", _view_runs, reads=("evaluation.first_seed",), needs=("view-run",)),
    Stage("rendered-checks", _rendered_checks, reads=("evaluation.first_seed",), needs=("view-runs", "rendered-check")),
    Stage("view-summary", lambda ctx: view_summary(ctx.result("view-runs"), ctx.result("rendered-checks")),
          needs=("view-runs", "rendered-checks")),
    Stage("ablation", _ablation, reads=("evaluation.ablation_seeds", "evaluation.first_seed", "evaluation.ablation_demos"),
          needs=("view-run",)),
    Stage("ablation-summary", lambda ctx: ablation_summary(ctx.result("ablation")), needs=("ablation",)),
    Stage("findings-view", lambda ctx: view_findings(
        ctx.config, ctx.result("ablation"), ctx.result("ablation-summary")), needs=("ablation", "ablation-summary")),
    tables_stage("write-view", SECTION, SCRIPT, TABLES),
)

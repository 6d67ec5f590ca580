"""The sweeps study (Figs. 7-8): every placement of the parallel and the rotation series under every reading,
summarised per placement and method with exact and bootstrap intervals, its tables and its findings.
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
from replication.experiments.results import RunSpec
from replication.experiments.sweeps import Sweep, parallel_offsets
from replication.seeding import stage_rng
from replication.studies.stats import PLACEMENT_KEYS, binomial_interval, bootstrap_ci, median_run


def sweep_summary(config, sweep: Sweep, name: str = "bootstrap") -> pd.DataFrame:
    """Per reading, series, placement and method: success rate with its exact 95% interval, the median error with
    a bootstrap 95% interval, and the median shape scores (decision 21)."""
    table = sweep.table()
    rng = stage_rng(config, name)
    rows = []
    keys = [*PLACEMENT_KEYS, "method"]
    for key, group in table.groupby(keys, sort=False):
        success = group["success"].to_numpy(bool)
        # an unseen triangle (NaN error) counts as failure and as an infinite error for the median
        errors = group["rms_cells"].fillna(np.inf).to_numpy(float)
        e_lo, e_hi = bootstrap_ci(errors, np.median, config.evaluation.bootstrap, rng)
        s_lo, s_hi = binomial_interval(success.sum(), len(success))
        rows.append({**dict(zip(keys, key, strict=True)), "seeds": len(group), "successes": int(success.sum()),
                     "success_rate": success.mean(), "success_lo": s_lo, "success_hi": s_hi,
                     "median_rms_cells": float(np.median(errors)), "median_lo": e_lo, "median_hi": e_hi,
                     "median_relative_corner_rms": float(group.relative_corner_rms.fillna(np.inf).median()),
                     "median_area_ratio": float(group.area_ratio.median()),
                     "median_procrustes": float(group.procrustes.fillna(1.0).median()),
                     "shape_ok_rate": float(group.shape_ok.mean())})
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class Drawn:
    where: str
    seed: int
    rms: float  # the drawn run's TD error [cells]


@dataclass(frozen=True)
class SweepsFindings:
    parallel_back: float
    first_right: float
    last_right: float
    demonstrator_torso: float
    observer_torso: float
    first_angle: float
    last_angle: float
    drawn: dict[str, tuple[Drawn, ...]]  # by reading: the seed Fig. 7 draws at each placement


def placement_label(series: str, placement) -> str:
    return f"{placement.right:.2f} m" if series == "parallel" else f"{placement.angle_deg:g} deg"


def _drawn(series: str, placement, run) -> Drawn:
    return Drawn(placement_label(series, placement), run.spec.seed, float(run.scores["td"].rms_cells))


def sweeps_findings(config, sweep: Sweep) -> SweepsFindings:
    offsets = parallel_offsets(config)
    drawn = {reading: tuple(_drawn(series, placement, median_run(group))
                            for (series, placement), group in zip(sweep.placements, runs, strict=True))
             for reading, runs in sweep.runs.items()}
    return SweepsFindings(config.evaluation.parallel_back, offsets[0], offsets[-1], config.scene.torso_radius,
                          config.scene.torso_radius * config.scene.observer_scale, config.evaluation.angles[0],
                          config.evaluation.angles[-1], drawn)


def _sweep(ctx: StageContext) -> sweeps.Sweep:
    """Every placement of both series (Figs. 7-8), ``evaluation.seeds`` seeds each, under both readings."""
    return runs_at(ctx, sweeps.sweep_placements(ctx.config), sweeps.readings(ctx.config), "sweep")


def runs_at(ctx: StageContext, placements, configs: dict, desc: str) -> sweeps.Sweep:
    seeds = ctx.config.evaluation.seed_range
    calls = [(config, RunSpec(p, s)) for config in configs.values() for _, p in placements for s in seeds]
    results = iter(ctx.compute("view-run", calls, desc))
    return sweeps.Sweep(placements, {name: [[next(results) for _ in seeds] for _ in placements] for name in configs})


#: The report section this study fills.
SECTION = "sweeps"
#: The TD method's columns of ``sweep_summary_td.csv``.
TD_COLUMNS = ["reading", "series", "right_m", "angle_deg", "seeds", "successes", "success_rate", "success_lo",
              "success_hi", "median_rms_cells", "median_lo", "median_hi", "median_area_ratio", "median_procrustes"]
SCRIPT = "replication/studies/sweeps.py"
TABLES = (
    Table("sweep", "sweep", lambda sweep: sweep.table(), show=False,
          caption="Every reading, placement, seed and method (sweep.csv): the triangle's errors and shape."),
    Table("sweep_summary", "sweep-summary", lambda summary: summary, show=False,
          caption="Per reading, series, placement and method: success rate with its exact 95% interval, median RMS "
                  "error with a bootstrap 95% interval, and the median shape scores."),
    Table("sweep_summary_td", "sweep-summary", lambda summary: summary[summary.method == "td"][TD_COLUMNS],
          caption="The TD method per reading and placement (the full table, all methods, is sweep_summary.csv)."),
)
STAGES = (
    Stage("sweep", _sweep, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.parallel_right", "evaluation.parallel_back",
                                  "evaluation.angles"), needs=("view-run",)),
    Stage("sweep-summary", lambda ctx: sweep_summary(ctx.config, ctx.result("sweep")),
          reads=("evaluation.bootstrap", "seed"), needs=("sweep",)),
    Stage("findings-sweeps", lambda ctx: sweeps_findings(ctx.config, ctx.result("sweep")),
          needs=("sweep",)),
    tables_stage("write-sweeps", SECTION, SCRIPT, TABLES),
)

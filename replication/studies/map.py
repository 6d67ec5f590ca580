"""The success map beyond the paper: the default reading on a grid of placements, summarised like the sweep, its
tables and its findings.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import (
    sweeps,
)
from replication.studies.claims import SUCCESS_RATE
from replication.studies.sweeps import runs_at, sweep_summary

METHODS = ("td", "oracle_affine", "identity")


@dataclass(frozen=True)
class GridFindings:
    series: str
    placements: int
    succeeding: dict[str, int]  # by method: placements where at least SUCCESS_RATE of the seeds succeed


@dataclass(frozen=True)
class MapFindings:
    rate: float  # a placement succeeds when at least this share of its seeds do
    grids: tuple[GridFindings, ...]


def map_findings(summary: pd.DataFrame) -> MapFindings:
    grids = []
    for series in ("parallel", "rotation"):
        rows = summary[summary.series == series]
        counts = {m: int((rows[rows.method == m].success_rate >= SUCCESS_RATE).sum()) for m in METHODS}
        grids.append(GridFindings(series, int((rows.method == "td").sum()), counts))
    return MapFindings(SUCCESS_RATE, tuple(grids))


def _map(ctx: StageContext) -> sweeps.Sweep:
    """The success map beyond the paper: the default reading on a grid of placements."""
    return runs_at(ctx, sweeps.map_placements(ctx.config), {"default": ctx.config}, "success map")


#: The report section this study fills.
SECTION = "map"
SCRIPT = "replication/studies/map.py"
TABLES = (
    Table("map", "map", lambda sweep: sweep.table(), show=False,
          caption="The success map's every placement, seed and method."),
    Table("map_summary", "map-summary", lambda summary: summary, show=False,
          caption="The success map per placement and method: success rate with its exact 95% interval and median "
                  "error with a bootstrap 95% interval."),
)
STAGES = (
    Stage("map", _map, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.map_back", "evaluation.map_right",
                              "evaluation.map_angles", "evaluation.map_distance"), needs=("view-run",)),
    Stage("map-summary", lambda ctx: sweep_summary(ctx.config, ctx.result("map"), "bootstrap-map"),
          reads=("evaluation.bootstrap", "seed"), needs=("map",)),
    Stage("findings-map", lambda ctx: map_findings(ctx.result("map-summary")), needs=("map-summary",)),
    tables_stage("write-map", SECTION, SCRIPT, TABLES),
)

"""Findings of the success map beyond the paper: at how many placements of each grid each method succeeds."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from replication.report.claims import SUCCESS_RATE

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

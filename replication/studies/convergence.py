"""How many demonstrations is "many" (decision 12): the convergence study's stage, which ``python -m replication
convergence`` (``nox -s convergence``) runs apart from the full build and archives in ``results/convergence/``,
and the archived study as every build reads, summarises, tables and states it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from replication.engine import folders
from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import (
    sweeps,
)
from replication.experiments.convergence import PLATEAU_CELLS, plateaus, summary
from replication.experiments.results import RunSpec
from replication.paths import ARCHIVE_ROOT
from replication.studies.budget import where
from replication.studies.claims import covered, paper_limits
from replication.studies.stats import seeds_text


@dataclass(frozen=True)
class Plateau:
    where: str
    demos: int
    final: float


@dataclass(frozen=True)
class ConvergenceStudy:
    commit: str
    generated: str
    seconds: float
    tolerance: float
    final_demos: int
    plateaus: dict[float, tuple[Plateau, ...]]  # by beta


@dataclass(frozen=True)
class ConvergenceFindings:
    """The archived convergence study, or (``study`` None) that it has not been run in this checkout."""

    command: str
    study: ConvergenceStudy | None
    unreadable: str = ""  # "<file>: <reason>" where the archived study is damaged


def convergence_summary(archived) -> tuple[pd.DataFrame | None, pd.DataFrame | None, dict] | None:
    """The archived study summarised once for its tables, its figure and its findings: ``(medians, plateaus,
    manifest)``; ``(None, None, manifest)`` where it is damaged, None where it has not been run."""
    if archived is None:
        return None
    table, manifest = archived
    if table is None:
        return None, None, manifest
    medians = summary(table)
    return medians, plateaus(medians), manifest


def archived_seeds_text(summarised) -> str:
    """The seeds the archived study ran, from its manifest and table, as a figure's made-by line states them."""
    medians, _, manifest = summarised
    first = int((manifest.get("config") or {}).get("first_seed", 0))
    return seeds_text(range(first, first + int(medians.seeds.max())), "per placement")


def convergence_findings(summarised) -> ConvergenceFindings:
    """The archived study's plateaus (decision 12)."""
    if summarised is None:
        return ConvergenceFindings(COMMAND, None)
    medians, flat, manifest = summarised
    if medians is None:
        return ConvergenceFindings(COMMAND, None, manifest["unreadable"])
    return ConvergenceFindings(COMMAND, ConvergenceStudy(
        str(manifest.get("git_commit"))[:12], str(manifest.get("generated_utc")),
        float(manifest.get("seconds", float("nan"))), PLATEAU_CELLS, int(medians.demos.max()),
        {float(beta): tuple(Plateau(where(r), int(r.plateau_demos), float(r.final_median_rms_cells))
                            for r in rows.itertuples()) for beta, rows in flat.groupby("beta", sort=True)}))


DIRECTORY = ARCHIVE_ROOT / "convergence"


COMMAND = "python -m replication convergence (nox -s convergence)"


def write(table: pd.DataFrame, provenance: dict, seconds: float, directory: Path = DIRECTORY) -> Path:
    """The study's tables and manifest, each written atomically."""
    config = provenance["config"]["evaluation"] | {"view": provenance["config"]["view"]}
    return folders.write(directory, {"convergence": table, "convergence_summary": summary(table)}, provenance,
                         seconds, COMMAND, config)


def read_archived(directory: Path = DIRECTORY) -> tuple[pd.DataFrame | None, dict] | None:
    """The archived study (its per-run table and manifest), or None where it has not been run; a damaged one reads
    as ``(None, {"unreadable": "<file>: <reason>"})``."""
    archived = folders.read(directory, {"convergence": summary})
    if archived is None:
        return None
    tables, manifest = archived
    return (None if tables is None else tables["convergence"]), manifest


def _convergence(ctx: StageContext) -> pd.DataFrame:
    """The convergence study (decision 12): the default reading at the placements the paper claims success at,
    with ``evaluation.convergence_demos`` demonstrations and each of ``evaluation.convergence_betas``; the
    triangle error along the way, one row per placement, beta, seed and checkpoint."""
    e = ctx.config.evaluation
    placed = sweeps.sweep_placements(ctx.config)
    claimed = [p for p, keep in zip(placed, covered(placed, paper_limits(ctx.config), ("success",)), strict=True) if keep]
    calls, keys = [], []
    for beta in e.convergence_betas:
        config = ctx.config.replace(view={"demos": e.convergence_demos, "eval_every": e.convergence_every,
                                          "beta": beta})
        for series, placement in claimed:
            for seed in e.seed_range:
                calls.append((config, RunSpec(placement, seed)))
                keys.append({"series": series, "back_m": placement.back, "right_m": placement.right,
                             "angle_deg": placement.angle_deg, "beta": beta, "seed": seed})
    results = ctx.compute("view-run", calls, "convergence")
    rows = [{**key, "demos": int(d), "rms_cells": float(r)} for key, run in zip(keys, results, strict=True)
            for d, r in zip(run.curve.demos, run.curve.rms_cells, strict=True)]
    return pd.DataFrame(rows)


#: The report section this study fills.
SECTION = "budget"
SCRIPT = "replication/studies/convergence.py"
TABLES = (
    Table("convergence_summary", "convergence-summary", lambda s: None if s is None else s[0], show=False,
          archived=True, caption="The archived convergence study: the median, lowest and highest triangle error over "
                                 "the seeds at each checkpoint, per placement and beta."),
    Table("convergence_plateaus", "convergence-summary", lambda s: None if s is None else s[1], archived=True,
          caption="Where each placement's median error reaches its plateau, per beta."),
)
STAGES = (
    Stage("convergence", _convergence, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.convergence_demos",
                                              "evaluation.convergence_every", "evaluation.convergence_betas",
                                              "evaluation.parallel_right", "evaluation.parallel_back",
                                              "evaluation.angles"), needs=("view-run",)),
    Stage("archived-convergence", lambda ctx: read_archived()),
    Stage("convergence-summary", lambda ctx: convergence_summary(ctx.result("archived-convergence")),
          needs=("archived-convergence",)),
    Stage("findings-convergence", lambda ctx: convergence_findings(ctx.result("convergence-summary")),
          needs=("convergence-summary",)),
    tables_stage("write-convergence", SECTION, SCRIPT, TABLES),
)

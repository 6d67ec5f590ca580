"""Findings of the section on why Fig. 8's crosses fall where they fall: footnote 3 as a reading (decision 19), the
error budget (decision 20), the two traps, and the archived convergence study (decision 12)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.archive.convergence import COMMAND
from replication.experiments.convergence import PLATEAU_CELLS, plateaus, summary
from replication.experiments.sweeps import FOOTNOTE
from replication.experiments.visibility import LIMIT_M
from replication.report.summaries import BUDGET_PARTS, BudgetTables

#: The placements of the traps the budget looks at (decision 20): the rotations where the learned error stays
#: high, and those where the learned triangles flatten.
TRAPS = {"30-45 degrees": (30.0, 45.0), "90 degrees and beyond": (90.0, 180.0)}
PART_WORDS = {"oracle_affine": "the model class", "region_affine": "what the demonstrations teach",
              "minimiser": "the objective's bias", "learned": "the learning's gap"}


def where(row) -> str:
    return f"{row.right_m:g} m" if row.series == "parallel" else f"{row.angle_deg:g} deg"


@dataclass(frozen=True)
class DistanceReading:
    name: str
    fig5_distance: float
    fig5_within: bool
    limit_right: float


@dataclass(frozen=True)
class Seen:
    where: str
    triangle: float
    demonstrations: float


@dataclass(frozen=True)
class VisibilityFindings:
    limit: float
    parallel_back: float
    readings: tuple[DistanceReading, ...]
    chosen: str
    consistent: bool
    head_yaw: float
    watched_to: float
    reading: str
    placements: int
    whole: int
    parallel_whole_to: float
    rotation_lost_from: float  # NaN: watched at every angle
    fig6_seen: float  # NaN: Fig. 6 watched whole (or not swept)
    partly_unseen: int
    seen: tuple[Seen, ...]


def visibility_findings(table: pd.DataFrame, visible: pd.DataFrame, reading: str = FOOTNOTE) -> VisibilityFindings:
    chosen = table[table.chosen].iloc[0]
    here = visible[visible.reading == reading]
    whole = here[here.triangle_whole == here.seeds]
    rotation = here[here.series == "rotation"].sort_values("angle_deg")
    lost = rotation[rotation.triangle_whole < rotation.seeds]
    fig6 = rotation[np.isclose(rotation.angle_deg, 105)]
    fig6_seen = (float(fig6.triangle_visible.iloc[0]) if len(fig6) and fig6.triangle_whole.iloc[0] < fig6.seeds.iloc[0]
                 else float("nan"))
    return VisibilityFindings(
        LIMIT_M, float(chosen.parallel_back_m),
        tuple(DistanceReading(r.reading, float(r.fig5_distance_m), bool(r.fig5_within_limit), float(r.limit_right_m))
              for r in table.itertuples()), chosen.reading, bool(chosen.statements_consistent),
        float(chosen.head_yaw_deg), float(chosen.watched_to_right_m), reading, len(here), len(whole),
        float(whole[whole.series == "parallel"].right_m.max()),
        float(lost.angle_deg.min()) if len(lost) else float("nan"), fig6_seen,
        int((here.triangle_whole < here.seeds).sum()),
        tuple(Seen(where(r), float(r.triangle_visible), float(r.demos_visible)) for r in here.itertuples()))


@dataclass(frozen=True)
class Dominant:
    part: str
    words: str
    placements: tuple[str, ...]


@dataclass(frozen=True)
class ReadingBudget:
    reading: str
    dominant: tuple[Dominant, ...]
    judged: int
    biased: int
    trapped: tuple[str, ...]
    unjudged: int


@dataclass(frozen=True)
class Trap:
    name: str
    reading: str
    rotation: float
    stretch_major: float
    stretch_minor: float
    scale: float
    shear: float
    tx: float
    ty: float
    area_ratio: float
    barrier_oracle: float
    barrier_share: float
    barrier_region: float
    learned_rms: float
    from_learned_rms: float
    from_region_rms: float
    region_rms: float
    learned_j: float
    from_learned_j: float
    from_region_j: float
    region_j: float
    trapped: int
    runs: int
    step_learning: float
    step_objective: float

    @property
    def verdict(self) -> str:
        """The measured reason: a worse local minimum, the learning, or the objective."""
        if self.trapped * 2 > self.runs:
            return "trapped"
        return "learning" if self.step_learning > self.step_objective else "objective"


@dataclass(frozen=True)
class BudgetFindings:
    readings: tuple[ReadingBudget, ...]
    traps: tuple[Trap, ...]


def budget_findings(tables: BudgetTables, trap_reading: str = "default") -> BudgetFindings:
    out = []
    for reading, part in tables.summary.groupby("reading", sort=False):
        judged = part[part.dominant.fillna("") != ""]
        counts = judged.dominant.value_counts()
        dominant = tuple(Dominant(name, PART_WORDS[name], tuple(where(r) for r in judged[judged.dominant == name]
                                                                 .itertuples()))
                         for name in BUDGET_PARTS if name in counts)
        trapped = judged[judged.trapped_seeds * 2 > judged.seeds]
        out.append(ReadingBudget(reading, dominant, len(judged), int((judged.step_minimiser > 0).sum()),
                                 tuple(where(r) for r in trapped.itertuples()), len(part) - len(judged)))
    traps = []
    for name, (low, high) in TRAPS.items():
        here, shape = (t[(t.reading == trap_reading) & (t.series == "rotation") & t.angle_deg.between(low, high)]
                       for t in (tables.summary, tables.shapes))
        if here.empty or shape.empty:
            continue
        med = shape.median(numeric_only=True)
        traps.append(Trap(
            name, trap_reading, med.rotation, med.stretch_major, med.stretch_minor, med.scale, med.shear, med.tx,
            med.ty, here.learned_area_ratio.median(), shape.barrier_to_oracle.median(),
            float((shape.barrier_to_oracle > 1e-6).mean()), shape.barrier_to_region.median(),
            here.learned_rms_cells.median(), here.minimiser_from_learned_rms_cells.median(),
            here.minimiser_from_region_rms_cells.median(), here.region_affine_rms_cells.median(),
            here.learned_j.median(), here.minimiser_from_learned_j.median(), here.minimiser_from_region_j.median(),
            here.region_affine_j.median(), int(here.trapped_seeds.sum()), int(here.seeds.sum()),
            here.step_learned.median(), here.step_minimiser.median()))
    return BudgetFindings(tuple(out), tuple(traps))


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


def convergence_findings(archived) -> ConvergenceFindings:
    """The archived study's plateaus (decision 12)."""
    if archived is None:
        return ConvergenceFindings(COMMAND, None)
    table, manifest = archived
    if table is None:
        return ConvergenceFindings(COMMAND, None, manifest["unreadable"])
    medians = summary(table)
    flat = plateaus(medians)
    return ConvergenceFindings(COMMAND, ConvergenceStudy(
        str(manifest.get("git_commit"))[:12], str(manifest.get("generated_utc")),
        float(manifest.get("seconds", float("nan"))), PLATEAU_CELLS, int(medians.demos.max()),
        {float(beta): tuple(Plateau(where(r), int(r.plateau_demos), float(r.final_median_rms_cells))
                            for r in rows.itertuples()) for beta, rows in flat.groupby("beta", sort=True)}))


@dataclass(frozen=True)
class WhyFindings:
    """The section's findings on visibility (None without the footnote-3 view) and the budget."""

    visibility: VisibilityFindings | None
    budget: BudgetFindings


def why_findings(table: pd.DataFrame, visible: pd.DataFrame, budget: BudgetTables) -> WhyFindings:
    seen = visibility_findings(table, visible) if FOOTNOTE in set(visible.reading) else None
    return WhyFindings(seen, budget_findings(budget))

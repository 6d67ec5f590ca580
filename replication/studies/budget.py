"""Why Fig. 8's crosses fall where they fall (decisions 19, 20): footnote 3's view and what it watches at every
placement, the error budget at every sweep placement, the traps between the learned T and the affines, their tables
and findings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import (
    mechanism,
    sweeps,
    visibility,
)
from replication.experiments.results import RunResult
from replication.experiments.sweeps import FOOTNOTE
from replication.experiments.visibility import LIMIT_M
from replication.sim.geometry import FIG6
from replication.studies.claims import SUCCESS_RATE
from replication.studies.stats import PLACEMENT_KEYS

#: The error budget's parts (decision 20), from the model class's best to the learned T: each column's name, and
#: what the step from the part before it to it measures.
BUDGET_PARTS = {"oracle_affine": "the model class (an affine map of a perspective view)",
                "region_affine": "what the demonstrations can teach an affine map",
                "minimiser": "the objective's bias (J's minimiser: the lower of the searches from the learned T "
                             "and from the region affine)",
                "learned": "the learning's gap (per-step eq. (7) against J's minimiser)"}


#: The two searches for J's minimiser, reported beside the budget.
BUDGET_SEARCHES = ("minimiser_from_learned", "minimiser_from_region")


#: J at the search from the learned T more than this share above J at the search from the region affine: the learned
#: T sits in a worse local minimum of J.
TRAPPED_BY = 0.01


BUDGET_SCORES = ("rms_cells", "relative_corner_rms", "area_ratio", "procrustes")


@dataclass(frozen=True)
class BudgetTables:
    """Decision 20: every run's budget (``error_budget.csv``), the medians and the dominant part per placement
    (``error_budget_summary.csv``), J along the straight segments from the learned T (``budget_segments.csv``)
    and the learned T's shape relative to the oracle (``budget_shapes.csv``)."""

    runs: pd.DataFrame
    summary: pd.DataFrame
    segments: pd.DataFrame
    shapes: pd.DataFrame


def budget_tables(budgets: dict) -> BudgetTables:
    from replication.experiments.mechanism import SEGMENT_ENDS, SHAPE

    rows, segments, shapes = [], [], []
    for (reading, series, placement, seed), (run, budget) in budgets.items():
        where = {"reading": reading, "series": series, "back_m": placement.back, "right_m": placement.right,
                 "angle_deg": placement.angle_deg, "seed": seed}
        if not budget.seen:
            rows += [{**where, "part": part, "j": np.nan, **dict.fromkeys(BUDGET_SCORES, np.nan)}
                     for part in (*BUDGET_PARTS, *BUDGET_SEARCHES)]
            continue
        searches = {"minimiser_from_learned": (budget.scores["from_learned"], budget.from_learned.end.j),
                    "minimiser_from_region": (budget.scores["from_region"], budget.from_region.end.j)}
        found = {"oracle_affine": (run.scores["oracle_affine"], np.nan),
                 "region_affine": (run.scores["region_affine"], budget.from_region.j_start),
                 "minimiser": min(searches.values(), key=lambda pair: pair[1]),
                 "learned": (run.scores["td"], budget.j_learned), **searches}
        rows += [{**where, "part": part, "j": j, **{k: getattr(score, k) for k in BUDGET_SCORES}}
                 for part, (score, j) in found.items()]
        for k, end in enumerate(SEGMENT_ENDS):
            segments += [{**where, "segment": f"learned to {end}", "t": t, "j": j}
                         for t, j in zip(budget.segment_t, budget.segment_j[k], strict=True)]
        shapes.append({**where, **dict(zip(SHAPE, budget.learned_shape.tolist(), strict=True)),
                       "stretch_major": budget.learned_stretch[0], "stretch_minor": budget.learned_stretch[1],
                       "shear": budget.learned_shear,
                       **{f"barrier_to_{end}": _barrier(budget.segment_j[k]) for k, end in enumerate(SEGMENT_ENDS)}})
    runs = pd.DataFrame(rows)
    summary = []
    for key, group in runs.groupby(PLACEMENT_KEYS, sort=False):
        medians = group.groupby("part", sort=False)[[*BUDGET_SCORES, "j"]].median()
        j = group.pivot_table(index="seed", columns="part", values="j", dropna=False)
        row = {**dict(zip(PLACEMENT_KEYS, key, strict=True)), "seeds": group.seed.nunique()}
        for part in (*BUDGET_PARTS, *BUDGET_SEARCHES):
            row.update({f"{part}_{score}": medians.loc[part, score] for score in (*BUDGET_SCORES, "j")})
        trapped = j.minimiser_from_learned > j.minimiser_from_region * (1 + TRAPPED_BY) if len(j.columns) else j
        row["trapped_seeds"] = int(trapped.sum()) if len(j.columns) else 0
        steps, before = {}, 0.0
        for part in BUDGET_PARTS:
            steps[part] = row[f"{part}_rms_cells"] - before
            before = row[f"{part}_rms_cells"]
        row.update({f"step_{part}": value for part, value in steps.items()})
        finite = {part: v for part, v in steps.items() if np.isfinite(v)}
        row["dominant"] = max(finite, key=finite.get) if finite else ""
        row["order"] = " < ".join(sorted(BUDGET_PARTS, key=lambda p: row[f"{p}_rms_cells"])) if finite else ""
        summary.append(row)
    return BudgetTables(runs, pd.DataFrame(summary), pd.DataFrame(segments), pd.DataFrame(shapes))


def _barrier(j: np.ndarray) -> float:
    """How far J rises along a segment above the higher of its two ends (0: no barrier between them)."""
    return float(max(np.max(j) - max(j[0], j[-1]), 0.0)) if np.isfinite(j).all() else float("nan")


def visibility_summary(sweep_table: pd.DataFrame) -> pd.DataFrame:
    """Per reading and placement (decision 19): the share of the triangle's frames and of the demonstrations' frames
    the observer sees (medians over the seeds), and in how many seeds it sees the whole triangle."""
    td = sweep_table[sweep_table.method == "td"]
    return (td.groupby(PLACEMENT_KEYS, sort=False)
            .agg(seeds=("seed", "size"), triangle_visible=("visible_fraction", "median"),
                 triangle_whole=("visible_fraction", lambda v: int((v == 1.0).sum())),
                 demos_visible=("demos_visible_fraction", "median"))
            .reset_index())


#: The placements of the traps the budget looks at (decision 20): the rotations where the learned error stays
#: high, and those where the learned triangles flatten.
TRAPS = {"30-45 degrees": (30.0, 45.0), "90 degrees and beyond": (90.0, 180.0)}


PART_WORDS = {"oracle_affine": "the model class", "region_affine": "what the demonstrations teach",
              "minimiser": "the objective's bias", "learned": "the learning's gap"}


#: The parts of the budget as Fig. S-budget's legend names them.
PART_LEGEND = {"oracle_affine": "oracle affine (model class)", "region_affine": "region affine (the demonstrations)",
               "minimiser": "J's minimiser, the lower of two searches (the objective)",
               "minimiser_from_learned": "J's minimiser searched from the learned T",
               "minimiser_from_region": "J's minimiser searched from the region affine",
               "learned": "learned T (the learning)"}


def trap_curves(segments: pd.DataFrame) -> dict[str, dict[float, pd.Series]]:
    """J along each segment relative to J at the learned T, median over the seeds (indexed by the position t from
    0 to 1), at the default reading's rotations that fall in :data:`TRAPS`; by segment, then angle."""
    here = segments[(segments.reading == "default") & (segments.series == "rotation")]
    angles = [a for low, high in TRAPS.values() for a in sorted(here.angle_deg.unique()) if low <= a <= high]
    curves = {}
    for segment in ("learned to region", "learned to oracle"):
        curves[segment] = {}
        for angle in angles:
            rows = here[(here.angle_deg == angle) & (here.segment == segment)]
            start = rows[rows.t == 0].set_index("seed").j
            curves[segment][angle] = rows.assign(j=rows.j / rows.seed.map(start)).groupby("t").j.median()
    return curves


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
    fig6 = rotation[np.isclose(rotation.angle_deg, FIG6.angle_deg)]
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
class InView:
    """A placement where the footnote-3 view watches the whole triangle in every seed and learning still ends
    worse than no learning: what the budget says instead."""

    where: str
    learned_rms: float  # the learned T's median triangle error [cells]
    identity_rms: float  # the identity's [cells]
    cause: str  # the budget's largest step there, in words (PART_WORDS), or "" where it has none
    trapped: int  # seeds whose learned T sits in a worse local minimum of J
    seeds: int


@dataclass(frozen=True)
class WhyFindings:
    """The section's findings on visibility (None without the footnote-3 view), the budget, and the placements where
    the footnote-3 view sees everything and learning fails regardless (``in_view``)."""

    visibility: VisibilityFindings | None
    budget: BudgetFindings
    in_view: tuple[InView, ...] = ()


def in_view_failures(visible: pd.DataFrame, sweep: pd.DataFrame, budget: pd.DataFrame,
                     reading: str = FOOTNOTE) -> tuple[InView, ...]:
    """Where, under ``reading``, the triangle is whole in view in every seed (``visibility_summary.csv``), the TD
    method fails (a cross: under half its seeds succeed) and the learned T's median error is above the identity's
    (``sweep_summary.csv``): there visibility is not the cause, and the budget's largest step
    (``error_budget_summary.csv``) names what is."""
    keys = ["series", "back_m", "right_m", "angle_deg"]
    seen = visible[(visible.reading == reading) & (visible.triangle_whole == visible.seeds)]
    here = sweep[sweep.reading == reading]
    td = here[(here.method == "td") & (here.success_rate < SUCCESS_RATE)][[*keys, "median_rms_cells"]]  # crosses
    identity = here[here.method == "identity"][[*keys, "median_rms_cells"]].rename(
        columns={"median_rms_cells": "identity_rms_cells"})
    parts = budget[budget.reading == reading][[*keys, "dominant", "trapped_seeds", "seeds"]]
    rows = seen[keys].merge(td, on=keys).merge(identity, on=keys).merge(parts, on=keys, how="left")
    worse = rows[rows.median_rms_cells > rows.identity_rms_cells]
    return tuple(InView(where(r), float(r.median_rms_cells), float(r.identity_rms_cells),
                        PART_WORDS.get(r.dominant, "") if isinstance(r.dominant, str) else "",
                        int(r.trapped_seeds) if r.trapped_seeds == r.trapped_seeds else 0,
                        int(r.seeds) if r.seeds == r.seeds else 0) for r in worse.itertuples())


def why_findings(table: pd.DataFrame, visible: pd.DataFrame, budget: BudgetTables,
                 sweep: pd.DataFrame | None = None) -> WhyFindings:
    seen = visibility_findings(table, visible) if FOOTNOTE in set(visible.reading) else None
    in_view = () if seen is None or sweep is None else in_view_failures(visible, sweep, budget.summary)
    return WhyFindings(seen, budget_findings(budget), in_view)


#: The readings of the error budget (decision 20): the default under both views (decision 19).
BUDGET_READINGS = ("default", sweeps.FOOTNOTE)


def _budgets(ctx: StageContext) -> dict[tuple, tuple[RunResult, mechanism.Budget]]:
    """Decision 20 at every sweep placement and seed, under both views of the default reading: each run with its
    budget; keyed by (reading, series, placement, seed)."""
    sweep, configs = ctx.result("sweep"), sweeps.readings(ctx.config)
    keys, calls, runs = [], [], []
    for name in (n for n in BUDGET_READINGS if n in configs):
        for (series, placement), placed in zip(sweep.placements, sweep.runs[name], strict=True):
            for run in placed:
                keys.append((name, series, placement, run.spec.seed))
                calls.append((configs[name], mechanism.BudgetSpec(placement, run.spec.seed)))
                runs.append(run)
    budgets = ctx.compute("budget", calls, "error budget")
    return {key: (run, budget) for key, run, budget in zip(keys, runs, budgets, strict=True)}


#: The report section this study fills.
SECTION = "budget"
SCRIPT = "replication/studies/budget.py"
TABLES = (
    Table("visibility", "visibility", lambda table: table,
          caption="Decision 19: the readings of footnote 3's \"0.2 m away\", whether Fig. 5 is within each, the "
                  "parallel offset of each limit, and the head the rule derives."),
    Table("visibility_summary", "visibility-summary", lambda table: table, show=False,
          caption="The share of the triangle and of the demonstrations the observer sees, per reading and placement "
                  "(medians over the seeds), and in how many seeds it sees the whole triangle."),
    Table("error_budget", "budget-tables", lambda budget: budget.runs, show=False,
          caption="Decision 20, every run: the triangle error and shape of each part of the budget, and J there."),
    Table("error_budget_summary", "budget-tables", lambda budget: budget.summary, show=False,
          caption="Decision 20 per placement: the medians of each part, the steps between them, the part with the "
                  "largest step, and the parts in order of error."),
    Table("budget_segments", "budget-tables", lambda budget: budget.segments, show=False,
          caption="J along the straight segments from the learned T to the region affine and to the oracle, every "
                  "run."),
    Table("budget_shapes", "budget-tables", lambda budget: budget.shapes, show=False,
          caption="The learned T relative to the oracle (shift, scale, rotation, shear) and the barriers of J on the "
                  "segments, every run."),
)
STAGES = (
    Stage("visibility", lambda ctx: visibility.visibility_table(ctx.config)),
    Stage("visibility-summary", lambda ctx: visibility_summary(ctx.result("sweep").table()),
          needs=("sweep",)),
    Stage("budgets", _budgets, needs=("sweep", "budget")),
    Stage("budget-tables", lambda ctx: budget_tables(ctx.result("budgets")), needs=("budgets",)),
    Stage("findings-budget", lambda ctx: why_findings(
        ctx.result("visibility"), ctx.result("visibility-summary"), ctx.result("budget-tables"),
        ctx.result("sweep-summary")), needs=("visibility", "visibility-summary", "budget-tables", "sweep-summary")),
    tables_stage("write-budget", SECTION, SCRIPT, TABLES),
)

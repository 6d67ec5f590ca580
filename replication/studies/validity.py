"""Criteria with a validity check (decision 24) and a functional criterion that sees the view (decision 25).

Decision 24.  A criterion of a placement's success can judge the TD method there only if it tells a good map from
a bad one there.  For every criterion (geometric, decisions 15 and 21; imitation as registered, decision 22; the
functional criterion, decision 25), reading and placement, ``criteria_validity.csv`` tabulates how the baselines
fare: the oracle homography, the oracle affine, the region affine, J's minimiser, the collapsed triangle and the
identity.  The criterion *judges* a placement only where the oracle affine passes it and both the collapsed
triangle and the identity fail it (the identity's condition waived at the control, where it is the exact map).
Elsewhere the claims' verdict there is "not judgeable by this criterion", with the reason
(:func:`judgeable`).  A baseline passes the geometric criterion when at least ``claims.SUCCESS_RATE`` of its seeds
pass the triangle test; it passes the imitation or the functional criterion when the lower end of the exact 95%
interval of its success over its episodes is at least ``evaluation.imitation_bound``, as the learned T must.

Decision 25.  Every episode is run again from the reachable pose nearest to where the map puts the start
(:mod:`replication.experiments.functional`); it succeeds when it touches the demonstrated object and its path stays
within ``d`` cells of the true self-view path.  ``d`` is the smallest value at which the oracle homography succeeds
in at least ``evaluation.functional_oracle_share`` of the episodes at every placement where the triangle is seen
whole in every seed (:func:`calibrate_d`): a function of the oracle homography's episodes only, computed in every
build before any TD result is judged by it, never from the learned T's episodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import functional
from replication.experiments.mechanism import BudgetSpec
from replication.experiments.results import RunSpec
from replication.seeding import stage_rng
from replication.sim.geometry import SELF, Placement
from replication.studies.budget import BUDGET_READINGS
from replication.studies.claims import SUCCESS_RATE
from replication.studies.runs import at_place_and_seed, at_use_placements
from replication.studies.stats import PLACEMENT_KEYS, binomial_interval, cluster_rate_ci, episode_rows

#: The criteria the validity check is applied to, as the claims name them.
CHECKED = ("geometric", "imitation", "functional")
#: The baselines of the validity check, in the table's order; the first three conditions decide (decision 24).
BASELINES = ("oracle_homography", "oracle_affine", "region_affine", "minimiser", "collapsed", "identity")


def calibrate_d(episodes: pd.DataFrame, seen: pd.DataFrame, share: float) -> tuple[float, pd.DataFrame]:
    """Decision 25's d: per placement where the triangle is seen whole (``seen``: placement keys with a boolean
    ``whole``), the smallest d at which at least ``share`` of the oracle homography's episodes touch the demonstrated
    object with their path within d cells of the true one (infinite where too few touch it); d is their largest.

    ``episodes`` holds, per episode, ``map``, ``touched`` (from the nearest reachable start) and
    ``excursion_cells``."""
    keys = [k for k in PLACEMENT_KEYS if k in episodes]
    oracle = episodes[episodes["map"] == "oracle_homography"].merge(seen[[*keys, "whole"]], on=keys)
    rows = []
    for key, group in oracle[oracle.whole].groupby(keys, sort=False):
        reach = np.sort(np.where(group.touched.to_numpy(bool), group.excursion_cells.to_numpy(float), np.inf))
        need = math.ceil(share * len(reach) - 1e-9)
        rows.append({**dict(zip(keys, key, strict=True)), "episodes": len(reach),
                     "touched": int(np.isfinite(reach).sum()), "needed": need,
                     "d_cells": float(reach[need - 1]) if need else 0.0})
    table = pd.DataFrame(rows, columns=[*keys, "episodes", "touched", "needed", "d_cells"])
    d = float(table.d_cells.max()) if len(table) else float("nan")
    table["sets_d"] = np.isclose(table.d_cells, d) if not np.isnan(d) else False  # an infinite d: where it is
    return d, table


def judgeable(passes: dict[str, bool | None], control: bool) -> tuple[bool, str]:
    """Decision 24 at one placement and criterion: whether the criterion judges it, and why not (empty if it does).

    ``passes`` maps a baseline to whether it passes the criterion there (None: it cannot be formed there)."""
    reasons = []
    oracle = passes.get("oracle_affine")
    if oracle is None:
        reasons.append("the oracle affine cannot be formed (too little of the triangle seen)")
    elif not oracle:
        reasons.append("the oracle affine fails it")
    if passes.get("collapsed"):
        reasons.append("the collapsed triangle passes it")
    if passes.get("identity") and not control:
        reasons.append("the identity passes it")
    return not reasons, "; ".join(reasons)


@dataclass(frozen=True)
class ValidityTables:
    """Decisions 24, 25: every episode from the nearest reachable start (``functional.csv.gz``), the calibration of
    d (``functional_calibration.csv``), per reading, placement and map both imitation criteria
    (``functional_summary.csv``), and the validity check (``criteria_validity.csv``); ``d`` itself."""

    episodes: pd.DataFrame
    calibration: pd.DataFrame
    summary: pd.DataFrame
    validity: pd.DataFrame
    d_cells: float


#: ``functional.csv.gz``'s columns after the episode's placement, seed, map, demonstration and object shown.
EPISODE_FIELDS = {"named": ("named", int), "reachable": ("reachable", bool), "registered": ("registered", bool),
                  "touched": ("touched", bool), "start_shift_cells": ("start_shift_cells", float),
                  "excursion_cells": ("excursion_cells", float)}


def _episodes(results: dict) -> pd.DataFrame:
    return pd.DataFrame(episode_rows(results, EPISODE_FIELDS, "named"))


def _summary(config, episodes: pd.DataFrame) -> pd.DataFrame:
    bound = config.evaluation.imitation_bound
    rng = stage_rng(config, "bootstrap", "functional")
    rows = []
    for key, group in episodes.groupby([*PLACEMENT_KEYS, "map"], sort=False):
        row = dict(zip([*PLACEMENT_KEYS, "map"], key, strict=True))
        row.update(seeds=group.seed.nunique(), episodes=len(group),
                   unreachable_start=float((~group.reachable).mean()),
                   start_shift_median_cells=float(group.start_shift_cells.median()),
                   excursion_median_cells=float(group.excursion_cells.median()))
        for criterion, column in (("registered", "registered"), ("functional", "functional")):
            k = int(group[column].sum())
            low, high = binomial_interval(k, len(group))
            counts = group.groupby("seed")[column].agg(["sum", "size"])
            c_low, c_high = cluster_rate_ci(counts["sum"].to_numpy(), counts["size"].to_numpy(),
                                            config.evaluation.bootstrap, rng)
            row.update({f"{criterion}_successes": k, criterion: k / len(group), f"{criterion}_lo": low,
                        f"{criterion}_hi": high, f"{criterion}_cluster_lo": c_low,
                        f"{criterion}_cluster_hi": c_high, f"{criterion}_met": bool(low >= bound)})
        rows.append(row)
    return pd.DataFrame(rows)


def _geometric_rates(sweep_table: pd.DataFrame, budgets: dict) -> pd.DataFrame:
    """Per reading, placement and baseline: the share of seeds whose triangle passes (decisions 15, 21)."""
    rows = [{**dict(zip(PLACEMENT_KEYS, key[:-1], strict=True)), "map": key[-1], "rate": float(group.success.mean())}
            for key, group in sweep_table.groupby([*PLACEMENT_KEYS, "method"], sort=False)]
    found: dict[tuple, list[bool]] = {}
    for (reading, series, placement, _), (_, budget) in budgets.items():
        if budget.seen:
            best = min(("from_learned", "from_region"),
                       key=lambda k: (budget.from_learned if k == "from_learned" else budget.from_region).end.j)
            found.setdefault((reading, series, placement.back, placement.right, placement.angle_deg), []).append(
                bool(budget.scores[best].success))
    rows += [{**dict(zip(PLACEMENT_KEYS, key, strict=True)), "map": "minimiser", "rate": float(np.mean(v))}
             for key, v in found.items()]
    table = pd.DataFrame(rows)
    table["map"] = table["map"].replace({"td": "learned"})
    return table


def validity_table(geometric: pd.DataFrame, summary: pd.DataFrame) -> pd.DataFrame:
    """``criteria_validity.csv``: per criterion, reading and placement, each baseline's rate and whether it passes,
    and whether the criterion judges the placement (decision 24), with the reason where it does not."""
    rates = {"geometric": geometric.assign(passes=geometric.rate >= SUCCESS_RATE)}
    for criterion, prefix in (("imitation", "registered"), ("functional", "functional")):
        rates[criterion] = summary[[*PLACEMENT_KEYS, "map"]].assign(rate=summary[prefix],
                                                                     passes=summary[f"{prefix}_met"])
    rows = []
    for criterion in CHECKED:
        table = rates[criterion]
        for key, group in table.groupby(PLACEMENT_KEYS, sort=False):
            where = dict(zip(PLACEMENT_KEYS, key, strict=True))
            by = group.set_index("map")
            passes = {b: (bool(by.passes[b]) if b in by.index and np.isfinite(by.rate[b]) else None) for b in BASELINES}
            control = Placement(where["angle_deg"], where["back_m"], where["right_m"]) == SELF
            ok, reason = judgeable(passes, control)
            rows.append({"criterion": criterion, **where,
                         **{f"{b}_rate": (float(by.rate[b]) if b in by.index else np.nan) for b in BASELINES},
                         **{f"{b}_passes": passes[b] for b in BASELINES},
                         "learned_rate": float(by.rate["learned"]) if "learned" in by.index else np.nan,
                         "judgeable": ok, "reason": reason})
    return pd.DataFrame(rows)


def validity_tables(config, results: dict, sweep_table: pd.DataFrame, budgets: dict) -> ValidityTables:
    """The tables of decisions 24 and 25 from the episodes of every map, the sweep's runs and the error budgets."""
    episodes = _episodes(results)
    td = sweep_table[sweep_table.method == "td"]
    seen = td.groupby(PLACEMENT_KEYS, sort=False).visible_fraction.agg(lambda v: bool((v == 1.0).all()))
    seen = seen.rename("whole").reset_index()
    d, calibration = calibrate_d(episodes, seen, config.evaluation.functional_oracle_share)
    episodes["functional"] = episodes.touched & (episodes.excursion_cells <= d)
    summary = _summary(config, episodes)
    return ValidityTables(episodes, calibration, summary,
                          validity_table(_geometric_rates(sweep_table, budgets), summary), d)


@dataclass(frozen=True)
class Judged:
    """One criterion under one reading: the placements it can judge of those the claims cover (the control and the
    Figs. 5-6 extras left out), and the reasons of the rest, with their counts."""

    criterion: str
    reading: str
    judged: int
    placements: int
    reasons: tuple[tuple[str, int], ...]
    unjudged: tuple[str, ...]  # the placements it cannot judge


@dataclass(frozen=True)
class Side:
    """Under one reading, at the placements the claims cover: how often a map succeeds by decision 22 and by
    decision 25 (placements met, medians of the success rates)."""

    reading: str
    map: str
    placements: int
    registered_met: int
    functional_met: int
    registered_median: float
    functional_median: float
    unreachable_median: float


@dataclass(frozen=True)
class ValidityFindings:
    d_cells: float
    share: float
    calibrated: int  # placements the oracle homography calibrated d on
    d_set_at: tuple[str, ...]
    judged: tuple[Judged, ...]
    sides: tuple[Side, ...]


def _where(r) -> str:
    return f"{r.series} {r.angle_deg:g} deg" if r.series == "rotation" else f"{r.series} {r.right_m:g} m"


def validity_findings(tables: ValidityTables) -> ValidityFindings:
    """What the section states, every number from the tables of this build."""
    v = tables.validity
    claimed = v[(v.series != "figure") & ~((v.series == "rotation") & (v.angle_deg.abs() < 1e-9))]
    judged = []
    for (criterion, reading), group in claimed.groupby(["criterion", "reading"], sort=False):
        left = group[~group.judgeable]
        reasons = left.reason.str.split("; ").explode().value_counts()
        judged.append(Judged(criterion, reading, int(group.judgeable.sum()), len(group),
                             tuple((str(k), int(n)) for k, n in reasons.items()),
                             tuple(_where(r) for r in left.itertuples())))
    s = tables.summary
    s = s[(s.series != "figure") & ~((s.series == "rotation") & (s.angle_deg.abs() < 1e-9))]
    sides = tuple(Side(reading, name, len(g), int(g.registered_met.sum()), int(g.functional_met.sum()),
                       float(g.registered.median()), float(g.functional.median()),
                       float(g.unreachable_start.median()))
                  for (reading, name), g in s.groupby(["reading", "map"], sort=False)
                  if name in ("learned", "oracle_homography", "oracle_affine", "collapsed", "identity"))
    c = tables.calibration
    return ValidityFindings(tables.d_cells, float("nan") if c.empty else float(c.needed.max() / c.episodes.max()),
                            len(c), tuple(f"{r.reading}, {_where(r)}" for r in c[c.sets_d].itertuples()),
                            tuple(judged), sides)


def _functional(ctx: StageContext) -> dict[tuple, functional.Functional]:
    """Every map's episodes (decisions 24, 25) at every placement of the sweep and the Figs. 5-6 placements, under
    every reading, with every seed's T; keyed by (reading, series, placement, seed)."""
    return at_use_placements(ctx, "functional", lambda reading, series, placement, seed: functional.FunctionalSpec(
        placement, seed, reading in BUDGET_READINGS and series != "figure"), "functional imitation")


def _inputs(spec: functional.FunctionalSpec) -> list[tuple[str, object]]:
    inputs = [("values", None), ("held-out", spec.seed), ("view-run", RunSpec(spec.placement, spec.seed))]
    return inputs + ([("budget", BudgetSpec(spec.placement, spec.seed))] if spec.minimiser else [])


#: The report section this study fills.
SECTION = "validity"
SCRIPT = "replication/studies/validity.py"
TABLES = (
    Table("functional", "validity-tables", lambda tables: tables.episodes, show=False, compressed=True,
          caption="Every imitation episode under every map, from the mapped start (decision 22) and from the nearest "
                  "reachable start (decision 25): whether the start was reachable, the shift to the start used, "
                  "whether it touched the demonstrated object, and its path's largest excursion from the true one."),
    Table("functional_calibration", "validity-tables", lambda tables: tables.calibration,
          caption="Decision 25's d: per placement where the triangle is seen whole, the smallest path bound at "
                  "which the oracle homography succeeds in {{ config.evaluation.functional_oracle_share | fmt('.0%') }} of "
                  "its episodes; d is the largest (sets_d)."),
    Table("functional_summary", "validity-tables", lambda tables: tables.summary, show=False,
          caption="Imitation per reading, placement and map under decision 22 as registered and under decision 25, "
                  "with exact 95% intervals over the episodes and seed-clustered ones."),
    Table("criteria_validity", "validity-tables", lambda tables: tables.validity, show=False,
          caption="Decision 24: per criterion, reading and placement, how each baseline fares, and whether the "
                  "criterion can judge the placement (the oracle affine passes; the collapsed triangle and the "
                  "identity fail), with the reason where it cannot."),
)
STAGES = (
    Stage("functional", functional.functional_imitation,
          reads=("scene", "perception", "value.gamma", "evaluation.imitation_demos", "evaluation.imitation_steps",
                 "evaluation.imitation_policy"),
          needs=("values", "held-out", "view-run", "budget"), result=functional.Functional,
          params=functional.FunctionalSpec, inputs=_inputs, renders=lambda config: True,
          locality=at_place_and_seed),
    Stage("functionals", _functional, reads=("evaluation.seeds", "evaluation.first_seed"),
          needs=("functional", "sweep")),
    Stage("validity-tables", lambda ctx: validity_tables(ctx.config, ctx.result("functionals"),
                                                         ctx.result("sweep").table(), ctx.result("budgets")),
          reads=("evaluation.functional_oracle_share", "evaluation.imitation_bound", "evaluation.bootstrap"),
          needs=("functionals", "sweep", "budgets")),
    Stage("findings-validity", lambda ctx: validity_findings(ctx.result("validity-tables")),
          needs=("validity-tables",)),
    tables_stage("write-validity", SECTION, SCRIPT, TABLES),
)

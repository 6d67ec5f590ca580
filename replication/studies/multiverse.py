"""The multiverse of silent choices (:mod:`replication.experiments.multiverse`): its stage, which ``python -m
replication multiverse`` (``nox -s multiverse``) runs apart from the full build and archives in
``results/multiverse/``; the judgement of its runs by the full run's criteria (:func:`replication.studies.claims.
criteria_text`), and the archived study's tables and findings: how many specifications reproduce each claim, where
the default and the paper-literal specifications fall, and which choice moves the outcome most (its largest spread
between the mean outcomes at its levels, :func:`main_effects`).  These rules were written before the multiverse
ran.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from replication.config import Config
from replication.engine import folders
from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import (
    multiverse,
    sweeps,
)
from replication.experiments.visibility import PaperLimits, paper_limits
from replication.paths import ARCHIVE_ROOT
from replication.sim.geometry import Placement
from replication.studies.claims import CLAIMS, CRITERIA, SUCCESS_RATE, _answer, boundary_verdicts, covered
from replication.studies.stats import binomial_interval

COMMAND = "python -m replication multiverse (nox -s multiverse)"


PLACEMENT_COLUMNS = ["series", "back_m", "right_m", "angle_deg"]


def placement_table(runs: pd.DataFrame, names: list[str], imitation_bound: float) -> pd.DataFrame:
    """``multiverse_placements.csv``: per specification and placement, the seeds' triangle tests and imitation, and
    whether the placement succeeded under each criterion."""
    rows = []
    for _, group in runs.groupby(["specification", *PLACEMENT_COLUMNS], sort=False):
        first = group.iloc[0]
        episodes, successes = int(group.episodes.sum()), int(group.imitation_successes.sum())
        low, high = binomial_interval(successes, episodes)
        rate = float(group.td_success.astype(bool).mean())
        rows.append({"specification": first.specification, **{n: first[n] for n in names},
                     **{c: first[c] for c in PLACEMENT_COLUMNS}, "seeds": len(group),
                     "td_successes": int(group.td_success.astype(bool).sum()), "td_success_rate": rate,
                     "median_rms_cells": float(np.median(group.td_rms_cells)), "episodes": episodes,
                     "imitation_successes": successes, "imitation_rate": successes / episodes if episodes else np.nan,
                     "imitation_lo": low, "imitation_hi": high, "geometric": bool(rate >= SUCCESS_RATE),
                     "imitation": bool(low >= imitation_bound)})
    return pd.DataFrame(rows)


def verdicts(placements: pd.DataFrame, names: list[str], limits: PaperLimits) -> pd.DataFrame:
    """``multiverse.csv``: per specification and criterion, the Fig. 8 verdict of every claim under the paper's
    ``limits`` and the share of claimed placements reproduced (the outcome of the specification curve)."""
    rows = []
    placements = placements[covered(_placed(placements), limits)]
    for name, group in placements.groupby("specification", sort=False):
        marks = np.array([limits.mark(r.series, r.right_m, r.angle_deg) == "success" for r in group.itertuples()])
        for criterion in CRITERIA:
            went = group[criterion].to_numpy(bool)
            row = {"specification": name, **{c: group[c].iloc[0] for c in names}, "criterion": criterion,
                   "placements": len(group), "reproduced": int((went == marks).sum()),
                   "share_reproduced": float((went == marks).mean())}
            answers = {claim.key: _answer(claim, group, limits, lambda rows, c=criterion: rows[c], lambda r: "")
                       for claim in CLAIMS}
            row |= boundary_verdicts({key: (a.verdict, a.passed, a.placements) for key, a in answers.items()})
            rows.append(row)
    return pd.DataFrame(rows)


def _placed(table: pd.DataFrame) -> list[tuple[str, Placement]]:
    return [(r.series, Placement(r.angle_deg, r.back_m, r.right_m)) for r in table.itertuples()]


def main_effects(table: pd.DataFrame, names: list[str]) -> pd.DataFrame:
    """Per criterion and choice: the mean outcome at each level, over every other choice, and the spread between
    the highest and the lowest (how much the choice moves the outcome)."""
    rows = []
    for criterion, group in table.groupby("criterion", sort=False):
        for name in names:
            means = group.groupby(group[name].astype(str), sort=False).share_reproduced.mean()
            rows.append({"criterion": criterion, "choice": name, "levels": " / ".join(means.index),
                         "mean_share": " / ".join(f"{m:.3f}" for m in means),
                         "effect": float(means.max() - means.min()), "best_level": str(means.idxmax())})
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class ClaimCount:
    claim: str
    title: str
    criterion: str
    reproduced: int  # specifications under which the claim is reproduced
    specifications: int


@dataclass(frozen=True)
class Effect:
    criterion: str
    choice: str
    effect: float  # the spread of the mean outcome between the choice's levels
    best_level: str
    levels: str
    means: str


@dataclass(frozen=True)
class Marked:
    """Where a named specification falls: its outcome under each criterion, and its rank (1 = best)."""

    name: str
    specification: str
    share: dict[str, float]
    rank: dict[str, int]


@dataclass(frozen=True)
class MultiverseStudy:
    commit: str
    generated: str
    seconds: float
    executor: str
    specifications: int
    placements: int
    seeds: int
    choices: tuple[str, ...]
    counts: tuple[ClaimCount, ...]
    best: dict[str, tuple[float, int]]  # criterion -> (the highest share reproduced, specifications reaching it)
    effects: tuple[Effect, ...]
    moves_most: dict[str, tuple[Effect, ...]]  # criterion -> the choices that move the outcome most (tied)
    marked: tuple[Marked, ...]


@dataclass(frozen=True)
class MultiverseFindings:
    command: str
    study: MultiverseStudy | None
    unreadable: str = ""


def marked_specifications(manifest: dict, table: pd.DataFrame) -> dict[str, str]:
    """The specifications the figure and the text mark, by label (the default and the paper-literal reading, as
    the command that made the multiverse named them), where the multiverse holds them."""
    held = set(table.specification)
    return {label: name for label, name in (manifest.get("marked") or {}).items() if name in held}


def multiverse_findings(archived) -> MultiverseFindings:
    if archived is None:
        return MultiverseFindings(COMMAND, None)
    tables, manifest = archived
    if tables is None:
        return MultiverseFindings(COMMAND, None, manifest["unreadable"])
    table, placements = tables["multiverse"], tables["multiverse_placements"]
    names = [str(n) for n in manifest.get("choices", [])]
    n_specs = int(table.specification.nunique())
    counts = tuple(ClaimCount(claim.key, claim.title, criterion, int((rows[claim.key] == "reproduced").sum()), len(rows))
                   for claim in CLAIMS for criterion in CRITERIA
                   for rows in [table[table.criterion == criterion]] if claim.key in table)
    best = {}
    for criterion in CRITERIA:
        rows = table[table.criterion == criterion]
        best[criterion] = (float(rows.share_reproduced.max()), int((rows.share_reproduced == rows.share_reproduced.max()).sum()))
    effects = tuple(Effect(r.criterion, r.choice, float(r.effect), str(r.best_level), str(r.levels), str(r.mean_share))
                    for r in main_effects(table, names).itertuples())
    moves = {}
    for criterion in CRITERIA:
        mine = [e for e in effects if e.criterion == criterion]
        if mine:
            top = max(e.effect for e in mine)
            moves[criterion] = tuple(e for e in mine if e.effect >= top - 1e-12)  # every choice tied at the top
    marked = []
    for label, spec in marked_specifications(manifest, table).items():
        share, rank = {}, {}
        for criterion in CRITERIA:
            rows = table[table.criterion == criterion]
            value = float(rows[rows.specification == spec].share_reproduced.iloc[0])
            share[criterion], rank[criterion] = value, int((rows.share_reproduced > value).sum()) + 1
        marked.append(Marked(label, spec, share, rank))
    seeds = int(placements.seeds.max()) if "seeds" in placements else 0
    return MultiverseFindings(COMMAND, MultiverseStudy(
        str(manifest.get("git_commit"))[:12], str(manifest.get("generated_utc")),
        float(manifest.get("seconds", float("nan"))), str(manifest.get("executor", "")), n_specs,
        int(table.placements.max()), seeds, tuple(names), counts, best, effects, moves, tuple(marked)))


DIRECTORY = ARCHIVE_ROOT / "multiverse"


#: Columns each archived table must have.
COLUMNS = {"multiverse": ["specification", "criterion", "share_reproduced"],
           "multiverse_placements": ["specification", *PLACEMENT_COLUMNS, *CRITERIA],
           "multiverse_runs": ["specification", *PLACEMENT_COLUMNS, "seed", "td_rms_cells"]}


def _check(name: str):
    def check(table: pd.DataFrame) -> None:
        missing = [c for c in COLUMNS[name] if c not in table]
        if missing or table.empty:
            raise ValueError(f"no column {', '.join(missing)}" if missing else "no rows")
    return check


def write(runs: pd.DataFrame, names: list[str], provenance: dict, seconds: float, executor: str,
          limits: PaperLimits, directory: Path = DIRECTORY, marked: dict[str, str] | None = None) -> Path:
    """The multiverse's runs, judged (:mod:`replication.studies.multiverse`) under the paper's ``limits``, and its
    manifest (``marked``: the specifications the report marks, by label; ``limits``, so that a later judgement
    uses the same)."""
    e = provenance["config"]["evaluation"]
    config = {k: v for k, v in e.items() if k.startswith("multiverse_") or k in ("first_seed", "imitation_bound",
                                                                                 "imitation_demos")}
    placements = placement_table(runs, names, e["imitation_bound"])
    return folders.write(directory, {"multiverse": verdicts(placements, names, limits),
                                     "multiverse_placements": placements, "multiverse_runs": runs},
                         provenance, seconds, COMMAND, config, choices=names, executor=executor, marked=marked or {},
                         limits=dataclasses.asdict(limits))


def rejudge(directory: Path = DIRECTORY, commit: str | None = None) -> Path:
    """The archived multiverse judged again by today's rules from its archived placements, without repeating a
    run: ``multiverse.csv`` rewritten, and the manifest records the commit that judged it (``judged_at``)."""
    archived = read_archived(directory)
    if archived is None or archived[0] is None:
        raise ValueError(f"directory={str(directory)!r} is not allowed: expected an archived, readable multiverse "
                         f"({'not run' if archived is None else archived[1].get('unreadable')})")
    tables, manifest = archived
    limits = PaperLimits(**manifest["limits"]) if "limits" in manifest else paper_limits(Config())
    judged = verdicts(tables["multiverse_placements"], [str(n) for n in manifest.get("choices", [])], limits)
    folders.rewrite(directory, {"multiverse": judged}, {**manifest, "judged_at": commit})
    return directory


def read_archived(directory: Path = DIRECTORY):
    """``(tables, manifest)``, None where the multiverse has not been run, or ``(None, {"unreadable": ...})``."""
    return folders.read(directory, {name: _check(name) for name in COLUMNS})


def _multiverse(ctx: StageContext) -> pd.DataFrame:
    """The multiverse of silent choices (:mod:`replication.experiments.multiverse`): per specification, placement of
    Fig. 8 that a claim covers, and seed (``evaluation.multiverse_seeds``), the triangle test and the imitation."""
    placed = sweeps.sweep_placements(ctx.config)
    claimed = [p for p, keep in zip(placed, covered(placed, paper_limits(ctx.config)), strict=True) if keep]
    return multiverse.run(ctx.compute, ctx.config, claimed)


#: The report section this study fills.
SECTION = "multiverse"
def _archived(name: str):
    """A table of the archived multiverse, or None where it has not been run or is damaged (the findings say
    which); ``multiverse_effects`` is computed from the archived verdicts."""
    def get(archived):
        if archived is None or archived[0] is None:
            return None
        tables, manifest = archived
        if name == "multiverse_effects":
            return main_effects(tables["multiverse"], [str(n) for n in manifest.get("choices", [])])
        return tables[name]
    return get


SCRIPT = "replication/studies/multiverse.py"
TABLES = (
    Table("multiverse", "archived-multiverse", _archived("multiverse"), show=False, archived=True,
          caption="The archived multiverse: per specification and criterion, the Fig. 8 verdict of every claim and "
                  "the share of claimed placements reproduced."),
    Table("multiverse_effects", "archived-multiverse", _archived("multiverse_effects"), archived=True,
          caption="How much each choice moves the outcome: the mean share of claimed placements reproduced at each "
                  "level, over every other choice, and the spread between them."),
)
STAGES = (
    Stage("archived-multiverse", lambda ctx: read_archived()),
    Stage("multiverse", _multiverse, reads=("evaluation.first_seed", "evaluation.multiverse_seeds",
                                            "evaluation.multiverse_demos", "evaluation.multiverse_betas",
                                            "evaluation.multiverse_coords", "evaluation.imitation_bound",
                                            "evaluation.parallel_right", "evaluation.parallel_back",
                                            "evaluation.angles"), needs=("view-run", "imitation")),
    Stage("findings-multiverse", lambda ctx: multiverse_findings(ctx.result("archived-multiverse")),
          needs=("archived-multiverse",)),
    tables_stage("write-multiverse", SECTION, SCRIPT, TABLES),
)

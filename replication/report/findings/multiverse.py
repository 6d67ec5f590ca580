"""The multiverse judged (:mod:`replication.experiments.multiverse`), and its findings from the archived study: how
many specifications reproduce each claim under each criterion, where the default and the paper-literal
specifications fall on the curve, and which choice moves the outcome most.

The judgement is the full run's (:mod:`replication.report.claims`): at a placement, **geometric** success is at
least ``SUCCESS_RATE`` of the seeds passing the triangle test, and success by **imitation** is the lower end of
the exact 95% interval of the learned T's imitation success at least ``evaluation.imitation_bound``; a claim is
reproduced when every placement it covers went the way the paper says.  The outcome of a specification is the share
of the claimed placements that went the way the paper says; the choice that moves it most is the one with the
largest spread between the mean outcomes at its levels (:func:`main_effects`).  These rules were written before the
multiverse ran.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.report.claims import CLAIMS, CRITERIA, SUCCESS_RATE, _answer, paper_mark
from replication.report.summaries import binomial_interval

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


def verdicts(placements: pd.DataFrame, names: list[str]) -> pd.DataFrame:
    """``multiverse.csv``: per specification and criterion, the Fig. 8 verdict of every claim and the share of
    claimed placements reproduced (the outcome of the specification curve)."""
    rows = []
    for name, group in placements.groupby("specification", sort=False):
        marks = np.array([paper_mark(r.series, r.right_m, r.angle_deg) == "success" for r in group.itertuples()])
        for criterion in CRITERIA:
            went = group[criterion].to_numpy(bool)
            row = {"specification": name, **{c: group[c].iloc[0] for c in names}, "criterion": criterion,
                   "placements": len(group), "reproduced": int((went == marks).sum()),
                   "share_reproduced": float((went == marks).mean())}
            for claim in CLAIMS:
                row[claim.key] = _answer(claim, group, lambda rows, c=criterion: rows[c], lambda r: "").verdict
            rows.append(row)
    return pd.DataFrame(rows)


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

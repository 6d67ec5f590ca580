"""Fig. 8 by use (decisions 22, 23): composer episodes that imitate held-out demonstrations with every seed's
learned T at every sweep placement and the Figs. 5-6 placements, the check of the imitation test with the exact
maps, and their tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import (
    recognition,
)
from replication.seeding import stage_rng
from replication.sim.geometry import SELF, Placement
from replication.studies.runs import at_use_placements
from replication.studies.stats import PLACEMENT_KEYS, cluster_rate_ci, episode_rows, figure_label, with_rate


@dataclass(frozen=True)
class ImitationTables:
    """Fig. 8 by use (decision 22): every imitation episode (``imitation.csv.gz``) and, per reading, placement and map,
    the success rate with its exact 95% interval and whether the placement succeeds by imitation
    (``imitation_summary.csv``)."""

    episodes: pd.DataFrame
    summary: pd.DataFrame
    policies: pd.DataFrame  # the check of decision 23: per policy and map at the control, success and interval


#: How an imitation episode ends, in the order it is decided (``imitation.csv.gz``'s ``outcome``).
IMITATION_OUTCOMES = ("success", "never seen", "nothing named", "unreachable start", "wrong object", "out of steps")


def _imitation_outcomes(imi: pd.DataFrame, max_steps: int) -> np.ndarray:
    """Each episode's outcome: it touched the object shown; the observer never saw the demonstration; it named no
    object; the start the map gives lies outside its own reach (no episode ran); it touched another object; or it
    ran out of steps without a touch."""
    return np.select(
        [imi.success, imi.start_error_cells.isna(), imi.recognised < 0, imi.steps == 0, imi.touched,
         imi.steps >= max_steps],
        list(IMITATION_OUTCOMES), default="other")


#: ``imitation.csv.gz``'s columns after the episode's placement, seed, map, demonstration and object shown.
EPISODE_FIELDS = {"recognised": ("recognised", int), "touched": ("touched", bool), "success": ("success", bool),
                  "start_error_cells": ("start_error_cells", float), "path_distance_cells": ("path_distance_cells", float),
                  "steps": ("steps", int)}


def imitation_tables(config, imitation: dict, policies: dict) -> ImitationTables:
    """Every episode, and per reading, placement and map: episodes, successes, the success rate with its exact 95%
    interval over the episodes (decision 22) and its seed-clustered one (decision 26), the range of the seeds' own rates, whether the lower bound reaches
    ``evaluation.imitation_bound`` (decision 22), the share named right, the median start error and path distance,
    and the share of each outcome."""
    episodes = pd.DataFrame(episode_rows(imitation, EPISODE_FIELDS, "success"))
    if len(episodes):
        episodes["outcome"] = _imitation_outcomes(episodes, config.evaluation.imitation_steps)
    summary = []
    rng = stage_rng(config, "bootstrap", "imitation")
    for key, group in episodes.groupby([*PLACEMENT_KEYS, "map"], sort=False):
        where = dict(zip([*PLACEMENT_KEYS, "map"], key, strict=True))
        per_seed = group.groupby("seed").success.mean()
        counts = group.groupby("seed").success.agg(["sum", "size"])
        cluster = cluster_rate_ci(counts["sum"].to_numpy(), counts["size"].to_numpy(), config.evaluation.bootstrap,
                                  rng)
        placement = Placement(where["angle_deg"], where["back_m"], where["right_m"])
        summary.append({**where, "configuration": figure_label(placement), "seeds": len(per_seed),
                        "success_cluster_lo": cluster[0], "success_cluster_hi": cluster[1],
                        "episodes": len(group), "successes": int(group.success.sum()),
                        "seed_rate_min": float(per_seed.min()), "seed_rate_max": float(per_seed.max()),
                        "recognised_right": float((group.recognised == group.demonstrated).mean()),
                        "start_error_median_cells": group.start_error_cells.median(),
                        "path_distance_median_cells": group.path_distance_cells.median(),
                        **{f"share_{outcome.replace(' ', '_')}": float((group.outcome == outcome).mean())
                           for outcome in (*IMITATION_OUTCOMES, "other")}})
    table = with_rate(pd.DataFrame(summary), "successes", "episodes")
    if len(table):
        table["criterion_met"] = table.success_lo >= config.evaluation.imitation_bound
        cluster = ["success_cluster_lo", "success_cluster_hi"]
        table = table[[c for c in table.columns if c not in cluster] + cluster]
    rows = []
    for policy in dict.fromkeys(p for p, _ in policies):
        for name in IMITATION_MAPS_EXACT:
            success = np.concatenate([result.success[name] for (p, _), result in policies.items() if p == policy])
            rows.append({"policy": policy, "default": policy == config.evaluation.imitation_policy, "map": name,
                         "episodes": len(success), "successes": int(success.sum())})
    return ImitationTables(episodes, table, with_rate(pd.DataFrame(rows), "successes", "episodes"))


#: The maps that are exact at the control (the observer in the demonstrator's place): the identity, and the oracle
#: homography, exact everywhere up to rounding.
IMITATION_MAPS_EXACT = ("identity", "oracle_homography")


def _imitation(ctx: StageContext) -> dict[tuple, recognition.Imitation]:
    """Fig. 8 by use: composer episodes imitating held-out demonstrations at every placement of the sweep and at
    the Figs. 5-6 placements, under both readings, with every seed's T; keyed by (reading, series, placement,
    seed)."""
    return at_use_placements(ctx, "imitation", lambda reading, series, placement, seed:
                             recognition.ImitationSpec(placement, seed), "imitation episodes")


def _imitation_policies(ctx: StageContext) -> dict[tuple, recognition.Imitation]:
    """The check of decision 23: every imitation policy at the control, where the identity (like the oracle
    homography everywhere) is the exact map, with every seed; keyed by (policy, seed)."""
    keys, calls = [], []
    for policy in recognition.POLICIES:
        config = ctx.config.replace(evaluation={"imitation_policy": policy})
        for seed in ctx.config.evaluation.seed_range:
            keys.append((policy, seed))
            calls.append((config, recognition.ImitationSpec(SELF, seed)))
    return dict(zip(keys, ctx.compute("imitation", calls, "imitation policies"), strict=True))


#: The report section this study fills.
SECTION = "sweeps"
SCRIPT = "replication/studies/imitation.py"
TABLES = (
    Table("imitation", "imitation-tables", lambda tables: tables.episodes, show=False, compressed=True,
          caption="Every imitation episode: the object shown and the one named, whether the composer episode touched "
                  "it, the start error and the path's distance from the true view of self."),
    Table("imitation_summary", "imitation-tables", lambda tables: tables.summary, show=False,
          caption="Imitation per reading, placement and map: success with its exact 95% interval over the episodes, "
                  "the seeds' own range, whether the placement succeeds by imitation, and how the episodes ended."),
    Table("imitation_policies", "imitation-tables", lambda tables: tables.policies,
          caption="The imitation test itself (decision 23): imitation with the exact maps at the control (the "
                  "identity there; the oracle homography), under each policy, with exact 95% intervals."),
)
STAGES = (
    Stage("imitations", _imitation, reads=("evaluation.seeds", "evaluation.first_seed",), needs=("imitation", "sweep")),
    Stage("imitation-policies", _imitation_policies, reads=("evaluation.seeds", "evaluation.first_seed",), needs=("imitation",)),
    Stage("imitation-tables", lambda ctx: imitation_tables(ctx.config, ctx.result("imitations"),
                                                                     ctx.result("imitation-policies")),
          reads=("evaluation.imitation_steps", "evaluation.imitation_bound", "evaluation.imitation_policy"),
          needs=("imitations", "imitation-policies")),
    tables_stage("write-imitation", SECTION, SCRIPT, TABLES),
)

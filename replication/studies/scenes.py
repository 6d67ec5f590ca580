"""The scene's part in the verdict (:mod:`replication.experiments.scenes`): the study's stage, which ``python -m
replication scenes`` (``nox -s scenes``) runs apart from the full build and archives in ``results/scenes/``, and the
archived study as every build reads, tables and states it.

Every scene is swept like the default reading: every placement of the sweep, ``evaluation.seeds`` seeds, the
triangle test, the error budget (J's minimiser, decision 20) and imitation under decisions 22 and 25 with the
baselines of the validity check (decision 24); each scene is judged by the claims' own rules, as a reading of its
own.  What the study states per scene, by rules written before it ran:

* the median over the claimed placements of the TD method's median error, of its median area ratio, of J's
  minimiser's and of the region affine's median errors;
* **the 30-45 degree trap persists** where learning ends worse than no learning (the learned T's median error above
  the identity's) at both 30 and 45 degrees;
* **the flattening from 90 degrees persists** where the learned triangle's median area ratio is below the shape
  guard's lower end (decision 21) at every angle from 90 degrees on;
* **the verdict depends on the scene** where a claim's verdict under a criterion is not the same in every scene.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from replication.engine import folders
from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import functional, scenes
from replication.experiments.mechanism import BudgetSpec
from replication.experiments.sweeps import sweep_placements
from replication.paths import ARCHIVE_ROOT
from replication.studies.claims import CLAIMS, JUDGED, claims, claims_table, paper_limits
from replication.studies.stats import PLACEMENT_KEYS
from replication.studies.sweeps import runs_at, sweep_summary
from replication.studies.validity import validity_tables

#: The maps each scene imitates with: the learned T and the baselines the validity check needs.
SCENE_MAPS = ("identity", "learned", "oracle_affine", "oracle_homography", "collapsed")
#: The angles of the trap the budget found at today's scene (decision 20), and where the flattening begins [deg].
TRAP_DEG = (30.0, 45.0)
FLAT_FROM_DEG = 90.0

DIRECTORY = ARCHIVE_ROOT / "scenes"
COMMAND = "python -m replication scenes (nox -s scenes)"
#: The archived tables, each with the columns it must have.
COLUMNS = {"scenes": ["scene", "layout", "camera_height_m", "td_median_rms_cells", "trap_persists",
                      "flattening_persists"],
           "scenes_summary": ["reading", "series", "method", "success_rate", "median_rms_cells"],
           "scenes_imitation": ["reading", "series", "map", "registered", "functional"],
           "scenes_validity": ["criterion", "reading", "judgeable"],
           "scenes_claims": ["key", "reading", "question", "verdict"],
           "scenes_runs": ["reading", "series", "seed", "method", "rms_cells"]}


def _scene_rows(config, configs: dict, summary: pd.DataFrame, budgets: pd.DataFrame, d: dict) -> pd.DataFrame:
    """``scenes.csv``: per scene, its layout and camera, and the statistics and persistence rules of the module."""
    low = config.evaluation.area_ratio_range[0]
    rows = []
    for name, scene_config in configs.items():
        here = summary[summary.reading == name]
        claimed = here[~((here.series == "rotation") & (here.angle_deg.abs() < 1e-9))]
        by = {m: claimed[claimed.method == m] for m in ("td", "identity", "region_affine")}
        rot = here[(here.series == "rotation")]
        td_rot, id_rot = (rot[rot.method == m].set_index("angle_deg") for m in ("td", "identity"))
        trap = all(a in td_rot.index and td_rot.median_rms_cells[a] > id_rot.median_rms_cells[a] for a in TRAP_DEG)
        flat = td_rot[td_rot.index >= FLAT_FROM_DEG - 1e-9]
        minimiser = budgets[budgets.reading == name]
        xy = np.asarray(scene_config.scene.object_xy, float)
        rows.append({"scene": name, "layout": name.rsplit(", camera", 1)[0],
                     "camera_height_m": scene_config.scene.camera_height,
                     "object_xy": ";".join(f"{x:.4f},{y:.4f}" for x, y in xy),
                     "triangle_area_cm2": scenes.triangle_area(xy) * 1e4,
                     "td_median_rms_cells": float(by["td"].median_rms_cells.median()),
                     "td_succeeding": int((by["td"].success_rate >= 0.5).sum()), "placements": len(by["td"]),
                     "identity_median_rms_cells": float(by["identity"].median_rms_cells.median()),
                     "td_median_area_ratio": float(by["td"].median_area_ratio.median()),
                     "region_affine_median_rms_cells": float(by["region_affine"].median_rms_cells.median()),
                     "minimiser_median_rms_cells": float(minimiser.rms_cells.median()),
                     "minimiser_median_area_ratio": float(minimiser.area_ratio.median()),
                     "trap_persists": bool(trap),
                     "flattening_persists": bool(len(flat) and (flat.median_area_ratio < low).all()),
                     "d_cells": d[name]})
    return pd.DataFrame(rows)


def _budget_rows(budgets: dict) -> pd.DataFrame:
    rows = []
    for (reading, series, placement, seed), (_, budget) in budgets.items():
        if budget.seen:
            key = min(("from_learned", "from_region"),
                      key=lambda k: (budget.from_learned if k == "from_learned" else budget.from_region).end.j)
            score = budget.scores[key]
            rows.append({"reading": reading, "series": series, "back_m": placement.back, "right_m": placement.right,
                         "angle_deg": placement.angle_deg, "seed": seed, "rms_cells": score.rms_cells,
                         "area_ratio": score.area_ratio})
    return pd.DataFrame(rows, columns=[*PLACEMENT_KEYS, "seed", "rms_cells", "area_ratio"])


def _scenes(ctx: StageContext) -> dict[str, pd.DataFrame]:
    """Every scene of the study at every placement of the sweep with every seed: the triangle tests, the budgets,
    the imitation under decisions 22 and 25, and the claims judged per scene; the study's tables by name."""
    config, e = ctx.config, ctx.config.evaluation
    configs = scenes.scene_configs(config)
    placed = sweep_placements(config)
    sweep = runs_at(ctx, placed, configs, "scenes: learning")
    where = [(name, series, p, seed) for name in configs for series, p in placed for seed in e.seed_range]
    budgets = dict(zip(where, zip(
        (run for name in configs for runs in sweep.runs[name] for run in runs),
        ctx.compute("budget", [(configs[n], BudgetSpec(p, s)) for n, _, p, s in where], "scenes: error budget"),
        strict=True), strict=True))
    imitated = dict(zip(where, ctx.compute(
        "functional", [(configs[n], functional.FunctionalSpec(p, s, False, SCENE_MAPS)) for n, _, p, s in where],
        "scenes: imitation"), strict=True))
    table, summary = sweep.table(), sweep_summary(config, sweep, "bootstrap-scenes")
    # each scene is a world of its own: its own calibration of d (decision 25) and validity check (decision 24)
    checked = {name: validity_tables(config, {k: v for k, v in imitated.items() if k[0] == name},
                                     table[table.reading == name], {k: v for k, v in budgets.items() if k[0] == name})
               for name in configs}
    episodes = pd.concat([v.summary for v in checked.values()], ignore_index=True)
    validity = pd.concat([v.validity for v in checked.values()], ignore_index=True)
    registered = episodes.rename(columns={"registered": "success_rate", "registered_lo": "success_lo",
                                          "registered_hi": "success_hi", "registered_met": "criterion_met"})
    rows = claims(None, summary, registered, None, e.imitation_bound, paper_limits(config), validity, episodes)
    return {"scenes": _scene_rows(config, configs, summary, _budget_rows(budgets),
                                  {name: v.d_cells for name, v in checked.items()}),
            "scenes_summary": summary, "scenes_imitation": episodes, "scenes_validity": validity,
            "scenes_claims": claims_table(rows), "scenes_runs": table[table.method == "td"]}  # the baselines: summary


def write(tables: dict[str, pd.DataFrame], provenance: dict, seconds: float, directory: Path = DIRECTORY) -> Path:
    """The study's tables and manifest, each written atomically."""
    e = provenance["config"]["evaluation"]
    config = {k: v for k, v in e.items() if k.startswith("scene_") or k in ("seeds", "first_seed", "imitation_bound",
                                                                            "imitation_demos", "parallel_right",
                                                                            "angles")}
    return folders.write(directory, tables, provenance, seconds, COMMAND, config)


def _check(name: str):
    def check(table: pd.DataFrame) -> None:
        missing = [c for c in COLUMNS[name] if c not in table]
        if missing or table.empty:
            raise ValueError(f"no column {', '.join(missing)}" if missing else "no rows")
    return check


def read_archived(directory: Path = DIRECTORY):
    """``(tables, manifest)``, None where the study has not been run, or ``(None, {"unreadable": ...})``."""
    return folders.read(directory, {name: _check(name) for name in COLUMNS})


@dataclass(frozen=True)
class Dependence:
    """One claim under one criterion across the scenes: the verdicts, and the scenes that gave each."""

    key: str
    title: str
    criterion: str
    verdicts: tuple[tuple[str, tuple[str, ...]], ...]  # (verdict, scenes)

    @property
    def depends(self) -> bool:
        return len(self.verdicts) > 1


@dataclass(frozen=True)
class ScenesFindings:
    command: str
    study: dict | None  # commit, generated, seconds, scenes, d
    rows: tuple = ()  # scenes.csv's rows
    dependences: tuple[Dependence, ...] = ()
    unreadable: str = ""


def scenes_findings(archived) -> ScenesFindings:
    """The archived study, as the section states it."""
    if archived is None:
        return ScenesFindings(COMMAND, None)
    tables, manifest = archived
    if tables is None:
        return ScenesFindings(COMMAND, None, unreadable=manifest["unreadable"])
    table, verdicts = tables["scenes"], tables["scenes_claims"]
    out = []
    for claim in CLAIMS:
        for criterion in JUDGED:
            rows = verdicts[(verdicts.key == claim.key) & (verdicts.question == criterion)]
            if rows.empty:
                continue
            groups = tuple((str(v), tuple(str(s) for s in g.reading)) for v, g in rows.groupby("verdict", sort=False))
            out.append(Dependence(claim.key, claim.title, criterion, groups))
    study = {"commit": str(manifest.get("git_commit"))[:12], "generated": str(manifest.get("generated_utc")),
             "seconds": float(manifest.get("seconds", float("nan"))), "scenes": len(table),
             "layouts": int(table.layout.nunique()),
             "heights": tuple(float(h) for h in sorted(table.camera_height_m.unique()))}
    return ScenesFindings(COMMAND, study, tuple(table.itertuples(index=False)), tuple(out))


def _archived(name: str):
    def get(archived):
        return None if archived is None or archived[0] is None else archived[0][name]
    return get


#: The report section this study fills.
SECTION = "scenes"
SCRIPT = "replication/studies/scenes.py"
TABLES = (
    Table("scenes", "archived-scenes", _archived("scenes"), archived=True,
          caption="The archived scene study: per scene, its layout and camera height, the medians over the claimed "
                  "placements of the TD method's error and area ratio, of J's minimiser and of the region affine, "
                  "and whether the 30-45 degree trap and the flattening from 90 degrees persist."),
    Table("scenes_claims", "archived-scenes", _archived("scenes_claims"), show=False, archived=True,
          caption="The archived scene study: every claim's verdict per scene and criterion, by the claims' rules."),
    Table("scenes_summary", "archived-scenes", _archived("scenes_summary"), show=False, archived=True,
          caption="The archived scene study: per scene, placement and method, success and median error."),
    Table("scenes_imitation", "archived-scenes", _archived("scenes_imitation"), show=False, archived=True,
          caption="The archived scene study: imitation per scene, placement and map under decisions 22 and 25."),
    Table("scenes_validity", "archived-scenes", _archived("scenes_validity"), show=False, archived=True,
          caption="The archived scene study: the validity check (decision 24) per scene, criterion and placement."),
)
STAGES = (
    Stage("scenes", _scenes, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.parallel_right",
                                    "evaluation.parallel_back", "evaluation.angles", "evaluation.scene_layouts",
                                    "evaluation.scene_layout_seed", "evaluation.scene_camera_heights",
                                    "evaluation.functional_oracle_share", "evaluation.imitation_bound",
                                    "evaluation.bootstrap"),
          needs=("view-run", "budget", "functional")),
    Stage("archived-scenes", lambda ctx: read_archived()),
    Stage("findings-scenes", lambda ctx: scenes_findings(ctx.result("archived-scenes")), needs=("archived-scenes",)),
    tables_stage("write-scenes", SECTION, SCRIPT, TABLES),
)

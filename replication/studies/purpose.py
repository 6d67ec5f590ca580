"""What the learned view is for, beyond the paper: recognition of the observed behaviour (Sec. II-C, step 4),
robustness of learning to noisy and lost observations, their tables and findings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from replication.engine.pipeline import Stage, StageContext
from replication.engine.tables import Table, tables_stage
from replication.experiments import (
    recognition,
    sweeps,
)
from replication.experiments.recognition import RULES
from replication.experiments.results import RunResult, RunSpec
from replication.seeding import stage_rng
from replication.sim.geometry import FIGURE_PLACEMENTS
from replication.studies.imitation import IMITATION_OUTCOMES
from replication.studies.runs import judged_placements, values_and_heldout
from replication.studies.stats import binomial_interval, bootstrap_ci, mean_ci, seeds_text


@dataclass(frozen=True)
class PurposeTables:
    """Beyond the paper: recognition and robustness (``recognition.csv.gz``, ``robustness.csv``), per run, and
    summarised over the seeds with bootstrap 95% intervals (success rates: exact intervals)."""

    recognition: pd.DataFrame  # reading, series, placement, seed, rule, map, fraction, accuracy (+ earliness rows)
    recognition_summary: pd.DataFrame
    robustness: pd.DataFrame  # reading, kind, noise, drop, configuration, seed, rms_cells, identity, accuracies
    robustness_summary: pd.DataFrame


def purpose_tables(config, recognition: dict, robustness: dict) -> PurposeTables:
    from replication.experiments.recognition import FRACTIONS, RULES

    rng = stage_rng(config, "bootstrap", "purpose")
    rows = []
    for (reading, series, placement, seed), result in recognition.items():
        where = {"reading": reading, "series": series, "back_m": placement.back, "right_m": placement.right,
                 "angle_deg": placement.angle_deg, "seed": seed}
        for (rule, name), accuracy in result.accuracy.items():
            rows += [{**where, "rule": rule, "map": name, "fraction": f, "accuracy": a}
                     for f, a in zip(FRACTIONS, accuracy, strict=True)]
            rows.append({**where, "rule": rule, "map": name, "fraction": float("nan"),
                         "accuracy": result.recognised[rule, name], "earliness": result.earliness[rule, name]})
    rec = pd.DataFrame(rows)
    keys = ["reading", "series", "back_m", "right_m", "angle_deg", "rule", "map", "fraction"]
    summary = []
    for key, group in rec[rec.fraction.notna()].groupby(keys, sort=False):
        mean, lo, hi = mean_ci(group.accuracy, config, rng)
        summary.append({**dict(zip(keys, key, strict=True)), "seeds": len(group), "accuracy": mean,
                        "accuracy_lo": lo, "accuracy_hi": hi})
    for key, group in rec[rec.fraction.isna()].groupby(keys[:-1], sort=False):
        mean, lo, hi = mean_ci(group.earliness, config, rng)
        summary.append({**dict(zip(keys[:-1], key, strict=True)), "fraction": "earliness", "seeds": len(group),
                        "accuracy": mean, "accuracy_lo": lo, "accuracy_hi": hi})
    rows = []
    half = FRACTIONS.index(0.5)
    for (reading, kind, noise, drop, label, seed), (run, result) in robustness.items():
        row = {"reading": reading, "kind": kind, "noise_cells": noise, "drop_fraction": drop,
               "configuration": label, "seed": seed, "rms_cells": run.scores["td"].rms_cells,
               "identity_rms_cells": run.scores["identity"].rms_cells, "success": run.scores["td"].success}
        for rule in RULES:
            row[f"accuracy_half_{rule}"] = result.accuracy[rule, "learned"][half]
            row[f"identity_accuracy_half_{rule}"] = result.accuracy[rule, "identity"][half]
        rows.append(row)
    rob = pd.DataFrame(rows)
    rob_summary = []
    for key, group in rob.groupby(["reading", "kind", "noise_cells", "drop_fraction", "configuration"], sort=False):
        errors = group.rms_cells.fillna(np.inf).to_numpy(float)
        e_lo, e_hi = bootstrap_ci(errors, np.median, config.evaluation.bootstrap, rng)
        row = {"reading": key[0], "kind": key[1], "noise_cells": key[2], "drop_fraction": key[3],
               "configuration": key[4], "seeds": len(group), "median_rms_cells": float(np.median(errors)),
               "median_lo": e_lo, "median_hi": e_hi, "identity_rms_cells": float(group.identity_rms_cells.median()),
               "beats_identity": bool(np.median(errors) < group.identity_rms_cells.median()),
               "successes": int(group.success.sum()), "success_rate": float(group.success.mean())}
        row["success_lo"], row["success_hi"] = binomial_interval(row["successes"], len(group))
        for rule in RULES:
            mean, lo, hi = mean_ci(group[f"accuracy_half_{rule}"], config, rng)
            row.update({f"accuracy_half_{rule}": mean, f"accuracy_half_{rule}_lo": lo,
                        f"accuracy_half_{rule}_hi": hi,
                        f"identity_accuracy_half_{rule}": float(group[f"identity_accuracy_half_{rule}"].mean())})
        rob_summary.append(row)
    return PurposeTables(rec, pd.DataFrame(summary), rob, pd.DataFrame(rob_summary))


#: The readings the section reports, and their names in sentences (the footnote-3 view is the budget's).
READINGS = {"default": "default reading", "paper-literal": "paper-literal reading"}


PLACEMENTS = {"fig5": "Fig. 5 placement", "fig6": "Fig. 6 placement"}


RULE_TEXT = {"highest": "highest value now", "rising": "value rising most often"}


MAP_TITLES = {"learned": "learned T", "identity": "identity", "oracle_affine": "oracle affine"}


IMITATION_TITLES = {**MAP_TITLES, "oracle_homography": "oracle homography"}


FAILURE_TEXT = {"never seen": "the observer saw no frame of the demonstration",
                "nothing named": "the rule named no object",
                "unreachable start": "the start the map gives lies outside the observer's own reach, so no episode runs",
                "wrong object": "it touched another object", "out of steps": "it ran out of steps without a touch",
                "other": "any other end"}


HALF = 0.5


@dataclass(frozen=True)
class Interval:
    value: float
    lo: float
    hi: float


@dataclass(frozen=True)
class RecognitionRow:
    reading: str
    placement: str
    rule: str
    at_half: tuple[Interval, ...]  # per map of MAP_TITLES
    earliness: tuple[float, ...]


@dataclass(frozen=True)
class RuleOverSweep:
    rule: str
    end_mean: float
    at_least_identity: int
    placements: int


@dataclass(frozen=True)
class SweepRecognition:
    reading: str
    placements: int
    rules: tuple[RuleOverSweep, ...]


@dataclass(frozen=True)
class ImitationRow:
    reading: str
    placement: str
    map: str
    success: Interval
    named_right: float
    shares: tuple[float, ...]  # per failure of ImitationFindings.failures
    start_error: float
    path_distance: float


@dataclass(frozen=True)
class FailureShare:
    map: str
    never_fails: bool
    share: float
    worst: str


@dataclass(frozen=True)
class ImitationFindings:
    rule: str
    policy: str
    steps: int
    episodes: int
    demos: int
    seeds: int
    failures: tuple[tuple[str, str], ...]  # (outcome, what it means) that some episode took
    rows: tuple[ImitationRow, ...]
    reading: str
    failure_shares: tuple[FailureShare, ...]


@dataclass(frozen=True)
class RobustnessRow:
    reading: str
    placement: str
    condition: str
    error: Interval
    identity: float
    beats: bool
    accuracies: tuple[Interval, ...]  # per rule


@dataclass(frozen=True)
class RobustnessVerdict:
    reading: str
    placement: str
    kind: str
    verdict: str  # "never" (not even clean), "always" (every level), "fails"
    level: str  # the highest level tested ("always") or the first that fails ("fails")


@dataclass(frozen=True)
class Widest:
    """The robustness condition whose bootstrap interval of the median is widest, and why: its seeds that end
    farther from the truth than the identity (worse than not learning), whose share decides where a resampled
    median falls."""

    reading: str
    placement: str
    condition: str
    error: Interval
    seeds: int
    identity: float
    worse: tuple[float, ...]  # the errors of the seeds worse than the identity [cells], in order


@dataclass(frozen=True)
class Adds:
    reading: str
    half: tuple[tuple[float, float], ...]  # per figure placement: (learned, identity) accuracy at half
    learned_beats_identity: bool
    imitation: dict[str, float]  # mean success over the figure placements, by map
    robust: str  # "never", "always", "drops-not", "fails-at", "fails-first"
    noise_max: float
    noise_ok: float
    noise_fails: float
    drops_max: float
    drops_ok: bool


@dataclass(frozen=True)
class PurposeFindings:
    heldout_demos: int
    heldout_seed: int
    seeds: int
    rules: tuple[str, ...]
    maps: tuple[str, ...]
    recognition: tuple[RecognitionRow, ...]
    sweep: tuple[SweepRecognition, ...]
    imitation: ImitationFindings
    robustness: tuple[RobustnessRow, ...]
    verdicts: tuple[RobustnessVerdict, ...]
    widest: Widest | None
    rendered_frames: float
    adds: Adds


def figure_rows(summary: pd.DataFrame, reading: str, label: str) -> pd.DataFrame:
    placement = dict(FIGURE_PLACEMENTS)[label]
    return summary[(summary.reading == reading) & np.isclose(summary.back_m, placement.back)
                   & np.isclose(summary.right_m, placement.right) & np.isclose(summary.angle_deg, placement.angle_deg)]


def _interval(row, prefix: str) -> Interval:
    return Interval(float(row[prefix]), float(row[f"{prefix}_lo"]), float(row[f"{prefix}_hi"]))


def _recognition(summary: pd.DataFrame, readings: list[str]) -> tuple[RecognitionRow, ...]:
    rows = []
    for reading in readings:
        for label in PLACEMENTS:
            here = figure_rows(summary, reading, label)
            half = here[here.fraction.astype(str) == str(HALF)]
            early = here[here.fraction == "earliness"]
            for rule in RULES:
                at_half = tuple(_interval(half[(half["rule"] == rule) & (half["map"] == name)].iloc[0], "accuracy")
                                for name in MAP_TITLES)
                late = tuple(float(early[(early["rule"] == rule) & (early["map"] == name)].accuracy.iloc[0])
                             for name in MAP_TITLES)
                rows.append(RecognitionRow(READINGS[reading], PLACEMENTS[label], RULE_TEXT[rule], at_half, late))
    return tuple(rows)


def _sweep(summary: pd.DataFrame, reading: str) -> SweepRecognition:
    mine = summary[(summary.reading == reading) & (summary.series != "figure")]
    keys = ["series", "back_m", "right_m", "angle_deg", "rule"]
    half = mine[mine.fraction.astype(str) == str(HALF)].pivot_table(index=keys, columns="map",
                                                                    values="accuracy").reset_index()
    end = mine[(mine.fraction.astype(str) == "1.0") & (mine["map"] == "learned")]
    return SweepRecognition(READINGS[reading], end.groupby(keys[:-1]).ngroups, tuple(
        RuleOverSweep(RULE_TEXT[rule], float(end[end["rule"] == rule].accuracy.mean()),
                      int((w.learned >= w.identity).sum()), len(w)) for rule, w in half.groupby("rule", sort=False)))


def _failures(imitation: pd.DataFrame) -> list[str]:
    return [o for o in (*IMITATION_OUTCOMES[1:], "other")
            if f"share_{o.replace(' ', '_')}" in imitation and imitation[f"share_{o.replace(' ', '_')}"].max() > 0]


def _imitation(config, imitation: pd.DataFrame, readings: list[str]) -> ImitationFindings:
    imitation = imitation[imitation.configuration.isin(list(PLACEMENTS))]
    failures = _failures(imitation)
    rows = []
    for reading in readings:
        for label in PLACEMENTS:
            here = imitation[(imitation.reading == reading) & (imitation.configuration == label)].set_index("map")
            for name, title in IMITATION_TITLES.items():
                if name not in here.index:
                    continue
                r = here.loc[name]
                rows.append(ImitationRow(
                    READINGS[reading], PLACEMENTS[label], title,
                    Interval(float(r.success_rate), float(r.success_lo), float(r.success_hi)),
                    float(r.recognised_right), tuple(float(r[f"share_{o.replace(' ', '_')}"]) for o in failures),
                    float(r.start_error_median_cells), float(r.path_distance_median_cells)))
    first = imitation[imitation.reading == readings[0]]
    shares = []
    for name, title in IMITATION_TITLES.items():
        maps = first[first["map"] == name]
        failed = 1 - maps.share_success.mean()
        if failed <= 0:
            shares.append(FailureShare(title, True, 0.0, ""))
            continue
        per = {o: maps[f"share_{o.replace(' ', '_')}"].mean() for o in failures}
        worst = max(per, key=per.get)
        shares.append(FailureShare(title, False, float(per[worst] / failed), worst))
    e = config.evaluation
    return ImitationFindings(
        RULE_TEXT[RULES[0]], e.imitation_policy, e.imitation_steps,
        int(imitation.episodes.iloc[0]) if len(imitation) else 0, e.imitation_demos, e.seeds,
        tuple((o, FAILURE_TEXT[o]) for o in failures), tuple(rows), READINGS[readings[0]], tuple(shares))


def condition(row) -> str:
    if row.noise_cells == 0 and row.drop_fraction == 0:
        return "none"
    return f"noise sigma {row.noise_cells:g} cells" if row.kind == "noise" else f"{row.drop_fraction:.0%} of frames lost"


def _robustness(rob: pd.DataFrame, readings: list[str]) -> tuple[tuple[RobustnessRow, ...], tuple[RobustnessVerdict, ...]]:
    rows, verdicts = [], []
    for reading in readings:
        for label in PLACEMENTS:
            here = rob[(rob.reading == reading) & (rob.configuration == label)]
            clean = here[(here.noise_cells == 0) & (here.drop_fraction == 0)].iloc[0]
            for r in here.itertuples():
                rows.append(RobustnessRow(
                    READINGS[reading], PLACEMENTS[label], condition(r),
                    Interval(r.median_rms_cells, r.median_lo, r.median_hi), r.identity_rms_cells, bool(r.beats_identity),
                    tuple(Interval(*(getattr(r, f"accuracy_half_{rule}{x}") for x in ("", "_lo", "_hi")))
                          for rule in RULES)))
            for kind, x in (("noise", "noise_cells"), ("drop", "drop_fraction")):
                series = here[(here.kind == kind) & (here[x] > 0)].sort_values(x)
                failing = series[~series.beats_identity]
                if not clean.beats_identity:
                    verdicts.append(RobustnessVerdict(READINGS[reading], PLACEMENTS[label], kind, "never", ""))
                elif failing.empty:
                    verdicts.append(RobustnessVerdict(READINGS[reading], PLACEMENTS[label], kind, "always",
                                                      condition(series.iloc[-1])))
                else:
                    verdicts.append(RobustnessVerdict(READINGS[reading], PLACEMENTS[label], kind, "fails",
                                                      condition(failing.iloc[0])))
    return tuple(rows), tuple(verdicts)


def _widest(rob: pd.DataFrame, runs: pd.DataFrame) -> Widest | None:
    """The widest interval of the robustness summary, with its seeds worse than the identity."""
    if rob.empty:
        return None
    row = rob.loc[(rob.median_hi - rob.median_lo).idxmax()]
    keys = ["reading", "kind", "noise_cells", "drop_fraction", "configuration"]
    mine = runs[(runs[keys] == row[keys]).all(axis=1)]
    worse = np.sort(mine.rms_cells[mine.rms_cells > mine.identity_rms_cells].to_numpy(float))
    return Widest(READINGS[row.reading], PLACEMENTS[row.configuration], condition(row),
                  Interval(float(row.median_rms_cells), float(row.median_lo), float(row.median_hi)), len(mine),
                  float(row.identity_rms_cells), tuple(float(v) for v in worse))


def _adds(summary, imitation, rob, reading) -> Adds:
    half = []
    for label in PLACEMENTS:
        rows = figure_rows(summary, reading, label)
        rows = rows[(rows.fraction.astype(str) == str(HALF)) & (rows["rule"] == RULES[-1])].set_index("map")
        half.append((float(rows.accuracy["learned"]), float(rows.accuracy["identity"])))
    at_figures = imitation[(imitation.reading == reading) & imitation.configuration.isin(list(PLACEMENTS))]
    success = at_figures.groupby("map").success_rate.mean()
    noise = rob[(rob.reading == reading) & (rob.kind == "noise") & (rob.noise_cells > 0)]
    failing = noise[~noise.beats_identity].noise_cells
    clean = rob[(rob.reading == reading) & (rob.noise_cells == 0) & (rob.drop_fraction == 0)]
    drops = rob[(rob.reading == reading) & (rob.kind == "drop")]
    if not clean.beats_identity.all():
        robust = "never"
    elif failing.empty:
        robust = "always"
    elif (noise.noise_cells < failing.min()).any():
        robust = "fails-at"
    else:
        robust = "fails-first"
    below = noise[noise.noise_cells < failing.min()].noise_cells if len(failing) else noise.noise_cells
    return Adds(READINGS[reading], tuple(half), all(learned > ident for learned, ident in half),
                {k: float(v) for k, v in success.items()}, robust,
                float(noise.noise_cells.max()) if len(noise) else float("nan"),
                float(below.max()) if len(below) else float("nan"),
                float(failing.min()) if len(failing) else float("nan"),
                float(drops.drop_fraction.max()) if len(drops) else float("nan"),
                bool(len(drops) and drops.beats_identity.all()))


def purpose_findings(config, tables, imitation: pd.DataFrame, views: dict) -> PurposeFindings:
    """``tables``: the recognition and robustness tables; ``imitation``: ``imitation_summary.csv``; ``views``: the
    Figs. 5-6 runs (for how many frames learning from rendered images would render)."""
    summary, rob = tables.recognition_summary, tables.robustness_summary
    readings = [r for r in READINGS if r in set(summary.reading)]
    e = config.evaluation
    rows, verdicts = _robustness(rob, readings)
    frames = float(np.mean([run.demos * run.frames_per_demo for run in views.values()]))
    return PurposeFindings(
        e.heldout_demos, e.heldout_seed, e.seeds, tuple(RULE_TEXT[r] for r in RULES), tuple(MAP_TITLES.values()),
        _recognition(summary, readings), tuple(_sweep(summary, r) for r in readings),
        _imitation(config, imitation, readings), rows, verdicts, _widest(rob, tables.robustness), frames,
        _adds(summary, imitation, rob, readings[0]))


def _recognise_sweep(ctx: StageContext) -> dict[tuple, recognition.Recognition]:
    """Every sweep run's learned T (and the identity and the oracle affine) on its seed's held-out set, and at
    the Figs. 5-6 placements too where the sweep leaves them out (series ``figure``)."""
    sweep, out, seeds = ctx.result("sweep"), {}, ctx.config.evaluation.seed_range
    _, extra = judged_placements(sweep)
    for name, config in sweeps.readings(ctx.config).items():
        values, heldout = values_and_heldout(ctx, config)
        placed = list(zip(sweep.placements, sweep.runs[name], strict=True))
        if extra:
            runs_extra = ctx.compute("view-run", [(config, RunSpec(p, s)) for p in extra for s in seeds],
                                     "Figs. 5-6 placements")
            placed += [(("figure", p), runs_extra[i * len(seeds):(i + 1) * len(seeds)]) for i, p in enumerate(extra)]
        for (series, placement), runs_here in placed:
            for run in runs_here:
                out[name, series, placement, run.spec.seed] = recognition.recognise(config, values,
                                                                                    heldout[run.spec.seed], run)
    return out


def _robustness_runs(ctx: StageContext) -> dict[tuple, tuple[RunResult, recognition.Recognition]]:
    """Learning with noisy or lost observations at the Figs. 5-6 placements, and what it then recognises."""
    e, out = ctx.config.evaluation, {}
    conditions = [("noise", 0.0, 0.0)] + [("noise", x, 0.0) for x in e.noise_levels] + [("drop", 0.0, x)
                                                                                       for x in e.drop_levels]
    for name, base in sweeps.readings(ctx.config, views=False).items():
        values, heldout = values_and_heldout(ctx, base)
        keys, calls = [], []
        for kind, noise, drop in conditions:
            config = base.replace(perception={"noise_cells": noise, "drop_fraction": drop})
            for label, placement in FIGURE_PLACEMENTS:
                for seed in e.seed_range:
                    keys.append((name, kind, noise, drop, label, seed))
                    calls.append((config, RunSpec(placement, seed)))
        for key, run in zip(keys, ctx.compute("view-run", calls, f"robustness ({name})"), strict=True):
            out[key] = (run, recognition.recognise(base, values, heldout[run.spec.seed], run))
    return out


#: The report section this study fills.
SECTION = "purpose"
def seeds_line(config) -> str:
    """The seeds the purpose figures draw, as their made-by line states them."""
    return seeds_text(config.evaluation.seed_range, "each on its own held-out set")


SCRIPT = "replication/studies/purpose.py"
TABLES = (
    Table("recognition", "purpose-tables", lambda tables: tables.recognition, show=False, compressed=True,
          caption="Recognition per reading, placement, seed, rule and map: accuracy after each fraction observed; rows "
                  "with no fraction give the accuracy at the end and the earliness."),
    Table("recognition_summary", "purpose-tables", lambda tables: tables.recognition_summary, show=False,
          caption="Recognition accuracy (and earliness) over the seeds: mean and bootstrap 95% interval."),
    Table("robustness", "purpose-tables", lambda tables: tables.robustness, show=False,
          caption="Learning with noisy or lost observations, per reading, condition, placement and seed: triangle "
                  "error and recognition at half the trajectory."),
    Table("robustness_summary", "purpose-tables", lambda tables: tables.robustness_summary, show=False,
          caption="Robustness over the seeds: median triangle error (bootstrap 95% interval) against the identity's, "
                  "and recognition at half the trajectory."),
)
STAGES = (
    Stage("recognition", _recognise_sweep, reads=("evaluation.seeds", "evaluation.first_seed",), needs=("sweep", "values", "held-out", "view-run")),
    Stage("robustness", _robustness_runs, reads=("evaluation.seeds", "evaluation.first_seed", "evaluation.noise_levels", "evaluation.drop_levels"),
          needs=("view-run", "values", "held-out")),
    Stage("purpose-tables", lambda ctx: purpose_tables(
        ctx.config, ctx.result("recognition"), ctx.result("robustness")),
          reads=("evaluation.bootstrap", "seed"), needs=("recognition", "robustness")),
    Stage("findings-purpose", lambda ctx: purpose_findings(
        ctx.config, ctx.result("purpose-tables"), ctx.result("imitation-tables").summary, ctx.result("view-runs")),
          needs=("purpose-tables", "imitation-tables", "view-runs")),
    tables_stage("write-purpose", SECTION, SCRIPT, TABLES),
)

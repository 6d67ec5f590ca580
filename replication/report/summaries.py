"""Summaries of the stage results that the figures, the claims and the report read (Sec. III-B, Figs. 4-8).

Value learning against exact dynamic programming and the shape of the value
maps (Fig. 4); the Fig. 5-6 runs beside their baselines and the rendered
check; the ablation per variant; and the sweep per placement and method, with
seeded bootstrap 95% intervals (decision 16).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from replication.experiments.mechanism import MAPS, SHAPE, SLICES, Marker, ObjectiveResult
from replication.experiments.results import RenderedCheck, RunResult
from replication.experiments.sweeps import Ablation, Sweep
from replication.model.value import CellMDP, Values, dynamic_programming
from replication.seeding import stage_rng
from replication.sim.geometry import FIGURE_PLACEMENTS, Placement


def slope_profile(mdp: CellMDP, values: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Mean value drop per grid cell along the 8 compass directions from the goal's centre, within 6 cells."""
    grid = mdp.grid.grid
    v = values.reshape(grid, grid)
    rows, cols = np.nonzero(goal.reshape(grid, grid))
    r0, c0 = int(round(rows.mean())), int(round(cols.mean()))
    slopes = []
    for dr, dc in [(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)]:
        drops = []
        for k in range(1, 7):
            r, c = r0 + k * dr, c0 + k * dc
            if not (0 <= r < grid and 0 <= c < grid):
                break
            step = np.hypot(dr, dc)
            drops.append((v[r - dr, c - dc] - v[r, c]) / step)
        slopes.append(np.mean(drops) if drops else np.nan)
    return np.array(slopes)


@dataclass(frozen=True)
class ValuesSummary:
    """Fig. 4's numbers: per object, cells, sweeps, TD updates, the largest difference from exact DP, slopes."""

    table: pd.DataFrame  # values_summary.csv
    values: pd.DataFrame  # values.csv: object, grid row i, column j, V, reachable
    demonstrator_dp_diff: float  # the demonstrator's largest difference from DP, over its objects


def values_summary(config, values: Values) -> ValuesSummary:
    mdp, learned = values.observer.mdp, values.observer.learned
    grid = mdp.grid
    summary, rows = [], []
    for k, name in enumerate(mdp.object_names):
        dp = dynamic_programming(mdp, mdp.goals[k], config.value.gamma)
        slopes = slope_profile(mdp, learned.values[k], mdp.goals[k])
        summary.append({
            "object": name, "reachable_cells": int(mdp.reachable.sum()), "goal_cells": int(mdp.goals[k].sum()),
            "valued_cells": int((learned.values[k] > 0).sum()), "max_V": float(learned.values[k].max()),
            "sweeps": int(learned.sweeps[k]), "td_updates": int(learned.td_updates[k]),
            "max_abs_diff_from_DP": float(np.abs(dp - learned.values[k]).max()),
            "gentlest_slope_per_cell": float(np.nanmin(slopes)), "steepest_slope_per_cell": float(np.nanmax(slopes)),
        })
        for s in range(grid.n_states):
            rows.append({"object": name, "i": s // grid.grid, "j": s % grid.grid, "V": learned.values[k][s],
                         "reachable": bool(mdp.reachable[s])})
    demo = values.demonstrator
    demo_diff = max(float(np.abs(dynamic_programming(demo.mdp, g, config.value.gamma) - demo.learned.values[i]).max())
                    for i, g in enumerate(demo.mdp.goals))
    return ValuesSummary(pd.DataFrame(summary), pd.DataFrame(rows), demo_diff)


def view_summary(runs: dict[str, RunResult], checks: dict[str, RenderedCheck]) -> pd.DataFrame:
    """The Fig. 5-6 runs: final errors of the TD method and the baselines (cells), rho, and the rendered check."""
    rows = []
    for key, result in runs.items():
        check, score = checks[key], result.scores["td"]
        rows.append({
            "configuration": key, "seed": result.spec.seed, "perception": result.perception,
            "demos": result.demos, "td_steps": result.td_steps, "seconds": round(result.seconds, 1),
            "rho_median": round(result.rho_median, 3),
            **{f"{m}_rms_cells": s.rms_cells for m, s in result.scores.items()},
            "td_vertices_in_goal": score.vertices_in_goal, "td_success": score.success,
            "rendered_frames": check.frames, "rendered_vs_projected_max_px": check.max_px,
            "rendered_vs_projected_median_px": check.median_px,
            "td_rms_cells_rendered_triangle": check.td_rms_cells_rendered,
        })
    return pd.DataFrame(rows)


def ablation_summary(ablation: Ablation) -> pd.DataFrame:
    """Per variant and configuration: median final error, range, the identity's error, success with its exact 95%
    interval, corners in goal."""
    summary = (ablation.table().groupby(["variant", "configuration"], sort=False)
               .agg(median_rms_cells=("final_rms_cells", "median"), min_rms=("final_rms_cells", "min"),
                    max_rms=("final_rms_cells", "max"), identity_rms=("identity_rms_cells", "median"),
                    successes=("success", "sum"), runs=("success", "size"), corners_in_goal=("vertices_in_goal", "mean"))
               .reset_index())
    return with_rate(summary, "successes", "runs")


@functools.lru_cache(maxsize=4096)
def binomial_interval(successes: int, trials: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) interval of a success probability from ``successes`` of ``trials`` (decision 16):
    0 of 10 gives (0, 0.31), where a percentile bootstrap would give (0, 0)."""
    if trials == 0:
        return float("nan"), float("nan")
    interval = binomtest(int(successes), int(trials)).proportion_ci(level, method="exact")
    return float(interval.low), float(interval.high)


def with_rate(table: pd.DataFrame, successes: str, trials: str, prefix: str = "success") -> pd.DataFrame:
    """``table`` with ``{prefix}_rate`` and its exact 95% interval ``{prefix}_lo``, ``{prefix}_hi`` from two count
    columns."""
    if table.empty:
        return table.assign(**{f"{prefix}_{name}": [] for name in ("rate", "lo", "hi")})
    k, n = table[successes].to_numpy(int), table[trials].to_numpy(int)
    bounds = np.array([binomial_interval(int(a), int(b)) for a, b in zip(k, n, strict=True)]).reshape(-1, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = k / n
    return table.assign(**{f"{prefix}_rate": rate, f"{prefix}_lo": bounds[:, 0], f"{prefix}_hi": bounds[:, 1]})


def bootstrap_ci(values: np.ndarray, statistic, n: int, rng: np.random.Generator) -> tuple[float, float]:
    """Percentile bootstrap 95% interval of ``statistic`` (a numpy reduction taking ``axis``) over ``values``."""
    values = np.asarray(values, float)
    if values.size == 0:
        return float("nan"), float("nan")
    draws = rng.integers(0, values.size, size=(n, values.size))
    stats = statistic(values[draws], axis=1)
    # an unseen triangle counts as an infinite error: between infinities, take the nearest draw, not inf - inf
    method = "linear" if np.isfinite(stats).all() else "nearest"
    return (float(np.nanpercentile(stats, 2.5, method=method)), float(np.nanpercentile(stats, 97.5, method=method)))


def cluster_rate_ci(successes: np.ndarray, trials: np.ndarray, n: int, rng: np.random.Generator
                    ) -> tuple[float, float]:
    """Seed-clustered percentile-bootstrap 95% interval of a rate over episodes (decision 26): resample the seeds
    (each with its ``successes`` of ``trials`` episodes, which share one learned T), pool their episodes."""
    successes, trials = np.asarray(successes, float), np.asarray(trials, float)
    if successes.size == 0 or trials.sum() == 0:
        return float("nan"), float("nan")
    draws = rng.integers(0, successes.size, size=(n, successes.size))
    rates = successes[draws].sum(axis=1) / trials[draws].sum(axis=1)
    return float(np.percentile(rates, 2.5)), float(np.percentile(rates, 97.5))


#: The keys of a placement in the sweep's tables.
PLACEMENT_KEYS = ["reading", "series", "back_m", "right_m", "angle_deg"]


def sweep_summary(config, sweep: Sweep, name: str = "bootstrap") -> pd.DataFrame:
    """Per reading, series, placement and method: success rate with its exact 95% interval, the median error with
    a bootstrap 95% interval, and the median shape scores (decision 21)."""
    table = sweep.table()
    rng = stage_rng(config, name)
    rows = []
    keys = [*PLACEMENT_KEYS, "method"]
    for key, group in table.groupby(keys, sort=False):
        success = group["success"].to_numpy(bool)
        # an unseen triangle (NaN error) counts as failure and as an infinite error for the median
        errors = group["rms_cells"].fillna(np.inf).to_numpy(float)
        e_lo, e_hi = bootstrap_ci(errors, np.median, config.evaluation.bootstrap, rng)
        s_lo, s_hi = binomial_interval(success.sum(), len(success))
        rows.append({**dict(zip(keys, key, strict=True)), "seeds": len(group), "successes": int(success.sum()),
                     "success_rate": success.mean(), "success_lo": s_lo, "success_hi": s_hi,
                     "median_rms_cells": float(np.median(errors)), "median_lo": e_lo, "median_hi": e_hi,
                     "median_relative_corner_rms": float(group.relative_corner_rms.fillna(np.inf).median()),
                     "median_area_ratio": float(group.area_ratio.median()),
                     "median_procrustes": float(group.procrustes.fillna(1.0).median()),
                     "shape_ok_rate": float(group.shape_ok.mean())})
    return pd.DataFrame(rows)


#: The measures a success threshold can be put on: the RMS error in cells (decision 15) and the corners' RMS error
#: relative to the true triangle's size.
THRESHOLD_MEASURES = {"rms_cells": "threshold_cells", "relative_corner_rms": "relative_thresholds"}


def thresholds(config, measure: str) -> np.ndarray:
    """The thresholds of the curve on ``measure``, from its (from, to, step) field, and for the RMS error the
    chosen one (``evaluation.success_rms_cells``)."""
    e = config.evaluation
    low, high, step = getattr(e, THRESHOLD_MEASURES[measure])
    grid = np.round(low + step * np.arange(int(np.floor((high - low) / step + 1e-9)) + 1), 10)
    return np.union1d(grid, [e.success_rms_cells]) if measure == "rms_cells" else grid


def threshold_curve(config, sweep_table: pd.DataFrame) -> pd.DataFrame:
    """The TD method's success rate at every placement as a function of the threshold on each measure, the other
    conditions of success (corners in their goal regions, the shape guard) held (decisions 15, 21); with exact 95%
    intervals.  At the chosen RMS threshold it is the sweep summary's success rate."""
    td = sweep_table[sweep_table.method == "td"]
    rows = []
    for key, group in td.groupby(PLACEMENT_KEYS, sort=False):
        other = (group.vertices_in_goal.to_numpy() == 3) & group.shape_ok.to_numpy(bool)
        for measure in THRESHOLD_MEASURES:
            values = group[measure].fillna(np.inf).to_numpy(float)
            for threshold in thresholds(config, measure):
                rows.append({**dict(zip(PLACEMENT_KEYS, key, strict=True)), "measure": measure,
                             "threshold": float(threshold), "seeds": len(group),
                             "successes": int(np.sum(other & (values < threshold))),
                             "chosen": bool(measure == "rms_cells" and threshold == config.evaluation.success_rms_cells)})
    return with_rate(pd.DataFrame(rows), "successes", "seeds")


@dataclass(frozen=True)
class MechanismTables:
    """The tables of the mechanism section (``objective_*.csv``), one row per set and placement and reading."""

    slices: pd.DataFrame  # reading, configuration, seed, slice, value, j
    maps: pd.DataFrame  # reading, configuration, map, first, second, j_median (over the sets)
    minima: pd.DataFrame  # reading, configuration, seed, start, j_start, evaluations, j, rms_cells, shape
    markers: pd.DataFrame  # reading, configuration, seed, marker, j, rms_cells, shape
    terms: pd.DataFrame  # reading, configuration, seed, at, the parts of J and what V does along the paths
    variants: pd.DataFrame  # variant, configuration, seed, j_min, rms_cells (best start), oracle j and error


def _shape(marker: Marker) -> dict:
    return {"j": marker.j, "rms_cells": marker.rms_cells, **dict(zip(SHAPE, marker.shape.tolist(), strict=True))}


def mechanism_tables(objectives: dict[tuple, ObjectiveResult], learned: dict[tuple, dict[str, Marker]],
                     variants: dict[tuple, ObjectiveResult]) -> MechanismTables:
    slices, maps, minima, markers, terms = [], [], [], [], []
    grids: dict[tuple, list] = {}
    for (reading, label, seed), result in objectives.items():
        where = {"reading": reading, "configuration": label, "seed": seed}
        for name, values, js in zip(SLICES, result.slice_values, result.slice_j, strict=True):
            slices += [{**where, "slice": name, "value": v, "j": j} for v, j in zip(values, js, strict=True)]
        for (a, b), (first, second), j in zip(MAPS, result.map_values, result.map_j, strict=True):
            grids.setdefault((reading, label, f"{a} x {b}"), []).append((first, second, j))
        minima += [{**where, "start": m.start, "j_start": m.j_start, "evaluations": m.evaluations, **_shape(m.end)}
                   for m in result.minima]
        named = {**result.markers, **learned.get((reading, label, seed), {})}
        markers += [{**where, "marker": name, **_shape(marker)} for name, marker in named.items()]
        for at, t in result.terms.items():
            terms.append({**where, "at": at, "j": t.j, "j_touch": t.j_touch, "j_interior": t.j_interior,
                          "touch_share": t.touch_share, "steps": t.steps, "touches": t.touches,
                          "v_touch_mean": t.v_touch_mean, "v_touch_p10": t.v_touch_quantiles[0],
                          "v_touch_p50": t.v_touch_quantiles[1], "v_touch_p90": t.v_touch_quantiles[2],
                          "v_touch_at_one": t.v_touch_at_one, "rise_median": t.rise_median,
                          "rise_mean": t.rise_mean})
    for (reading, label, name), per_set in grids.items():
        first, second = per_set[0][0], per_set[0][1]
        median = np.median(np.stack([j for _, _, j in per_set]), axis=0)
        maps += [{"reading": reading, "configuration": label, "map": name, "first": x, "second": y, "j_median": median[i, k]}
                 for i, x in enumerate(first) for k, y in enumerate(second)]
    variant_rows = []
    for (variant, label, seed), result in variants.items():
        best = result.markers["minimiser"]
        variant_rows.append({"variant": variant, "configuration": label, "seed": seed, "j_min": best.j,
                             "rms_cells": best.rms_cells, "j_oracle": result.markers["oracle"].j,
                             "oracle_rms_cells": result.markers["oracle"].rms_cells})
    return MechanismTables(*(pd.DataFrame(rows) for rows in (slices, maps, minima, markers, terms, variant_rows)))


def minimiser_summary(tables: MechanismTables) -> pd.DataFrame:
    """Per reading and placement, over the sets: where J's best minimiser lies against the truth, and its shape,
    beside T*, the identity and each learner's final T."""
    m = tables.markers
    rows = []
    for (reading, label), group in m.groupby(["reading", "configuration"], sort=False):
        at = {name: g for name, g in group.groupby("marker", sort=False)}
        best = at["minimiser"]
        row = {"reading": reading, "configuration": label, "sets": len(best),
               "minimiser_rms_cells": best.rms_cells.median(), "minimiser_rms_min": best.rms_cells.min(),
               "minimiser_rms_max": best.rms_cells.max(), "minimiser_ty": best.ty.median(),
               "minimiser_sy": best.sy.median(), "minimiser_tx": best.tx.median(), "minimiser_sx": best.sx.median(),
               "j_min": best.j.median(), "j_oracle": at["oracle"].j.median(), "j_identity": at["identity"].j.median(),
               "oracle_rms_cells": at["oracle"].rms_cells.median(),
               "identity_rms_cells": at["identity"].rms_cells.median()}
        for name in at:
            if name.startswith("learned, "):
                learner = name.removeprefix("learned, ")
                row[f"learned_{learner}_rms_cells"] = at[name].rms_cells.median()
                row[f"learned_{learner}_j"] = at[name].j.median()
        rows.append(row)
    return pd.DataFrame(rows)


def terms_summary(tables: MechanismTables) -> pd.DataFrame:
    """Per reading, placement and where J is taken (the truth, T*): medians over the sets of J's parts."""
    columns = ["j", "j_touch", "j_interior", "touch_share", "v_touch_mean", "v_touch_at_one", "rise_median"]
    return tables.terms.groupby(["reading", "configuration", "at"], sort=False)[columns].median().reset_index()


def variants_summary(tables: MechanismTables) -> pd.DataFrame:
    """Per objective variant and placement: the median (and largest) error of J's minimiser over the sets."""
    return (tables.variants.groupby(["variant", "configuration"], sort=False)
            .agg(minimiser_rms_cells=("rms_cells", "median"), minimiser_rms_max=("rms_cells", "max"),
                 sets=("seed", "size")).reset_index())


@dataclass(frozen=True)
class PurposeTables:
    """Beyond the paper: recognition and robustness (``recognition.csv.gz``, ``robustness.csv``), per run, and
    summarised over the seeds with bootstrap 95% intervals (success rates: exact intervals)."""

    recognition: pd.DataFrame  # reading, series, placement, seed, rule, map, fraction, accuracy (+ earliness rows)
    recognition_summary: pd.DataFrame
    robustness: pd.DataFrame  # reading, kind, noise, drop, configuration, seed, rms_cells, identity, accuracies
    robustness_summary: pd.DataFrame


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


def _mean_ci(values: np.ndarray, config, rng) -> tuple[float, float, float]:
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if not values.size:
        return float("nan"), float("nan"), float("nan")
    lo, hi = bootstrap_ci(values, np.mean, config.evaluation.bootstrap, rng)
    return float(values.mean()), lo, hi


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
        mean, lo, hi = _mean_ci(group.accuracy, config, rng)
        summary.append({**dict(zip(keys, key, strict=True)), "seeds": len(group), "accuracy": mean,
                        "accuracy_lo": lo, "accuracy_hi": hi})
    for key, group in rec[rec.fraction.isna()].groupby(keys[:-1], sort=False):
        mean, lo, hi = _mean_ci(group.earliness, config, rng)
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
            mean, lo, hi = _mean_ci(group[f"accuracy_half_{rule}"], config, rng)
            row.update({f"accuracy_half_{rule}": mean, f"accuracy_half_{rule}_lo": lo,
                        f"accuracy_half_{rule}_hi": hi,
                        f"identity_accuracy_half_{rule}": float(group[f"identity_accuracy_half_{rule}"].mean())})
        rob_summary.append(row)
    return PurposeTables(rec, pd.DataFrame(summary), rob, pd.DataFrame(rob_summary))


def figure_label(placement: Placement) -> str:
    """``fig5`` or ``fig6`` where a placement is that of Fig. 5 or 6, else empty."""
    return next((label for label, p in FIGURE_PLACEMENTS if p == placement), "")


def imitation_tables(config, imitation: dict, policies: dict) -> ImitationTables:
    """Every episode, and per reading, placement and map: episodes, successes, the success rate with its exact 95%
    interval over the episodes (decision 22) and its seed-clustered one (decision 26), the range of the seeds' own rates, whether the lower bound reaches
    ``evaluation.imitation_bound`` (decision 22), the share named right, the median start error and path distance,
    and the share of each outcome."""
    rows = []
    for (reading, series, placement, seed), result in imitation.items():
        where = {"reading": reading, "series": series, "back_m": placement.back, "right_m": placement.right,
                 "angle_deg": placement.angle_deg, "seed": seed}
        for name in result.success:
            for d in range(len(result.demonstrated)):
                rows.append({**where, "map": name, "demo": d, "demonstrated": int(result.demonstrated[d]),
                             "recognised": int(result.recognised[name][d]), "touched": bool(result.touched[name][d]),
                             "success": bool(result.success[name][d]),
                             "start_error_cells": result.start_error_cells[name][d],
                             "path_distance_cells": result.path_distance_cells[name][d],
                             "steps": int(result.steps[name][d])})
    episodes = pd.DataFrame(rows)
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


def median_run(runs: list[RunResult]) -> RunResult:
    """The run of the median triangle error among a placement's seeds (the one Fig. 7 draws); unseen triangles
    count as infinitely far."""
    errors = np.array([r.scores["td"].rms_cells for r in runs])
    order = np.argsort(np.where(np.isfinite(errors), errors, np.inf), kind="stable")
    return runs[order[len(order) // 2]]


@dataclass(frozen=True)
class MechanismSummaries:
    """The mechanism's summaries over the sets, computed once for the figures, the findings and the report."""

    minima: pd.DataFrame  # objective_minimiser_summary.csv
    terms: pd.DataFrame  # objective_terms_summary.csv
    variants: pd.DataFrame  # objective_variants_summary.csv


def mechanism_summaries(tables: MechanismTables) -> MechanismSummaries:
    return MechanismSummaries(minimiser_summary(tables), terms_summary(tables), variants_summary(tables))

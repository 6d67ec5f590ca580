"""The statistics the studies share: exact binomial intervals, seeded bootstrap intervals over seeds and over
seed-clustered episodes (decision 16), the median seed of a placement, the placement keys of every summary, and
the seeds a figure states.
"""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from replication.experiments.results import RunResult
from replication.sim.geometry import FIGURE_PLACEMENTS, Placement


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


def episode_rows(results: dict, fields: dict[str, tuple[str, type]], maps: str) -> list[dict]:
    """One row per episode of per-map results keyed by (reading, series, placement, seed): the placement, seed,
    map, demonstration and the object shown, then each of ``fields`` (column -> (attribute, type)), read from the
    result's dict attribute of that name at the map and demonstration; ``maps`` names the attribute whose keys are
    the maps."""
    rows = []
    for (reading, series, placement, seed), result in results.items():
        where = {"reading": reading, "series": series, "back_m": placement.back, "right_m": placement.right,
                 "angle_deg": placement.angle_deg, "seed": seed}
        for name in getattr(result, maps):
            columns = {column: (getattr(result, attribute)[name], kind) for column, (attribute, kind) in fields.items()}
            for d in range(len(result.demonstrated)):
                rows.append({**where, "map": name, "demo": d, "demonstrated": int(result.demonstrated[d]),
                             **{column: kind(values[d]) for column, (values, kind) in columns.items()}})
    return rows


def mean_ci(values: np.ndarray, config, rng) -> tuple[float, float, float]:
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    if not values.size:
        return float("nan"), float("nan"), float("nan")
    lo, hi = bootstrap_ci(values, np.mean, config.evaluation.bootstrap, rng)
    return float(values.mean()), lo, hi


def figure_label(placement: Placement) -> str:
    """``fig5`` or ``fig6`` where a placement is that of Fig. 5 or 6, else empty."""
    return next((label for label, p in FIGURE_PLACEMENTS if p == placement), "")


def median_run(runs: list[RunResult]) -> RunResult:
    """The run of the median triangle error among a placement's seeds (the one Fig. 7 draws); unseen triangles
    count as infinitely far."""
    errors = np.array([r.scores["td"].rms_cells for r in runs])
    order = np.argsort(np.where(np.isfinite(errors), errors, np.inf), kind="stable")
    return runs[order[len(order) // 2]]


def seeds_text(seeds: range, what: str = "") -> str:
    """The seeds a figure draws, as its made-by line states them: from the configuration's range, so that
    ``evaluation.first_seed`` moves them."""
    span = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]}"
    return f"{span} {what}".strip()

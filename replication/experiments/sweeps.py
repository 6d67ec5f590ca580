"""What the runs of Figs. 5-8 and the ablation are: placements, seeds and variants, and their tables.

The series of Figs. 7-8 (parallel translation at the Fig. 5 back offset,
rotation around the table), the variants of the ablation of the choices that
decide whether view estimation works (decisions 3-4, 8, 10-11), and the
tables that list every run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import pandas as pd

from replication.config import Config
from replication.experiments.results import RunResult
from replication.experiments.selection import LITERAL, literal
from replication.experiments.visibility import footnote_reading
from replication.sim.geometry import FIGURE_PLACEMENTS, SELF, Placement, Scene

#: The placements of the mechanism and of the ablation: the control (the observer in the demonstrator's own
#: place, where T = I is right) and those of Figs. 5 and 6.
CONTROL_AND_FIGURES = (("control", SELF),) + FIGURE_PLACEMENTS


#: The reading of the default with the head of footnote 3 (decision 19), beside the wide view of the others.
FOOTNOTE = "footnote-3 view"


def readings(config: Config, views: bool = True) -> dict[str, Config]:
    """The readings swept: the run's configuration (the default), the paper-literal one beside it if it differs,
    and (``views``) the default with the footnote-3 view (decision 19) if the run's head is the wide view."""
    out = {"default": config}
    if literal(config) != config:
        out["paper-literal"] = literal(config)
    if views and config.scene.gaze == "objects":
        out[FOOTNOTE] = footnote_reading(config)
    return out


def parallel_offsets(config: Config) -> list[float]:
    """The parallel series' right offsets: ``evaluation.parallel_right``, from the first at which bodies clear."""
    offsets = []
    for right in config.evaluation.parallel_right:
        try:
            Scene(config.scene, Placement(0.0, config.evaluation.parallel_back, right), allow_self=False)
        except ValueError:
            continue
        offsets.append(float(right))
    return offsets


def sweep_placements(config: Config) -> list[tuple[str, Placement]]:
    """Both series of Figs. 7-8: parallel translation at the Fig. 5 back offset, and rotation around the table.

    Angle 0 is the observer in the demonstrator's own place: not physically
    possible (the bodies overlap), it is the control where T = I is right.
    """
    series = [("parallel", Placement(0.0, config.evaluation.parallel_back, r)) for r in parallel_offsets(config)]
    series += [("rotation", Placement(float(a))) for a in config.evaluation.angles]
    return series


def map_placements(config: Config) -> list[tuple[str, Placement]]:
    """The success map beyond the paper: a grid of back x right offsets (parallel) and of angles x extra distance
    from the table (rotation); placements where the bodies overlap are dropped (the control, angle 0 at the
    demonstrator's distance, is kept)."""
    e = config.evaluation
    grid = [("parallel", Placement(0.0, back, right)) for back in e.map_back for right in e.map_right]
    grid += [("rotation", Placement(angle, back, 0.0)) for back in e.map_distance for angle in e.map_angles]
    out = []
    for series, placement in grid:
        try:
            Scene(config.scene, placement, allow_self=True)
        except ValueError:
            continue
        out.append((series, placement))
    return out


@dataclass(frozen=True)
class Sweep:
    """Every placement of a set (both series of Figs. 7-8, or the map), each with its runs, under each reading."""

    placements: list[tuple[str, Placement]]
    runs: dict[str, list[list[RunResult]]]  # runs[reading][i][seed] at placements[i]

    def table(self) -> pd.DataFrame:
        """One row per reading, placement, seed and method (``sweep.csv``)."""
        rows = []
        for name, by_placement in self.runs.items():
            for (series, placement), runs in zip(self.placements, by_placement, strict=True):
                rows += _rows(name, series, placement, runs)
        return pd.DataFrame(rows)


def _rows(name: str, series: str, placement: Placement, runs: list[RunResult]) -> list[dict]:
    rows = []
    for result in runs:
        for method, score in result.scores.items():
            td = method == "td"
            rows.append({"reading": name, "series": series, "back_m": placement.back, "right_m": placement.right,
                         "angle_deg": placement.angle_deg, "seed": result.spec.seed, "method": method,
                         **dataclasses.asdict(score),
                         "demos_visible_fraction": result.visible_fraction_demos if td else float("nan"),
                         "demos": result.demos if td else 0,
                         "td_steps": result.td_steps if td else 0, "seconds": round(result.seconds, 3) if td else 0.0})
    return rows


def ablation_variants() -> dict[str, dict[str, dict[str, Any]]]:
    """Named variants: the grid of final-step reward x granularity x beta, and one-at-a-time extras.

    Each value is a ``Config.replace`` argument applied on top of the run's configuration,
    with ``view.demos`` set to ``evaluation.ablation_demos`` (:func:`variant_config`).
    """
    grid = {}
    for reward in ("observed", "literal"):
        for granularity in ("step", "demo"):
            for beta in (0.001, 0.003, 0.01):
                grid[f"{reward} / {granularity} / beta={beta:g}"] = {
                    "view": {"reward": reward, "granularity": granularity, "beta": beta}}
    extras = {
        "default, beta=0.05 (beyond the paper)": {"view": {"beta": 0.05}},
        "default, head fixed in the body": {"scene": {"gaze": "body"}},
        "default, rho=1.5 (demonstrator 1.5x faster)": {"view": {"speed_ratio": 1.5}},
        "default, starts anywhere the demonstrator reaches": {"view": {"start_region": "demonstrator"}},
        "default, T in pixels": {"view": {"coords": "pixels"}},
        "default, delta_phi=1e-4": {"view": {"delta_phi": 1e-4}},
        "default, delta_phi=1e-2": {"view": {"delta_phi": 1e-2}},
        "default, like-me demonstrations (control)": {"view": {"demonstrations": "like_me"}},
        "default, palm scaled with the body": {"scene": {"palm": "scaled"}},
        "default, palms of the observer's size": {"scene": {"palm": "equal"}},
        "default, T in normalised coordinates": {"view": {"coords": "normalised"}},
        "default, T standardised": {"view": {"coords": "standardised"}},
        "the paper-literal reading": LITERAL,
    }
    return {**grid, **extras}


def variant_config(config: Config, change: dict[str, dict[str, Any]]) -> Config:
    """The configuration of one ablation variant: ``change`` on top of ``config``, with the ablation's counts."""
    merged = {section: dict(values) for section, values in change.items()}
    merged.setdefault("view", {})["demos"] = config.evaluation.ablation_demos
    merged["view"].setdefault("eval_every", max(config.evaluation.ablation_demos // 10, 1))
    return config.replace(**merged)


def is_grid_variant(name: str) -> bool:
    """A variant of the grid (final-step reward / granularity / beta), not one of the one-at-a-time extras."""
    return name.count(" / ") == 2


@dataclass(frozen=True)
class Ablation:
    """Every variant's runs at the Fig. 5 and 6 placements, one per seed."""

    variants: list[str]
    runs: list[tuple[str, str, RunResult]]  # (variant, configuration, run)

    def table(self) -> pd.DataFrame:
        """One row per variant, configuration and seed (``view_ablation.csv``)."""
        rows = []
        for name, key, result in self.runs:
            score = result.scores["td"]
            rows.append({"variant": name, "configuration": key, "seed": result.spec.seed,
                         "final_rms_cells": score.rms_cells, "max_cells": score.max_cells,
                         "vertices_in_goal": score.vertices_in_goal, "success": score.success,
                         "identity_rms_cells": result.scores["identity"].rms_cells, "rho_median": result.rho_median,
                         "demos": result.demos, "td_steps": result.td_steps, "seconds": result.seconds})
        return pd.DataFrame(rows)

"""The readings of what the paper leaves open, and the rules that choose the default among them (decisions 17, 18).

The paper scales "the length of the arm, body and head" and says nothing of
the palm (decision 17), nor in which coordinates T acts, which fixes what its
beta = 0.01 means (decisions 3, 4, 18).  Two rules, written here before any
sweep was run and judged on demonstration sets disjoint from the sweep's
(``mechanism.seeds``), choose the default; neither looks at the paper's
claims, and neither is applied per placement.  The paper-literal reading
(palm scaled with the body, T in normalised image coordinates, beta = 0.01 as
printed) is swept beside the default.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from replication.config import Config
from replication.sim.geometry import FIGURE_PLACEMENTS

#: The paper-literal reading, the replication's default before the rules were applied.
LITERAL = {"scene": {"palm": "scaled"}, "view": {"coords": "normalised", "beta": 0.01}}

#: The rules, as the report states them (fixed before the sweeps were run).
RULES = (
    ("(i) palm reading, decision 17",
     "At the control placement (the observer in the demonstrator's own place, where T = I is right and nothing "
     "needs learning), search for J's minimiser under each palm reading, on each of the selection demonstration "
     "sets. Choose the reading whose best minimiser lies nearest the truth: the lower median triangle RMS error."),
    ("(ii) coordinates of T and beta, decisions 3, 4, 18",
     "Under the palm of rule (i), learn T by per-step eq. (7) from the identity with each candidate coordinate "
     "system and beta, at the Fig. 5 and Fig. 6 placements, on the same demonstration sets. Choose the candidate "
     "whose learned T ends nearest J's minimum: the lowest median of J(T learned) - J_min, where J_min is the "
     "lowest J the search found (or learning, if lower). Not the triangle error, and one choice for every "
     "placement."),
)


def literal(config: Config) -> Config:
    """The paper-literal reading of ``config``."""
    return config.replace(**LITERAL)


def reading(config: Config, change: dict[str, dict[str, Any]]) -> Config:
    return config.replace(**change)


#: The readings whose objective the mechanism section maps, as changes of the run's configuration.
OBJECTIVE_READINGS = {
    "palm scaled": {"scene": {"palm": "scaled"}},
    "palm equal": {"scene": {"palm": "equal"}},
    "like-me, palm scaled": {"scene": {"palm": "scaled"}, "view": {"demonstrations": "like_me"}},
}


@dataclass(frozen=True)
class Selection:
    """What the rules found, and what they choose."""

    palm_table: pd.DataFrame  # palm, seed, minimiser_rms_cells, j_min
    learning_table: pd.DataFrame  # coords, beta, configuration, seed, j_final, j_min, gap, learned_rms_cells
    palm: str
    coords: str
    beta: float

    def chosen(self, config: Config) -> dict[str, dict[str, Any]]:
        return {"scene": {"palm": self.palm}, "view": {"coords": self.coords, "beta": self.beta}}

    def agrees_with(self, config: Config) -> bool:
        """Whether ``config`` is the reading the rules choose."""
        return (config.scene.palm, config.view.coords, config.view.beta) == (self.palm, self.coords, self.beta)


def choose_palm(table: pd.DataFrame, palms: tuple[str, ...]) -> str:
    """Rule (i): the palm reading with the lower median minimiser error at the control (ties: the first)."""
    medians = table.groupby("palm", sort=False).minimiser_rms_cells.median()
    return min(palms, key=lambda p: (medians[p], palms.index(p)))


def choose_learner(table: pd.DataFrame, candidates: list[tuple[str, float]]) -> tuple[str, float]:
    """Rule (ii): the (coords, beta) with the lowest median of J(T learned) - J_min (ties: the first)."""
    medians = table.groupby(["coords", "beta"], sort=False).gap.median()
    return min(candidates, key=lambda c: (medians[c], candidates.index(c)))


#: The palm readings rule (i) chooses between (decision 17).
PALMS = ("scaled", "equal")


def candidates(config: Config) -> list[tuple[str, float]]:
    """The (coordinates, beta) among which rule (ii) chooses."""
    return [(c, b) for c in config.mechanism.coords_candidates for b in config.mechanism.beta_candidates]


def palm_table(config: Config, objectives: dict) -> pd.DataFrame:
    """Rule (i)'s evidence: J's minimiser at the control under each palm reading, per selection set."""
    return pd.DataFrame([{"palm": palm, "seed": seed,
                          "minimiser_rms_cells": objectives[f"palm {palm}", "control", seed].markers["minimiser"].rms_cells,
                          "j_min": objectives[f"palm {palm}", "control", seed].markers["minimiser"].j}
                         for palm in PALMS for seed in config.mechanism.seeds])


def learning_table(config: Config, palm: str, objectives: dict, learned: dict, at: dict) -> pd.DataFrame:
    """Rule (ii)'s evidence: for each candidate, placement and set, J at the learned T against J's minimum, the
    learned T's triangle error, and the conditioning of its coordinates."""
    half = np.array([config.scene.image_width, config.scene.image_height]) / 2
    rows = []
    for coords, beta in candidates(config):
        for label, _ in FIGURE_PLACEMENTS:
            for seed in config.mechanism.seeds:
                final = at[label, seed][f"{coords} / {beta:g}"]
                j_min = objectives[f"palm {palm}", label, seed].markers["minimiser"].j
                run = learned[coords, beta, label, seed]
                rows.append({"coords": coords, "beta": beta, "configuration": label, "seed": seed,
                             "j_final": final.j, "j_min": min(j_min, final.j), "gap": gap(final.j, j_min),
                             "learned_rms_cells": final.rms_cells,
                             "normalised_condition": condition(run.coords, half)})
    return pd.DataFrame(rows)


def condition(coords, half: np.ndarray) -> float:
    """For a standardised learner: the condition number of the observed frames' second moments
    E[(x, y, 1)(x, y, 1)^T] in normalised coordinates (in standardised ones it is 1); NaN for other learners."""
    if coords.kind != "standardised":
        return float("nan")
    mean = (coords.offset - half) / half
    cov = coords.matrix @ coords.matrix.T / np.outer(half, half)
    moments = np.block([[cov + np.outer(mean, mean), mean[:, None]], [mean[None], np.ones((1, 1))]])
    return float(np.linalg.cond(moments))


def gap(j_final: float, j_min: float) -> float:
    """J(T learned) - J_min, with J_min the lower of the search's minimum and J(T learned)."""
    return float(j_final - min(j_min, j_final)) if np.isfinite(j_final) else float("inf")

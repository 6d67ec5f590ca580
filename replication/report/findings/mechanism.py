"""Findings of the readings and mechanism sections: what the rules chose and on what evidence (decisions 17, 18),
where J's minimiser lies and what J is made of at the truth, descent against the objective, other objectives."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from replication.experiments.selection import LITERAL, RULES, Selection
from replication.report.summaries import MechanismSummaries
from replication.sim.geometry import FIGURE_PLACEMENTS

#: The placements of the mechanism's tables, in the order the sentences name them.
LABELS = ("control", *(label for label, _ in FIGURE_PLACEMENTS))


@dataclass(frozen=True)
class Candidate:
    coords: str
    beta: float
    gap: float
    learned_rms: float


@dataclass(frozen=True)
class ReadingsFindings:
    seeds: tuple[int, ...]
    rules: tuple[tuple[str, str], ...]
    palm_medians: dict[str, float]
    palm: str
    coords: str
    beta: float
    candidates: tuple[Candidate, ...]
    best_gap: float
    agrees: bool
    config_palm: str
    config_coords: str
    config_beta: float
    literal_palm: str
    literal_coords: str
    literal_beta: float


def readings_findings(config, selection: Selection) -> ReadingsFindings:
    palm = selection.palm_table.groupby("palm", sort=False).minimiser_rms_cells.median()
    learning = selection.learning_table.groupby(["coords", "beta"], sort=False).agg(
        gap=("gap", "median"), learned_rms=("learned_rms_cells", "median")).reset_index()
    return ReadingsFindings(
        tuple(config.mechanism.seeds), RULES, {p: float(v) for p, v in palm.items()}, selection.palm,
        selection.coords, selection.beta,
        tuple(Candidate(r.coords, float(r.beta), float(r.gap), float(r.learned_rms)) for r in learning.itertuples()),
        float(learning.gap.min()), selection.agrees_with(config), config.scene.palm, config.view.coords,
        config.view.beta, LITERAL["scene"]["palm"], LITERAL["view"]["coords"], LITERAL["view"]["beta"])


@dataclass(frozen=True)
class Where:
    """J's minimiser at one placement (medians over the sets), relative to the truth and to T*."""

    label: str
    rms: float
    rms_min: float
    rms_max: float
    ty: float
    sy: float


@dataclass(frozen=True)
class ReadingMechanism:
    reading: str
    minimisers: tuple[Where, ...]
    all_under_one: bool
    j_truth: float
    v_touch_mean: float
    v_touch_at_one: float
    touch_share: float
    rise_median: float


@dataclass(frozen=True)
class MechanismFindings:
    readings: tuple[ReadingMechanism, ...]
    inverse_gamma: float
    palm: str
    coords: str
    beta: float
    best_gap: float
    literal_gap: float
    literal_coords: str
    literal_beta: float
    condition: float
    variants_worst: dict[str, float]
    variants_all_over_one: bool


def mechanism_findings(config, summaries: MechanismSummaries, selection: Selection) -> MechanismFindings:
    minima, terms, variants = summaries.minima, summaries.terms, summaries.variants
    out = []
    for reading in minima.reading.unique():
        m = minima[minima.reading == reading].set_index("configuration")
        t = terms[(terms.reading == reading) & (terms.configuration == "control") & (terms["at"] == "truth")]
        where = tuple(Where(label, *(float(m.loc[label, c]) for c in ("minimiser_rms_cells", "minimiser_rms_min",
                                                                       "minimiser_rms_max", "minimiser_ty",
                                                                       "minimiser_sy")))
                      for label in LABELS if label in m.index)
        first = t.iloc[0] if len(t) else pd.Series(dtype=float)
        out.append(ReadingMechanism(reading, where, all(w.rms < 1 for w in where),
                                    *(float(first.get(c, float("nan"))) for c in
                                      ("j", "v_touch_mean", "v_touch_at_one", "touch_share", "rise_median"))))
    learning = selection.learning_table.groupby(["coords", "beta"], sort=False).gap.median()
    literal = (LITERAL["view"]["coords"], LITERAL["view"]["beta"])
    worst = variants.groupby("variant", sort=False).minimiser_rms_cells.max()
    return MechanismFindings(
        tuple(out), 1 / config.value.gamma, selection.palm, selection.coords, selection.beta, float(learning.min()),
        float(learning.get(literal, float("nan"))), *literal,
        float(selection.learning_table["normalised_condition"].median()), {k: float(v) for k, v in worst.items()},
        bool((worst >= 1).all()))
